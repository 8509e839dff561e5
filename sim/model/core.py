"""Bit-exact, event-driven model of the whole motion core (:class:`hdl.top.MotionCore`).

Register level: one call is one CSR-bus transaction, stamped with the cycle of its strobe.
The block models are composed exactly as ``hdl/top.py`` wires the blocks:

- :class:`sim.model.regbank.RegBankModel` is the CSR bank (``FAULT`` and ``MATERIAL_EVENT``
  external W1C); a write's values, strobes and clear pulses reach the fabric in the cycle after
  its ``w_stb`` (``write(cycle=w)`` acts from ``w + 1``); a read returns the fabric's values in
  the ``r_stb`` cycle (``read(cycle=r)``; the RTL registers them, R is valid at ``r + 1``).
- :class:`sim.model.datapath.DatapathModel`: segment FIFO, interpolators, ramps, step generators.
- :class:`sim.model.interlocks.InterlocksModel`: the fault register, its reactions (``kill``,
  ``stop_request`` and the inhibits, fed back to the datapath one cycle later, through the
  top's register), enables, IRQ.
  The datapath's sticky flags are its spare faults, hidden in the cycle their clear applies.
- :mod:`sim.model.inputs` (synchroniser, polarity, debounce) for the pins, and the watchdog
  rule of :mod:`sim.model.watchdog` (kept incrementally: :mod:`sim.model.watchdog_live`).

Relation to AXI4-Lite (``hdl/axi_lite.py``): the slave registers every beat, so ``r_stb`` is
the cycle after the AR handshake at the earliest and ``w_stb`` the cycle after the later of the
AW / W handshakes at the earliest; either way the response (R or B) is valid one cycle after
the strobe, which is how a testbench recovers the strobe cycle. Cycles are numbered as
everywhere in ``sim.model``: cycle 0 is the first clock period after reset; an output "at
cycle c" is its value during cycle c.

Event driven: the loop visits a cycle only where an input arrives, a block model's registers
change (datapath control events, interlocks settling, conditioned input and watchdog changes),
so a long trajectory costs per record and per transaction, not per clock.

Imports neither amaranth nor cocotb; integers only.
"""

from __future__ import annotations

import bisect

from sw.formats import ACC_FRAC, min_tick_log2
from sw.regmap import REGMAP, RegisterMap, build_regmap

from .core_registers import PARAM_REGS, RegisterSide, record
from .datapath import DatapathModel, State
from .inputs import DEBOUNCE_SHIFT, Changes, InputsModel, value_at
from .interlocks import InterlocksModel
from .lookahead import restore_stepgen, restore_track, snap_stepgen, snap_track
from .regbank import RegBankModel
from .watchdog_live import LiveWatchdog

__all__ = ["DP_FLAGS", "PINS", "SPARE_NAMES", "CoreModel"]

DP_FLAGS = ("underrun", "overflow", "timing_wait", "bad_value")
"""Bit order of the datapath's sticky ``flags`` (as ``hdl/top.py``'s ``_DATAPATH_FLAGS``)."""

SPARE_NAMES = ("underrun", "overflow", "bad_value", "timing_wait")
"""The interlocks' spare faults (FAULT bits 5..8) in ``ext_faults`` order; ``hdl/top.py``
routes each datapath flag there by name."""

PINS = ("estop_n", "limit_min", "limit_max", "alarm", "material")
_GROUP = {"estop_n": "estop", "limit_min": "limit_min", "limit_max": "limit_max",
          "alarm": "alarm", "material": "material"}


class CoreModel(RegisterSide):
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
                 fifo_depth: int = 256, area_first: int = 0) -> None:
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
        if area_first not in (0, 1, False, True):
            raise ValueError(f"area_first must be 0 or 1, not {area_first!r}")
        self.clk_hz, self.tick_log2, self.axes, self.fifo_depth = clk_hz, tick_log2, axes, \
            fifo_depth
        self.area_first = int(area_first)
        self.T = 1 << tick_log2
        # first, so that it refuses a tick too short for the area-first ramp before anything
        self.dp = DatapathModel(axes, tick_log2, fifo_depth, area_first=bool(area_first))
        self.regmap: RegisterMap = REGMAP if axes == REGMAP.axes else build_regmap(axes)
        self.bank = RegBankModel(self.regmap, external_w1c=["FAULT", "MATERIAL_EVENT"])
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
            for short, param in PARAM_REGS.items():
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
        self._wdt = LiveWatchdog()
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
        # Batch the ramp's quiet control cycles into one chunk (same edges, far fewer
        # chunks); False gives the chunk-per-visited-cycle reference the tests compare with.
        self.batch_quiet = True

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
            record(self._run_tick, c + 1, c // self.T)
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
                    # kill / stop_request and the inhibits pass one register (the top
                    # builds its datapath with registered_inputs): from c + 1
                    dp.set_level(c + 1, key[0], v, key[1])
                    self._dp_levels[key] = v
        fifo_low = int(dp.fifo_level() < b.field("FIFO_LOW_WATER", "records"))
        irq = out["irq"] | (fifo_low & b.field("IRQ_ENABLE", "fifo_low"))
        record(self.enable_changes, c, out["enable"])
        record(self.irq_changes, c, irq)

    def _next_boundary(self, c: int, limit: int) -> int:
        """End of the chunk [c, n) in which every input of every block model is constant."""
        dp = self.dp
        cands = [limit]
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
        wait_set = self._dp_flags(c) >> 2 & 1
        if self.batch_quiet and n > c + 1 and dp.state in (State.JOG, State.STOP):
            # Batch the ramp's quiet control cycles (sim.model.datapath_quiet): the
            # interlocks would see the same inputs after each, so the chunk ends only after
            # the first cycle that is not quiet. An interlocks event due inside the chunk is
            # evaluated where the chunk would have ended without batching: after the first
            # control cycle at or past it.
            heap = self.ilk._event_heap
            due = heap[0] - 1 if heap else None
            snap = dp.snap_control()
            x = dp.run_quiet(n, due)
            n = min(n, x + 1)
            if n > c + 1 and not wait_set:
                cut = self._cut_at_timing_wait(c, min(x, n), n)
                if cut < n:
                    # the batch ran past the cut: undo it, the datapath reprocesses it
                    dp.restore_control(snap)
                    n = cut
            return n
        x = dp._next_control(n)  # the datapath's next visited cycle
        if x < n:
            n = x + 1  # its registers change from x + 1
        if n > c + 1 and not wait_set:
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
            snaps.append(snap_stepgen(sg))
            track_snaps.append(snap_track(dp.tracks[a]))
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
            restore_stepgen(dp.sgs[a], snaps[a])
            # the datapath may add a piece from first + 1 on (a kill rebases the axes)
            restore_track(dp.tracks[a], track_snaps[a])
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
        model = InputsModel(self.axes, debounce=self._debounce, active_low=pol,
                            debounce_shift=DEBOUNCE_SHIFT if self.area_first else 0)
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


def _next_change(changes: Changes, c: int) -> int | None:
    i = bisect.bisect_right(changes, (c, 1 << 62))
    return changes[i][0] if i < len(changes) else None
