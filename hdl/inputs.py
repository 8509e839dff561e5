"""Input conditioning: 2-FF synchroniser, polarity and a programmable debouncer per input pin.

Every field input of the motion core (E-stop, per-axis limit_min / limit_max, per-axis servo
alarm, material sensor) passes the same chain, so all of them have the same, documented latency::

    pin --FF--FF--> (xor active_low) --> debouncer --> conditioned level (1 = active)

Timing, in clock cycles (cycle ``c`` is sampled by the rising edge that ends it):

* The synchroniser delays the pin by 2 cycles: ``synced(c) = pin(c - 2)``.
* The debouncer holds an accepted level ``L`` and counts how many consecutive cycles the
  synchronised level has differed from ``L``. On the edge where that count reaches
  ``D = max(debounce, 1)`` the new level is accepted. So, with ``D`` the effective setting:

  - a pin pulse (either direction) shorter than ``D`` cycles never changes the output;
  - a pulse of ``D`` cycles or longer always does, and the output pulse has the same length
    (the output is the pin delayed by ``2 + D`` cycles);
  - latency pin → conditioned output is exactly ``2 + D`` cycles (3 cycles with no debounce).

* ``debounce`` = 0 and ``debounce`` = 1 both mean "no debounce": a single-cycle pulse passes.
* Changing ``debounce`` takes effect immediately: the running count is compared with the new
  value every cycle.

Prescaled (``debounce_shift`` = k > 0, the area-first iCE40 build: k = 8, 5.12 us at 50 MHz):
the run counters count the ticks of one shared prescaler (high in every cycle ``c`` with
``c % 2**k == 2**k - 1``) instead of cycles, so each is k bits narrower. The setting is
rounded up to ticks and registered: ``m(c) = 0`` for ``debounce(c - 1) <= 1``, else
``ceil(debounce(c - 1) / 2**k)`` (at most ``2**(width - k) - 1``; ``debounce(-1) = 0``). A run
that starts in cycle ``a`` is accepted in the first cycle ``t`` with ``ticks in [a, t) >=
m(t)``, visible from ``t + 1``: at once for ``m = 0`` (the latency 3 of no debounce), else in
the cycle after its ``m``-th tick, so after between ``(m - 1) * 2**k + 1`` and ``m * 2**k``
cycles of stability: ``debounce`` to within ``2**k`` cycles either way.

Polarity: E-stop is always active-low (a broken wire or a missing connector reads as an E-stop,
and no register write can turn that off). Limits and servo alarms default to active-low
(normally-closed switches, alarm outputs that open on fault), the material sensor to
active-high; each of these has a run-time ``*_active_low`` port. The synchroniser flip-flops
start at the inactive level of the default polarity so that a reset never shows a spurious fault.
"""

from __future__ import annotations

from amaranth import Cat, Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.cdc import FFSynchronizer
from amaranth.lib.wiring import In, Out

__all__ = [
    "DEBOUNCE_SHIFT",
    "SYNC_STAGES",
    "ConditionedSignature",
    "DebounceCounter",
    "Debouncer",
    "InputConditioner",
    "input_level_names",
]

SYNC_STAGES = 2  # flip-flops of the synchroniser: the fixed part of every input's latency
DEBOUNCE_SHIFT = 8  # the area-first build's debounce prescaler: 2**8 cycles a tick


def _reject(component: object, message: str) -> ValueError:
    """A ValueError for a bad constructor argument; the half-built component must not warn."""
    component._MustUse__silence = True  # it is never elaborated, which is the point
    return ValueError(message)


def _check_axes(n_axes: object) -> int:
    if not isinstance(n_axes, int) or isinstance(n_axes, bool) or not 1 <= n_axes <= 16:
        raise ValueError(f"Axis count must be an integer in 1..16, not {n_axes!r}")
    return n_axes


def input_level_names(n_axes: int) -> list[str]:
    """Bit order of the packed conditioned-input vector (bit 0 first), for status registers.

    ``estop, limit_min[0..n), limit_max[0..n), alarm[0..n), material``: ``3 * n_axes + 2`` bits.
    """
    n_axes = _check_axes(n_axes)
    return (
        ["estop"]
        + [f"limit_min[{a}]" for a in range(n_axes)]
        + [f"limit_max[{a}]" for a in range(n_axes)]
        + [f"alarm[{a}]" for a in range(n_axes)]
        + ["material"]
    )


class ConditionedSignature(wiring.Signature):
    """Conditioned input levels, 1 = active (after polarity), as driven by the conditioner.

    Members
    -------
    estop : Out(1)
        E-stop pressed (or its wire broken).
    limit_min, limit_max : Out(n_axes)
        Per-axis limit switch at the negative / positive end of travel tripped.
    alarm : Out(n_axes)
        Per-axis servo drive alarm.
    material : Out(1)
        Material sensor sees a part (not a fault).
    """

    def __init__(self, n_axes: int) -> None:
        n_axes = _check_axes(n_axes)
        super().__init__({
            "estop": Out(1),
            "limit_min": Out(n_axes),
            "limit_max": Out(n_axes),
            "alarm": Out(n_axes),
            "material": Out(1),
        })


class DebounceCounter(wiring.Component):
    """The debouncer's state, given the complement of its setting (``debounce_n = ~debounce``).

    Same behaviour as :class:`Debouncer`. The run counter holds the run length *including* this
    cycle (``count + 1``; 1 after a clear), so the acceptance test ``count + 1 >=
    max(debounce, 1)`` is ``run >= debounce`` (``run >= 1`` makes 0 act as 1): one bare carry
    chain, ``run + debounce_n + 1`` carries out iff ``run >= debounce``, with no adder in front
    of it. The complement is paid once where the setting is shared.

    Prescaled (``prescaled``): the counter counts the ``stb`` ticks of the run before this
    cycle (0 after a clear) and ``debounce_n`` is ``~m``, the setting in ticks (the module doc).

    Parameters
    ----------
    width : int
        Width of the run counter and of ``debounce_n`` [bits].
    prescaled : bool
        Count ``stb`` ticks instead of cycles.

    Members
    -------
    i : In(1)
        Synchronised level.
    debounce_n : In(width)
        ``~debounce``: the complemented stability setting [cycles], compared every cycle.
    stb : In(1), only with ``prescaled``
        The prescaler's tick.
    o : Out(1)
        Accepted level, registered; resets to 0 (inactive).
    """

    def __init__(self, width: int, prescaled: bool = False) -> None:
        if not isinstance(width, int) or isinstance(width, bool) or not 1 <= width <= 32:
            raise _reject(self, f"Debounce width must be an integer in 1..32 bits, not {width!r}")
        self._width = width
        self._prescaled = bool(prescaled)
        super().__init__({"i": In(1), "debounce_n": In(width), "o": Out(1),
                          **({"stb": In(1)} if prescaled else {})})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        # Cycles the input has differed from the accepted level, this one included (if it does);
        # prescaled: ticks of the run before this cycle.
        first = 0 if self._prescaled else 1
        run = Signal(self._width, init=first)
        reached = Signal()
        m.d.comb += reached.eq((run + self.debounce_n + 1)[self._width])  # run >= debounce
        with m.If((self.i == self.o) | reached):
            m.d.sync += run.eq(first)
        with m.Else():
            # Cannot wrap: the clear above fires once run reaches debounce <= 2**width - 1.
            m.d.sync += run.eq(run + (self.stb if self._prescaled else 1))
        with m.If(reached):
            m.d.sync += self.o.eq(self.i)
        return m


class Debouncer(wiring.Component):
    """Accept a level change only after it has been stable for ``debounce`` cycles.

    A :class:`DebounceCounter` fed with ``~debounce``; the :class:`InputConditioner` shares
    one complemented setting between all its counters instead.

    Parameters
    ----------
    width : int
        Width of the ``debounce`` count [bits].

    Members
    -------
    i : In(1)
        Synchronised level.
    debounce : In(width)
        Required stability [cycles]; 0 and 1 both mean no filtering.
    o : Out(1)
        Accepted level, registered; resets to 0 (inactive). Follows ``i`` exactly
        ``max(debounce, 1)`` cycles late when ``i`` is stable that long, never otherwise.
    """

    def __init__(self, width: int) -> None:
        if not isinstance(width, int) or isinstance(width, bool) or not 1 <= width <= 32:
            raise _reject(self, f"Debounce width must be an integer in 1..32 bits, not {width!r}")
        self._width = width
        super().__init__({"i": In(1), "debounce": In(width), "o": Out(1)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.counter = counter = DebounceCounter(self._width)
        m.d.comb += [
            counter.i.eq(self.i),
            counter.debounce_n.eq(~self.debounce),
            self.o.eq(counter.o),
        ]
        return m


class InputConditioner(wiring.Component):
    """Synchronise, apply polarity to and debounce every field input of the motion core.

    Parameters
    ----------
    n_axes : int
        Number of axes (one limit_min, limit_max and alarm input each), default 4.
    debounce_width : int
        Width of the ``debounce`` port [bits], 16..32, default 24 (the DEBOUNCE register; 335 ms
        at 50 MHz).
    debounce_shift : int
        0 (default): debounce counted in cycles; k in 1..8: in ticks of a shared ``2**k``-cycle
        prescaler, the setting rounded up to ticks (the module doc).

    Members
    -------
    estop_pin : In(1)
        Raw E-stop pin, always active-low (0 = stop).
    limit_min_pin, limit_max_pin : In(n_axes)
        Raw limit switch pins per axis (bit = axis).
    alarm_pin : In(n_axes)
        Raw servo alarm pins per axis.
    material_pin : In(1)
        Raw material sensor pin.
    debounce : In(debounce_width)
        Debounce setting [cycles] shared by every input; 0 or 1 = none. See the module docstring.
    limit_min_active_low, limit_max_active_low, alarm_active_low : In(n_axes)
        Per-input polarity, 1 = active-low; reset value all ones.
    material_active_low : In(1)
        Material sensor polarity, 1 = active-low; reset value 0 (active-high).
    conditioned : Out(ConditionedSignature(n_axes))
        Debounced levels, 1 = active, registered; ``2 + max(debounce, 1)`` cycles after the pin.
    """

    def __init__(self, n_axes: int = 4, debounce_width: int = 24,
                 debounce_shift: int = 0) -> None:
        try:
            n_axes = _check_axes(n_axes)
        except ValueError as error:
            raise _reject(self, str(error)) from None
        if (
            not isinstance(debounce_width, int)
            or isinstance(debounce_width, bool)
            or not 16 <= debounce_width <= 32
        ):
            raise _reject(
                self, f"Debounce width must be an integer in 16..32 bits, not {debounce_width!r}"
            )
        if (not isinstance(debounce_shift, int) or isinstance(debounce_shift, bool)
                or not 0 <= debounce_shift <= 8):
            raise _reject(self, f"Debounce shift must be an integer in 0..8, not "
                                f"{debounce_shift!r}")
        self.n_axes = n_axes
        self.debounce_width = debounce_width
        self.debounce_shift = debounce_shift
        ones = (1 << n_axes) - 1
        super().__init__({
            "estop_pin": In(1, init=1),
            "limit_min_pin": In(n_axes, init=ones),
            "limit_max_pin": In(n_axes, init=ones),
            "alarm_pin": In(n_axes, init=ones),
            "material_pin": In(1),
            "debounce": In(debounce_width),
            "limit_min_active_low": In(n_axes, init=ones),
            "limit_max_active_low": In(n_axes, init=ones),
            "alarm_active_low": In(n_axes, init=ones),
            "material_active_low": In(1, init=0),
            "conditioned": Out(ConditionedSignature(n_axes)),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        n = self.n_axes
        ones = (1 << n) - 1
        # One complemented setting for every debouncer (they share it).
        k = self.debounce_shift
        cw = self.debounce_width - k  # the run counters' width
        debounce_n = Signal(cw, init=(1 << cw) - 1 if k else 0)  # (prescaled: ~0 at reset)
        if k:  # prescaled: the setting in ticks, rounded up and registered (the module doc)
            pre, stb = Signal(k), Signal()
            m.d.sync += [pre.eq(pre + 1), stb.eq(pre == (1 << k) - 2)]
            d = self.debounce
            up = Signal(cw + 1)
            m.d.comb += up.eq((d + ((1 << k) - 1)) >> k)
            ticks = Mux(d[1:] == 0, 0, Mux(up[cw], (1 << cw) - 1, up[:cw]))
            m.d.sync += debounce_n.eq(~ticks)
        else:
            m.d.comb += debounce_n.eq(~self.debounce)
        # (raw pin, active_low, conditioned output, inactive raw level at reset) per group; the
        # estop polarity is the constant 1 on purpose (see the module docstring).
        groups = [
            (self.estop_pin, 1, self.conditioned.estop, 1),
            (self.limit_min_pin, self.limit_min_active_low, self.conditioned.limit_min, ones),
            (self.limit_max_pin, self.limit_max_active_low, self.conditioned.limit_max, ones),
            (self.alarm_pin, self.alarm_active_low, self.conditioned.alarm, ones),
            (self.material_pin, self.material_active_low, self.conditioned.material, 0),
        ]
        for index, (pin, active_low, out, idle_level) in enumerate(groups):
            width = len(out)
            synced = Signal(width, name=f"synced{index}", init=idle_level)
            m.submodules[f"sync{index}"] = FFSynchronizer(
                pin, synced, init=idle_level, stages=SYNC_STAGES
            )
            levels = []
            for bit in range(width):
                deb = DebounceCounter(cw, prescaled=bool(k))
                m.submodules[f"debounce{index}_{bit}"] = deb
                m.d.comb += [deb.i.eq(synced[bit] ^ _bit(active_low, bit)),
                             deb.debounce_n.eq(debounce_n)]
                if k:
                    m.d.comb += deb.stb.eq(stb)
                levels.append(deb.o)
            m.d.comb += out.eq(Cat(*levels))
        return m


def _bit(value: Signal | int, bit: int) -> Signal | int:
    """Bit ``bit`` of a polarity port, or of a hard-wired constant polarity."""
    return (value >> bit) & 1 if isinstance(value, int) else value[bit]
