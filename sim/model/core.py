"""Bit-exact, event-driven model of the whole motion core (:class:`hdl.top.MotionCore`).

Register level: one call is one CSR-bus transaction, stamped with the cycle of its strobe.
The block models are composed exactly as ``hdl/top.py`` wires the blocks:

- :class:`sim.model.regbank.RegBankModel` is the CSR bank (``FAULT`` and ``MATERIAL_EVENT``
  external W1C); a write's values, strobes and clear pulses reach the fabric in the cycle after
  its ``w_stb`` (``write(cycle=w)`` acts from ``w + 1``); a read returns the fabric's values in
  the ``r_stb`` cycle (``read(cycle=r)``; the RTL registers them, R is valid at ``r + 1``).
- :class:`sim.model.datapath.DatapathModel`: segment FIFO, interpolators, ramps, step generators.
- :class:`sim.model.interlocks.InterlocksModel`: the fault register, its reactions (``kill``,
  ``stop_request`` and the inhibits, fed back to the datapath in the same cycle), enables, IRQ.
  The datapath's sticky flags are its spare faults, hidden in the cycle their clear applies.
- :mod:`sim.model.inputs` (synchroniser, polarity, debounce) for the pins, and the watchdog
  rule of :mod:`sim.model.watchdog` (kept incrementally here, see :class:`_Watchdog`).

Relation to AXI4-Lite (``hdl/axi_lite.py``): ``r_stb`` is the AR handshake cycle (R valid one
cycle later), ``w_stb`` the cycle of the later of the AW / W handshakes (B valid one cycle
later). Cycles are numbered as everywhere in ``sim.model``: cycle 0 is the first clock period
after reset; an output "at cycle c" is its value during cycle c.

Event driven: the loop visits a cycle only where an input arrives, a block model's registers
change (datapath control events, interlocks settling, conditioned input and watchdog changes),
so a long trajectory costs per record and per transaction, not per clock.

Imports neither amaranth nor cocotb; integers only.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

from sw.formats import ACC_FRAC, min_tick_log2
from sw.regmap import REGMAP, Access, RegisterMap, build_regmap

from .datapath import DatapathModel, State
from .inputs import Changes, InputsModel, value_at
from .interlocks import InterlocksModel
from .regbank import RegBankModel

__all__ = ["DP_FLAGS", "PINS", "SPARE_NAMES", "CoreModel"]

DP_FLAGS = ("underrun", "overflow", "timing_wait", "bad_value")
"""Bit order of the datapath's sticky ``flags`` (as ``hdl/top.py``'s ``_DATAPATH_FLAGS``)."""

SPARE_NAMES = ("underrun", "overflow", "bad_value", "timing_wait")
"""The interlocks' spare faults (FAULT bits 5..8) in ``ext_faults`` order; ``hdl/top.py``
routes each datapath flag there by name."""

PINS = ("estop_n", "limit_min", "limit_max", "alarm", "material")
_GROUP = {"estop_n": "estop", "limit_min": "limit_min", "limit_max": "limit_max",
          "alarm": "alarm", "material": "material"}
_PARAM_REGS = {"STEP_LEN": "step_len", "STEP_SPACE": "step_space", "DIR_SETUP": "dir_setup",
               "DIR_HOLD": "dir_hold", "JOG_VEL": "jog_vel", "JOG_ACCEL": "jog_accel",
               "JOG_JERK": "jog_jerk", "STOP_DECEL": "stop_decel", "VMAX": "vmax"}
_TIMING = ("step_len", "step_space", "dir_setup", "dir_hold")
_MASK64 = (1 << 64) - 1


class _Watchdog:
    """``expired`` of ``hdl.watchdog`` as a change list, kept incrementally.

    The rule of :func:`sim.model.watchdog.predict_watchdog`: at an event cycle ``t`` (period
    write or kick) with ``p = period(t)``: ``p == 0`` disarms and clears; a kick arms, clears
    and restarts the count; else an armed watchdog expires on the edge ending ``t`` if
    ``t - last_kick >= p``. Between events it expires on the edge ending
    ``max(t + 1, last_kick + p)``, visible one cycle later. Events come in nondecreasing cycles.
    """

    def __init__(self) -> None:
        self.period = 0
        self.armed = 0
        self.expired = 0
        self.last_kick = 0
        self.changes: Changes = []  # confirmed (cycle, expired) changes
        self.pending: int | None = None  # predicted expiry (first cycle expired reads 1)

    def _settle(self, t: int) -> None:
        if self.pending is not None and self.pending <= t:
            self.changes.append((self.pending, 1))
            self.expired = 1
        self.pending = None

    def event(self, t: int, *, period: int | None = None, kick: bool = False) -> None:
        self._settle(t)
        if period is not None:
            self.period = period
        p = self.period
        was = self.expired
        if p == 0:
            self.armed = self.expired = 0
        elif kick:
            self.armed, self.expired, self.last_kick = 1, 0, t
        elif self.armed and not self.expired and t - self.last_kick >= p:
            self.expired = 1
        if self.expired != was:
            self.changes.append((t + 1, self.expired))
        if self.armed and not self.expired:
            self.pending = max(t + 1, self.last_kick + p) + 1

    def value(self, c: int) -> int:
        if self.pending is not None and c >= self.pending:
            return 1
        return value_at(self.changes, c, 0)

    def next_change(self, c: int) -> int | None:
        i = bisect.bisect_right(self.changes, (c, 2))
        if i < len(self.changes):
            return self.changes[i][0]
        return self.pending if self.pending is not None and self.pending > c else None


@dataclass
class _SgSnap:
    """What one step generator model's ``advance`` changes (to undo a look-ahead)."""

    regs: tuple[int, ...]
    n_rises: int
    n_dirs: int
    n_waits: int
    last_wait: tuple[int, int] | None


_SG_REGS = ("c", "step", "dir", "pos", "t_high", "t_space", "t_hold", "t_setup")


@dataclass
class _TrackSnap:
    """What ``CmdTrack.generate`` changes beyond trimming pieces that end before it started."""

    gen: int
    last_v: int
    n_ev: int
    last_ev: tuple[int, int] | None


def _snap_track(tr: object) -> _TrackSnap:
    return _TrackSnap(tr.gen, tr.last_v, len(tr.ev_c),
                      (tr.ev_c[-1], tr.ev_v[-1]) if tr.ev_c else None)


def _restore_track(tr: object, s: _TrackSnap) -> None:
    tr.gen, tr.last_v = s.gen, s.last_v
    del tr.ev_c[s.n_ev:]
    del tr.ev_v[s.n_ev:]
    if s.last_ev is not None:
        tr.ev_c[-1], tr.ev_v[-1] = s.last_ev


def _snap(sg: object) -> _SgSnap:
    return _SgSnap(tuple(getattr(sg, r) for r in _SG_REGS), len(sg.rises), len(sg.dir_changes),
                   len(sg.waits), sg.waits[-1] if sg.waits else None)


def _restore(sg: object, s: _SgSnap) -> None:
    for r, v in zip(_SG_REGS, s.regs, strict=True):
        setattr(sg, r, v)
    del sg.rises[s.n_rises:]
    del sg.dir_changes[s.n_dirs:]
    del sg.waits[s.n_waits:]
    if s.last_wait is not None:
        sg.waits[-1] = s.last_wait


class CoreModel:
    """The motion core at register level, bit-exact with ``hdl.top.MotionCore``.

    Parameters
    ----------
    clk_hz : int
        Clock frequency [Hz] (reported in ``CLK_HZ``; all timing is in cycles).
    tick_log2 : int
        Interpolator tick = every ``2**tick_log2`` cycles.
    axes : int
        Number of axes.
    fifo_depth : int
        Segment FIFO depth [records], a power of two.

    Transactions (:meth:`write`, :meth:`read`) and pin changes (:meth:`set_pin`) come in
    nondecreasing cycles, one transaction per cycle, never before the processed horizon
    :attr:`now`. Outputs: :meth:`step_edges`, :meth:`dir_edges`, :meth:`position` per axis and
    the change lists :attr:`enable_changes`, :attr:`gripper_changes`, :attr:`irq_changes`.
    """

    def __init__(self, clk_hz: int = 50_000_000, tick_log2: int = 10, axes: int = 4,
                 fifo_depth: int = 256) -> None:
        if not isinstance(clk_hz, int) or not 1 <= clk_hz < 1 << 32:
            raise ValueError(f"Clock frequency must be an integer in 1..{(1 << 32) - 1} Hz, "
                             f"not {clk_hz!r}")
        if not isinstance(axes, int) or not 1 <= axes <= 16:
            raise ValueError(f"Axis count must be an integer in 1..16, not {axes!r}")
        lo = min_tick_log2(axes)
        if not isinstance(tick_log2, int) or not lo <= tick_log2 <= 16:
            raise ValueError(f"tick_log2 must be an integer in {lo}..16 for {axes} axes, "
                             f"not {tick_log2!r}")
        if not isinstance(fifo_depth, int) or fifo_depth < 2 or fifo_depth & (fifo_depth - 1):
            raise ValueError(f"FIFO depth must be a power of two >= 2 records, not {fifo_depth!r}")
        self.clk_hz, self.tick_log2, self.axes, self.fifo_depth = clk_hz, tick_log2, axes, \
            fifo_depth
        self.T = 1 << tick_log2
        self.regmap: RegisterMap = REGMAP if axes == REGMAP.axes else build_regmap(axes)
        self.bank = RegBankModel(self.regmap, external_w1c=["FAULT", "MATERIAL_EVENT"])
        self.dp = DatapathModel(axes, tick_log2, fifo_depth)
        self.ilk = InterlocksModel(axes, len(DP_FLAGS))
        self.fault_names = tuple(f.name for f in self.regmap.by_name("FAULT").fields)
        # clr bit (FAULT register) that clears each datapath flag, by name as in the top
        self._spare_bit = tuple(self.fault_names.index(n) for n in DP_FLAGS)
        self._irq_names = [f.name for f in self.regmap.by_name("IRQ_ENABLE").fields]
        self.bank.drive_fields("CONFIG", axes=axes, fifo_depth_log2=fifo_depth.bit_length() - 1,
                               tick_log2=tick_log2, frac_bits=ACC_FRAC)
        self.bank.drive_fields("CLK_HZ", hz=clk_hz)
        # The datapath model's parameters start at 0; the bank's start at their resets.
        for a in range(axes):
            for short, param in _PARAM_REGS.items():
                reg = self.regmap.by_name(f"AXIS{a}_{short}")
                self.dp.set_param(0, param, reg.fields[0].decode(reg.reset), a)
        self.now = 0  # every cycle < now is processed
        self._head_at = -1  # the cycle whose interlocks outputs are evaluated and fed back
        self._last_tx = -1
        self._ilk_levels: dict[str, int] = {}
        self._ilk_busy = False
        self._dp_levels: dict[tuple[str, int | None], int] = {}
        self._clr: dict[int, int] = {}  # FAULT clear pulses by cycle
        self._state_at_head = State.IDLE
        self._run_tick: Changes = [(0, 0)]  # RUN_TICK: value from that cycle on
        self._wdt = _Watchdog()
        # Pins: raw change lists of each group's pin word; conditioning settings as schedules.
        ones = (1 << axes) - 1
        self._pin_idle = {"estop": 1, "limit_min": ones, "limit_max": ones, "alarm": ones,
                          "material": 0}
        self._pins: dict[str, Changes] = {g: [] for g in self._pin_idle}
        self._debounce: Changes = [(0, self.regmap.by_name("DEBOUNCE").field("cycles").reset)]
        pol_reg = self.regmap.by_name("INPUT_POLARITY")
        self._polarity: dict[str, Changes] = {g: [] for g in ("limit_min", "limit_max",
                                                              "alarm", "material")}
        self._pol_word = pol_reg.reset
        self._cond: dict[str, Changes] = {g: [] for g in self._pin_idle}
        # zero step-timing values: bad_value is set in every such cycle
        self._zero_params: set[tuple[str, int]] = set()
        self._zero_spans: list[list[int | None]] = []  # [start, end or None]
        # outputs (level change lists: value from that cycle on)
        self.enable_changes: Changes = [(0, 0)]
        self.gripper_changes: Changes = [(0, 0)]
        self.irq_changes: Changes = [(0, 0)]
        self.chunks = 0  # loop iterations (for speed figures)

    # --- the loop ------------------------------------------------------------------------------

    def run_until(self, cycle: int) -> None:
        """Process every cycle < ``cycle``."""
        if not isinstance(cycle, int):
            raise ValueError(f"Cycle must be an integer, not {cycle!r}")
        while self.now < cycle:
            c = self.now
            self._head(c)
            n = self._next_boundary(c, cycle)
            self.dp.run_until(n)
            self.now = n
            self.chunks += 1

    def _head(self, c: int) -> None:
        """Evaluate the interlocks at cycle ``c`` (the datapath is processed up to ``c``) and
        feed their reactions back to the datapath from ``c`` on."""
        if self._head_at == c:
            return
        self._head_at = c
        dp, ilk = self.dp, self.ilk
        if self._state_at_head == State.ARMED and dp.state == State.RUN:
            # Armed -> Run: the first record loaded in cycle c - 1; the top latches TICKS
            # as it reads in cycle c (one cycle after the state change), visible from c + 1.
            _record(self._run_tick, c + 1, c // self.T)
        self._state_at_head = dp.state
        flags = self._dp_flags(c)
        clr = self._clr.get(c, 0)
        ext = 0
        for i in range(len(DP_FLAGS)):
            if flags >> i & 1 and not clr >> self._spare_bit[i] & 1:
                ext |= 1 << SPARE_NAMES.index(DP_FLAGS[i])
        b = self.bank
        levels = {
            "estop": self._cond_at("estop", c), "limit_min": self._cond_at("limit_min", c),
            "limit_max": self._cond_at("limit_max", c), "alarm": self._cond_at("alarm", c),
            "material": self._cond_at("material", c),
            "watchdog_expired": self._wdt.value(c), "ext_faults": ext,
            "idle": int(dp.state == State.IDLE),
            "reaction": b.value("FAULT_REACTION"), "stop_enable": b.value("FAULT_STOP_ENABLE"),
            "irq_enable": b.value("IRQ_ENABLE") & ((1 << (len(self._irq_names) - 1)) - 1),
            "enable_request": b.field("ENABLE", "axes"),
        }
        changed = {k: v for k, v in levels.items() if self._ilk_levels.get(k) != v}
        heap = ilk._event_heap
        if not changed and not self._ilk_busy and not (heap and heap[0] <= c):
            # Settled, same inputs, no strobe due: its outputs stand (it catches up later).
            out = {k: ilk.history[k][-1][1] for k in ("enable", "irq")}
        else:
            ilk.run_until(c)
            if changed:
                ilk.set(c, **changed)
                self._ilk_levels.update(changed)
            before = ilk.state
            ilk.run_until(c + 1)
            self._ilk_busy = ilk.state != before
            out = {k: ilk.history[k][-1][1] for k in ("kill", "stop_request", "inhibit_pos",
                                                      "inhibit_neg", "enable", "irq")}
            feed = [(("kill", None), out["kill"]),
                    (("stop_request", None), out["stop_request"])]
            for a in range(self.axes):
                feed.append((("inhibit_pos", a), out["inhibit_pos"] >> a & 1))
                feed.append((("inhibit_neg", a), out["inhibit_neg"] >> a & 1))
            for key, v in feed:
                if self._dp_levels.get(key, 0) != v:
                    dp.set_level(c, key[0], v, key[1])
                    self._dp_levels[key] = v
        fifo_low = int(dp.fifo_level() < b.field("FIFO_LOW_WATER", "records"))
        irq = out["irq"] | (fifo_low & b.field("IRQ_ENABLE", "fifo_low"))
        _record(self.enable_changes, c, out["enable"])
        _record(self.irq_changes, c, irq)

    def _next_boundary(self, c: int, limit: int) -> int:
        """End of the chunk [c, n) in which every input of every block model is constant."""
        dp = self.dp
        cands = [limit]
        x = dp._next_control(limit)  # the datapath's next visited cycle
        if x < limit:
            cands.append(x + 1)  # its registers change from x + 1
        if self._ilk_busy or c in self._clr:
            cands.append(c + 1)
        for g in self._cond:
            nc = _next_change(self._cond[g], c)
            if nc is not None:
                cands.append(nc)
        w = self._wdt.next_change(c)
        if w is not None:
            cands.append(w)
        n = min(cands)
        if n > c + 1 and not self._dp_flags(c) >> 2 & 1:
            n = self._cut_at_timing_wait(c, min(x, n), n)
        return n

    def _cut_at_timing_wait(self, c: int, upto: int, n: int) -> int:
        """End the chunk where ``timing_wait`` first rises, so the interlocks see it (and may
        stop) in that very cycle.

        The step generators are the only source that changes inside a chunk. Look ahead to
        ``upto`` (before the datapath's next control cycle, so nothing else acts there) with
        the chunk's constant levels; keep the result when no wait appears before ``n - 1``,
        else undo it and end the chunk the cycle after the first wait.
        """
        dp = self.dp
        snaps, track_snaps = [], []
        first = None
        for a in range(self.axes):
            sg = dp.sgs[a]
            snaps.append(_snap(sg))
            track_snaps.append(_snap_track(dp.tracks[a]))
            dp.tracks[a].generate(upto)
            sg.advance(upto)
            k = max(snaps[-1].n_waits - 1, 0)
            for wa, wb in sg.waits[k:]:
                start = max(wa, c)
                if start < wb:
                    first = start if first is None else min(first, start)
                    break
        if first is None or first + 1 >= n:
            return n
        for a in range(self.axes):
            _restore(dp.sgs[a], snaps[a])
            # the datapath may add a piece from first + 1 on (a kill rebases the axes)
            _restore_track(dp.tracks[a], track_snaps[a])
        return first + 1

    # --- datapath flags, conditioned inputs --------------------------------------------------

    def _dp_flags(self, c: int) -> int:
        """The datapath's ``flags`` register in cycle ``c`` (processed up to ``c``)."""
        dp = self.dp
        out = 0
        for f in range(len(DP_FLAGS)):
            y = c - 1
            last_set = None
            sets = dp.flag_sets[f]
            i = bisect.bisect_right(sets, y) - 1
            if i >= 0:
                last_set = sets[i]
            spans: list[tuple[int, int]] = []
            if f == 2:
                for a in range(self.axes):
                    w = dp.sgs[a].waits
                    j = bisect.bisect_right(w, (y, 1 << 62)) - 1
                    if j >= 0:
                        spans.append(w[j])
            elif f == 3:
                spans.extend((s, c + 1 if e is None else e) for s, e in self._zero_spans[-2:])
            for s, e in spans:
                if s <= y:
                    v = min(e - 1, y)
                    last_set = v if last_set is None else max(last_set, v)
            if last_set is None:
                continue
            clears = dp.flag_clears[f]
            k = bisect.bisect_right(clears, y) - 1
            if k < 0 or last_set >= clears[k]:
                out |= 1 << f
        return out

    def _cond_at(self, group: str, c: int) -> int:
        return value_at(self._cond[group], c, 0)

    def _recondition(self, group: str) -> None:
        pol = {group: self._polarity[group]} if group in self._polarity else None
        model = InputsModel(self.axes, debounce=self._debounce, active_low=pol)
        self._cond[group] = model.condition_group(group, self._pins[group])

    # --- pins ----------------------------------------------------------------------------------

    def set_pin(self, cycle: int, name: str, value: int) -> None:
        """Raw pin ``name`` (one of :data:`PINS`; per-axis pins as a mask) from ``cycle`` on."""
        if name not in PINS:
            raise ValueError(f"Pin must be one of {', '.join(PINS)}, not {name!r}")
        width = 1 if name in ("estop_n", "material") else self.axes
        if not isinstance(value, int) or not 0 <= value < 1 << width:
            raise ValueError(f"Pin {name} must be an integer in 0..{(1 << width) - 1}, "
                             f"not {value!r}")
        self._check_cycle(cycle, "Pin change")
        self.run_until(cycle)
        g = _GROUP[name]
        pins = self._pins[g]
        if pins and pins[-1][0] == cycle:
            pins[-1] = (cycle, value)
        else:
            pins.append((cycle, value))
        self._recondition(g)

    def _check_cycle(self, cycle: int, what: str) -> None:
        if not isinstance(cycle, int) or cycle < self.now:
            raise ValueError(f"{what} cycle must be an integer >= {self.now} (processed), "
                             f"not {cycle!r}")

    # --- bus transactions ----------------------------------------------------------------------

    def write(self, cycle: int, addr: int, value: int, strobe: int = 0xF) -> bool:
        """A write whose CSR ``w_stb`` is in ``cycle``: its effects act from ``cycle + 1``.

        Returns ``ok`` (False = SLVERR: unmapped address or no writable field; nothing
        changed). ``addr`` is a byte address, ``strobe`` the 4-bit WSTRB.
        """
        self._tx(cycle)
        if not isinstance(value, int) or not 0 <= value < 1 << 32:
            raise ValueError(f"Register value must be an unsigned 32-bit integer, not {value!r}")
        e = cycle + 1
        self.run_until(e)
        b = self.bank
        reg = self.regmap.at(addr & ~3)
        n_strobes, n_clears = len(b.strobes), len(b.clears)
        old = b.value(reg.name) if reg is not None else 0
        ok = b.write_word(addr, value, strobe)
        if not ok:
            return False
        for name, word in b.strobes[n_strobes:]:
            self._strobe(e, name, word)
        for name, bits in b.clears[n_clears:]:
            self._clear(e, name, bits)
        b.strobes.clear()
        b.clears.clear()
        if b.value(reg.name) != old:
            self._rw_changed(e, reg.name)
        return True

    def read(self, cycle: int, addr: int) -> tuple[int, bool]:
        """A read whose CSR ``r_stb`` is in ``cycle``: ``(data, ok)``, the fabric's values in
        that cycle (on the AXI bus one cycle later). Unmapped: ``(0, False)``."""
        self._tx(cycle)
        self.run_until(cycle)
        self._head(cycle)
        reg = self.regmap.at(addr & ~3)
        if reg is not None:
            self._drive(reg.name, cycle)
        return self.bank.read_word(addr)

    def _tx(self, cycle: int) -> None:
        if not isinstance(cycle, int) or cycle <= self._last_tx or cycle < self.now:
            raise ValueError(
                f"Transaction cycle must be an integer > {self._last_tx} (one per cycle) and "
                f">= {self.now} (processed), not {cycle!r}")
        self._last_tx = cycle

    def _strobe(self, e: int, name: str, word: int) -> None:
        dp = self.dp
        if name == "SEG_DATA":
            dp.push_word(e, word)
        elif name == "CTRL":
            for bit, s in enumerate(("start", "stop", "abort")):
                if word >> bit & 1:
                    dp.strobe(e, s)
        elif name == "WDT_KICK":
            self._wdt.event(e, kick=True)
        else:
            axis = self.regmap.by_name(name).axis
            if word & 1:
                dp.strobe(e, "jog_start", 1 << axis)
            if word >> 1 & 1:
                dp.strobe(e, "jog_stop", 1 << axis)

    def _clear(self, e: int, name: str, bits: int) -> None:
        if name == "MATERIAL_EVENT":
            if bits & 1:
                self.ilk.clear_material(e)
            return
        self._clr[e] = bits
        self.ilk.clear(e, bits)
        dp_mask = sum(1 << i for i, sb in enumerate(self._spare_bit) if bits >> sb & 1)
        if dp_mask:
            self.dp.strobe(e, "clear_flags", dp_mask)

    def _rw_changed(self, e: int, name: str) -> None:
        """An RW register's value changed from cycle ``e`` on: tell the blocks that sample it
        (those read at every head, such as ENABLE or FAULT_REACTION, need nothing)."""
        b = self.bank
        reg = self.regmap.by_name(name)
        if reg.axis is not None:
            short = name.split("_", 1)[1]
            param = _PARAM_REGS.get(short)
            if param is not None:
                field = reg.fields[0].name
                v = b.field(name, field)
                self.dp.set_param(e, param, v, reg.axis)
                if param in _TIMING:
                    self._zero_timing(e, (param, reg.axis), v == 0)
            return
        if name == "WDT_PERIOD":
            self._wdt.event(e, period=b.field(name, "cycles"))
        elif name == "DEBOUNCE":
            self._debounce.append((e, b.field(name, "cycles")))
            for g in self._cond:
                self._recondition(g)
        elif name == "INPUT_POLARITY":
            word = b.value(name)
            for g in self._polarity:
                f = reg.field(g)
                if f.decode(word) != f.decode(self._pol_word):
                    self._polarity[g].append((e, f.decode(word)))
                    self._recondition(g)
            self._pol_word = word
        elif name == "OUTPUTS":
            _record(self.gripper_changes, e, b.field(name, "gripper"))

    def _zero_timing(self, e: int, key: tuple[str, int], zero: bool) -> None:
        before = bool(self._zero_params)
        if zero:
            self._zero_params.add(key)
        else:
            self._zero_params.discard(key)
        after = bool(self._zero_params)
        if after and not before:
            self._zero_spans.append([e, None])
        elif before and not after:
            self._zero_spans[-1][1] = e

    # --- what the fabric drives into the bank ----------------------------------------------

    def _drive(self, name: str, c: int) -> None:
        """Drive the ``R`` fields of register ``name`` (both halves of a pair) at cycle ``c``."""
        b, dp, ilk = self.bank, self.dp, self.ilk
        reg = self.regmap.by_name(name)
        h = {k: ilk.history[k][-1][1] for k in ilk.OUTPUTS}
        if reg.wide is not None:
            wide = self.regmap.wide[reg.wide]
            if wide.access is not Access.R:
                return
            if reg.wide == "TICKS":
                v = c // self.T
            elif reg.wide.endswith("_VEL"):
                v = dp.tracks[reg.axis].vel_at(c)
            else:  # RUN_TICK
                v = value_at(self._run_tick, c, 0)
            v &= _MASK64
            b.drive(wide.lo.name, v & 0xFFFF_FFFF)
            b.drive(wide.hi.name, v >> 32)
            return
        n_mask = (1 << self.axes) - 1
        if reg.axis is not None:
            a = reg.axis
            short = name.split("_", 1)[1]
            if short == "POS":
                b.drive(name, dp.sgs[a].pos & 0xFFFF_FFFF)
            elif short == "AXIS_STATUS":
                b.drive_fields(
                    name, moving=int(dp.tracks[a].vel_at(c) != 0), dir=dp.sgs[a].dir,
                    limit_min=self._cond_at("limit_min", c) >> a & 1,
                    limit_max=self._cond_at("limit_max", c) >> a & 1,
                    alarm=self._cond_at("alarm", c) >> a & 1,
                    inhibit_pos=h["inhibit_pos"] >> a & 1, inhibit_neg=h["inhibit_neg"] >> a & 1,
                    enabled=h["enable"] >> a & 1)
            return
        if name == "STATUS":
            st = dp.state
            running = st in (State.ARMED, State.RUN)
            level = dp.fifo_level()
            b.drive_fields(
                name, state=int(running or st == State.STOP) | int(st in (State.JOG,
                                                                          State.STOP)) << 1,
                fifo_empty=int(level == 0), fifo_full=int(level >= self.fifo_depth),
                fault=h["fault"], estop_in=self._cond_at("estop", c),
                enabled=int(h["enable"] != 0), jogging=int(st == State.JOG))
        elif name == "FAULT":
            b.drive(name, h["faults"])
        elif name == "FAULT_CAUSE":
            b.drive_fields(name, source=h["cause_source"] + 1 if h["cause_valid"] else 0,
                           axis=h["cause_axis"], side=h["cause_side"])
        elif name == "IRQ_STATUS":
            fifo_low = int(dp.fifo_level() < b.field("FIFO_LOW_WATER", "records"))
            word = h["irq_pending"] & ((1 << (len(self._irq_names) - 1)) - 1)
            word |= (fifo_low & b.field("IRQ_ENABLE", "fifo_low")) << (len(self._irq_names) - 1)
            b.drive(name, word)
        elif name == "FIFO_LEVEL":
            b.drive_fields(name, records=dp.fifo_level())
        elif name == "SEG_DONE":
            b.drive_fields(name, records=dp.records_done & 0xFFFF_FFFF)
        elif name == "INPUTS":
            b.drive_fields(name, estop=self._cond_at("estop", c),
                           material=self._cond_at("material", c),
                           limit_min=self._cond_at("limit_min", c) & n_mask,
                           limit_max=self._cond_at("limit_max", c) & n_mask,
                           alarm=self._cond_at("alarm", c) & n_mask)
        elif name == "MATERIAL_EVENT":
            b.drive(name, h["material_event"])

    # --- outputs -------------------------------------------------------------------------------

    def step_edges(self, axis: int) -> list[int]:
        """Cycles in which ``step[axis]`` is first high (rising edges), processed so far."""
        return self.dp.step_edges(axis)

    def dir_edges(self, axis: int) -> list[tuple[int, int]]:
        """``(first cycle with the new level, level)`` of every ``dir[axis]`` change."""
        return self.dp.dir_edges(axis)

    def position(self, axis: int) -> int:
        """Emitted position of ``axis`` [steps] at the processed horizon."""
        return self.dp.position(axis)

    def state(self) -> int:
        """Datapath state (:class:`sim.model.datapath.State`) at the horizon."""
        return self.dp.state


def _record(changes: Changes, c: int, v: int) -> None:
    if changes[-1][1] != v:
        if changes[-1][0] == c:
            changes[-1] = (c, v)
        else:
            changes.append((c, v))


def _next_change(changes: Changes, c: int) -> int | None:
    i = bisect.bisect_right(changes, (c, 1 << 62))
    return changes[i][0] if i < len(changes) else None
