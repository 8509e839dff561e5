"""Fault logic of the motion core: E-stop, limits, servo alarms, watchdog, wiring and spare faults.

Inputs are the conditioned levels from :class:`hdl.inputs.InputConditioner` (registers), the
watchdog's ``expired`` (a register) and spare fault flags raised by other blocks (underrun,
overflow, bad_value, timing_wait: registers in the datapath). All reactions are combinational
from those registers, so each acts in the SAME cycle as its input (0 cycles; the requirement is
<= 1): ``kill`` in the cycle the conditioned E-stop reads active, ``inhibit_*`` in the cycle the
conditioned limit reads active. From the raw pin that is ``2 + max(debounce, 1)`` cycles.

Fault register (``faults``, bit order, also the order of ``clear``, ``reaction``,
``stop_enable`` and the low bits of ``irq_enable``)::

    0 estop   1 limit   2 alarm   3 watchdog   4 wiring   5.. spare (ext_faults[0..n_ext))

Semantics
---------
* Sticky: a bit is set while its source is active and stays set until a ``clear_stb`` cycle
  whose ``clear`` mask has that bit (W1C); the bit is set again (it stays set) if its source is
  still active then. Limits, alarms and wiring faults are latched per axis (and per side), so
  clearing ``limit`` releases only the switches that are no longer pressed.
* ``wiring``: ``limit_min`` and ``limit_max`` of one axis active together (a short, or a
  connector on the wrong axis). ``spare`` bits follow their ``ext_faults`` level.
* Reaction, per source: ``stop_enable`` bit 0 makes a fault flag-only (no stop); otherwise
  ``reaction`` 0 = immediate stop (``kill``), 1 = controlled stop (``stop_request``; the datapath
  decelerates at its programmed rate). E-stop ignores both: always ``kill``. A fault keeps its
  stop while its bit is set, except ``limit``: a limit stops motion when a switch trips and the
  clear acknowledges that stop even while the switch is still pressed (the bit stays set); the
  axis can then be moved away, because ``inhibit_pos`` / ``inhibit_neg`` only block the tripped
  side (``limit_max`` blocks positive motion). An inhibit stays on until its switch is released
  AND ``limit`` is cleared.
* Enables: ``enable_allowed`` drops with ``kill`` at once, and after a controlled stop when the
  datapath reports ``idle`` while ``stop_request`` is high; it returns when they fall.
  ``enable = enable_request & enable_allowed`` per axis.
* Clearing never restarts motion: it only lets ``kill`` / ``stop_request`` fall (in the cycle
  after the ``clear_stb`` cycle, together with the fault bit; there is no combinational path
  from the strobe to them); the datapath needs a new start strobe.
* Cause record: the first fault since its record was cleared. It is captured on the edge that
  sets a fault bit while no record is held; with several sources at once the priority is
  estop, wiring, alarm, limit, watchdog, spare (lowest index first), and among axes the lowest
  axis (min side before max). A clear strobe whose mask includes ``cause_source`` releases the
  record; on that same edge the highest-priority fault still set (if any) is recorded instead.
  So ``cause_valid`` equals "any fault bit set" from the cycle after every change.
* Material sensor: ``material_event`` is set by a rising edge of the conditioned level and
  cleared by ``material_clear`` (an edge in the same cycle wins). It is not a fault.
* ``irq = |(Cat(faults, material_event) & irq_enable)``; ``irq_pending`` is that vector.
"""

from __future__ import annotations

from amaranth import Cat, Const, Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from hdl.inputs import ConditionedSignature

__all__ = ["CAUSE_PRIORITY", "FAULT_NAMES", "SPARE_NAMES", "Interlocks", "fault_names"]

FAULT_NAMES = ("estop", "limit", "alarm", "watchdog", "wiring")
SPARE_NAMES = ("underrun", "overflow", "bad_value", "timing_wait")
# Fault bit indices in cause-capture priority order (spare bits follow in index order).
CAUSE_PRIORITY = (0, 4, 2, 1, 3)


def fault_names(n_ext: int = len(SPARE_NAMES)) -> list[str]:
    """Names of the fault bits, bit 0 first; spare bits beyond the known four are ``spareN``."""
    spare = [SPARE_NAMES[i] if i < len(SPARE_NAMES) else f"spare{i}" for i in range(n_ext)]
    return [*FAULT_NAMES, *spare]


class Interlocks(wiring.Component):
    """Sticky fault register, cause record, stop reactions, inhibits, enables and IRQ.

    Parameters
    ----------
    n_axes : int
        Axis count, 1..16, default 4.
    n_ext : int
        Spare fault inputs, 0..11, default 4 (underrun, overflow, bad_value, timing_wait).

    Members
    -------
    inputs : In(ConditionedSignature(n_axes))
        Conditioned input levels (1 = active).
    watchdog_expired : In(1)
        ``expired`` of :class:`hdl.watchdog.Watchdog`.
    ext_faults : In(n_ext)
        Spare fault levels from other blocks (sets the spare fault bits while high).
    idle : In(1)
        Datapath has no motion (a controlled stop is complete when this is high).
    reaction : In(n_faults)
        Per fault bit: 0 = immediate stop (``kill``), 1 = controlled stop. Bit 0 ignored.
    stop_enable : In(n_faults)
        Per fault bit: 1 = the fault stops motion, 0 = flag and IRQ only. Bit 0 ignored.
        Reset value: all ones except ``timing_wait`` (a step waited: a warning, not a stop).
    clear : In(n_faults)
        W1C mask, applied in cycles where ``clear_stb`` is high.
    clear_stb : In(1)
        Strobe applying ``clear``.
    material_clear : In(1)
        Strobe clearing ``material_event``.
    irq_enable : In(n_faults + 1)
        IRQ enable per fault bit; bit ``n_faults`` enables the material event.
    enable_request : In(n_axes)
        Host's drive enable request per axis.
    kill : Out(1)
        Immediate stop (level): no new step edge; the datapath aborts.
    stop_request : Out(1)
        Controlled stop (level).
    inhibit_pos, inhibit_neg : Out(n_axes)
        Per axis: no motion toward the positive (``limit_max``) / negative (``limit_min``) side.
    enable_allowed : Out(1)
        Drives may be enabled.
    enable : Out(n_axes)
        Drive enable pins: ``enable_request & enable_allowed``.
    faults : Out(n_faults)
        Sticky fault register (bit order in the module docstring).
    fault : Out(1)
        Any fault bit set.
    cause_valid : Out(1)
        A cause record is held.
    cause_source : Out(4)
        Fault bit index of the recorded first fault.
    cause_axis : Out(4)
        Axis of the recorded fault (limit, alarm, wiring); 0 for the others.
    cause_side : Out(1)
        For a limit fault: 0 = ``limit_min``, 1 = ``limit_max``; 0 otherwise.
    material_event : Out(1)
        Sticky: rising edge of the conditioned material sensor seen.
    irq : Out(1)
        Any enabled fault bit or the enabled material event.
    irq_pending : Out(n_faults + 1)
        ``Cat(faults, material_event) & irq_enable``.
    input_levels : Out(3 * n_axes + 2)
        Conditioned levels packed as in :func:`hdl.inputs.input_level_names`.
    """

    def __init__(self, n_axes: int = 4, n_ext: int = len(SPARE_NAMES)) -> None:
        if not isinstance(n_axes, int) or isinstance(n_axes, bool) or not 1 <= n_axes <= 16:
            self._MustUse__silence = True  # never elaborated: do not warn about it
            raise ValueError(f"Axis count must be an integer in 1..16, not {n_axes!r}")
        if not isinstance(n_ext, int) or isinstance(n_ext, bool) or not 0 <= n_ext <= 11:
            self._MustUse__silence = True
            raise ValueError(f"Spare fault count must be an integer in 0..11, not {n_ext!r}")
        self.n_axes = n_axes
        self.n_ext = n_ext
        self.n_faults = n_faults = len(FAULT_NAMES) + n_ext
        stop_init = (1 << n_faults) - 1
        if n_ext > SPARE_NAMES.index("timing_wait"):
            stop_init &= ~(1 << (len(FAULT_NAMES) + SPARE_NAMES.index("timing_wait")))
        self.stop_enable_init = stop_init
        super().__init__({
            "inputs": In(ConditionedSignature(n_axes)),
            "watchdog_expired": In(1),
            "ext_faults": In(max(n_ext, 1)),
            "idle": In(1),
            "reaction": In(n_faults),
            "stop_enable": In(n_faults, init=stop_init),
            "clear": In(n_faults),
            "clear_stb": In(1),
            "material_clear": In(1),
            "irq_enable": In(n_faults + 1),
            "enable_request": In(n_axes),
            "kill": Out(1),
            "stop_request": Out(1),
            "inhibit_pos": Out(n_axes),
            "inhibit_neg": Out(n_axes),
            "enable_allowed": Out(1),
            "enable": Out(n_axes),
            "faults": Out(n_faults),
            "fault": Out(1),
            "cause_valid": Out(1),
            "cause_source": Out(4),
            "cause_axis": Out(4),
            "cause_side": Out(1),
            "material_event": Out(1),
            "irq": Out(1),
            "irq_pending": Out(n_faults + 1),
            "input_levels": Out(3 * n_axes + 2),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        n = self.n_axes
        inp = self.inputs
        wipe = Signal(self.n_faults)  # bits being cleared this cycle
        m.d.comb += wipe.eq(self.clear & self.clear_stb.replicate(self.n_faults))

        # Latches, one per source and (where the source has one) per axis / side.
        estop_f = Signal()
        watchdog_f = Signal()
        spare_f = Signal(max(self.n_ext, 1))
        trip_min = Signal(n)
        trip_max = Signal(n)
        alarm_f = Signal(n)
        wiring_f = Signal(n)
        limit_halt = Signal()  # the limit's stop, acknowledged by a clear (see the docstring)

        # Next-state of every latch: set while the source is active, else hold unless wiped.
        wiring_in = inp.limit_min & inp.limit_max
        spare_in = self.ext_faults if self.n_ext else Const(0, 1)
        spare_wipe = wipe[5:] if self.n_ext else Const(0, 1)
        nxt = {
            "estop": Signal(), "watchdog": Signal(), "spare": Signal(len(spare_f)),
            "min": Signal(n), "max": Signal(n), "alarm": Signal(n), "wiring": Signal(n),
        }
        m.d.comb += [
            nxt["estop"].eq(inp.estop | (estop_f & ~wipe[0])),
            nxt["min"].eq(inp.limit_min | (trip_min & ~wipe[1].replicate(n))),
            nxt["max"].eq(inp.limit_max | (trip_max & ~wipe[1].replicate(n))),
            nxt["alarm"].eq(inp.alarm | (alarm_f & ~wipe[2].replicate(n))),
            nxt["watchdog"].eq(self.watchdog_expired | (watchdog_f & ~wipe[3])),
            nxt["wiring"].eq(wiring_in | (wiring_f & ~wipe[4].replicate(n))),
            nxt["spare"].eq(spare_in | (spare_f & ~spare_wipe)),
        ]
        new_trip = ((inp.limit_min & ~trip_min) | (inp.limit_max & ~trip_max)).any()
        faults_next = Signal(self.n_faults)
        m.d.comb += faults_next.eq(Cat(
            nxt["estop"], (nxt["min"] | nxt["max"]).any(), nxt["alarm"].any(), nxt["watchdog"],
            nxt["wiring"].any(), nxt["spare"][:self.n_ext] if self.n_ext else Cat(),
        ))

        # Registered fault bits.
        m.d.comb += [
            self.faults.eq(Cat(
                estop_f, (trip_min | trip_max).any(), alarm_f.any(), watchdog_f, wiring_f.any(),
                spare_f[:self.n_ext] if self.n_ext else Cat(),
            )),
            self.fault.eq(self.faults.any()),
            self.inhibit_pos.eq(inp.limit_max | trip_max),
            self.inhibit_neg.eq(inp.limit_min | trip_min),
            self.input_levels.eq(Cat(inp.estop, inp.limit_min, inp.limit_max, inp.alarm,
                                     inp.material)),
        ]

        # Stop reactions, combinational from the (registered) sources so they act this cycle;
        # a clear acts through the latches, one cycle later (no path from clear_stb to kill).
        active = Signal(self.n_faults)  # per source: wants motion stopped now
        spare_held = (spare_in | spare_f)[:self.n_ext] if self.n_ext else Cat()
        m.d.comb += active.eq(Cat(
            inp.estop | estop_f,
            new_trip | limit_halt,
            (inp.alarm | alarm_f).any(),
            self.watchdog_expired | watchdog_f,
            (wiring_in | wiring_f).any(),
            spare_held,
        ) & (self.stop_enable | 1))
        m.d.comb += [
            self.kill.eq(active[0] | (active[1:] & ~self.reaction[1:]).any()),
            self.stop_request.eq((active[1:] & self.reaction[1:]).any()),
        ]
        stopped = Signal()  # controlled stop finished: the datapath reported idle meanwhile
        m.d.comb += [
            self.enable_allowed.eq(~self.kill & ~(self.stop_request & (stopped | self.idle))),
            self.enable.eq(self.enable_request & self.enable_allowed.replicate(n)),
        ]

        # Material event and IRQ.
        material_prev = Signal()
        m.d.comb += [
            self.irq_pending.eq(Cat(self.faults, self.material_event) & self.irq_enable),
            self.irq.eq(self.irq_pending.any()),
        ]

        # Sequential part.
        m.d.sync += [
            estop_f.eq(nxt["estop"]),
            watchdog_f.eq(nxt["watchdog"]),
            spare_f.eq(nxt["spare"]),
            trip_min.eq(nxt["min"]),
            trip_max.eq(nxt["max"]),
            alarm_f.eq(nxt["alarm"]),
            wiring_f.eq(nxt["wiring"]),
            limit_halt.eq(new_trip | (limit_halt & ~wipe[1])),
            stopped.eq(self.stop_request & (stopped | self.idle)),
            material_prev.eq(inp.material),
            self.material_event.eq((inp.material & ~material_prev)
                                   | (self.material_event & ~self.material_clear)),
        ]
        self._cause(m, wipe, faults_next, nxt)
        return m

    def _cause(self, m: Module, wipe: Signal, faults_next: Signal, nxt: dict) -> None:
        """Capture the first fault's source, axis and side (priority in the module docstring)."""
        release = Signal()
        m.d.comb += release.eq((wipe >> self.cause_source)[0])
        order = [*CAUSE_PRIORITY, *range(len(FAULT_NAMES), self.n_faults)]
        per_axis = {4: (nxt["wiring"], None), 2: (nxt["alarm"], None), 1: (nxt["min"], nxt["max"])}
        with m.If(~self.cause_valid | release):
            m.d.sync += [self.cause_valid.eq(faults_next.any()), self.cause_source.eq(0),
                         self.cause_axis.eq(0), self.cause_side.eq(0)]
            # Later m.If bodies override earlier ones: walk priority lowest first.
            for source in reversed(order):
                with m.If(faults_next[source]):
                    m.d.sync += [self.cause_source.eq(source), self.cause_axis.eq(0),
                                 self.cause_side.eq(0)]
                    if source in per_axis:
                        first, second = per_axis[source]
                        for axis in reversed(range(self.n_axes)):
                            hit = first[axis] if second is None else first[axis] | second[axis]
                            with m.If(hit):
                                m.d.sync += self.cause_axis.eq(axis)
                                if second is not None:
                                    m.d.sync += self.cause_side.eq(~first[axis])
