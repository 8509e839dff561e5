"""Host heartbeat watchdog: a sticky ``expired`` when the host stays silent too long.

Arming: the watchdog counts only after the first ``kick`` (heartbeat strobe) seen while
``period`` is non-zero, so a freshly reset core whose host has not started yet never faults. A
``kick`` while ``period`` is 0 is ignored; writing ``period`` = 0 disarms the watchdog and drops
``expired``, and a later non-zero ``period`` waits again for a first kick.

Timing, in clock cycles (cycle ``c`` is sampled by the rising edge that ends it): with a kick in
cycle ``k`` and ``P`` = ``period``, the next kick is in time in any cycle up to ``k + P``; if
there is none in cycles ``k + 1 .. k + P``, ``expired`` reads 1 from cycle ``k + P + 1`` on.
So bus silence longer than ``P`` cycles gives ``expired`` after exactly ``P + 1`` cycles, and the
interlocks (which react combinationally to ``expired``) kill or stop in that same cycle: well
inside the ``P + 2`` bound. The count is compared with ``period`` every cycle, so lowering the
period expires at once when the silence already exceeds it.

``expired`` is sticky: only the next kick (or ``period`` = 0) clears it; the interlocks latch
their own ``watchdog`` fault bit, which the host clears after kicking.
"""

from __future__ import annotations

from amaranth import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

__all__ = ["Watchdog"]


class Watchdog(wiring.Component):
    """Heartbeat watchdog with a programmable period in clock cycles.

    Parameters
    ----------
    period_width : int
        Width of ``period`` [bits], 24..32, default 32 (86 s at 50 MHz; 1 ms = 50 000 cycles).

    Members
    -------
    period : In(period_width)
        Longest allowed gap between kicks [cycles]; 0 disables (and disarms) the watchdog.
    kick : In(1)
        Heartbeat strobe, one cycle per host write of the dedicated heartbeat register.
    armed : Out(1)
        Counting: a kick has been seen since ``period`` became non-zero.
    expired : Out(1)
        Sticky: the host missed its deadline; cleared by the next kick or ``period`` = 0.
    """

    def __init__(self, period_width: int = 32) -> None:
        if (
            not isinstance(period_width, int)
            or isinstance(period_width, bool)
            or not 24 <= period_width <= 32
        ):
            self._MustUse__silence = True  # never elaborated: do not warn about it
            raise ValueError(
                f"Watchdog period width must be an integer in 24..32 bits, not {period_width!r}"
            )
        self.period_width = period_width
        super().__init__({
            "period": In(period_width),
            "kick": In(1),
            "armed": Out(1),
            "expired": Out(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        # ~(cycles since the last kick) [cycles], 1 right after a kick; frozen once expired so
        # it cannot wrap. Held complemented so that the deadline test needs neither an adder
        # nor an inverter in front of its carry chain (see ``reached``). Loaded by every kick
        # and read only while armed, so its reset value is never seen: 0, which an iCE40
        # flip-flop powers up to without inverters.
        since_n = Signal(self.period_width)
        kicked = ~1 % (1 << self.period_width)
        # since >= period, i.e. period + ~since carries out of the port's width iff it does not.
        reached = ~(self.period + since_n)[self.period_width]
        with m.If(~self.period.any()):
            m.d.sync += [self.armed.eq(0), self.expired.eq(0)]
        with m.Elif(self.kick):
            m.d.sync += [self.armed.eq(1), self.expired.eq(0), since_n.eq(kicked)]
        with m.Elif(self.armed & ~self.expired):
            # Expire on the edge that ends cycle k + P (since = P there).
            with m.If(reached):
                m.d.sync += self.expired.eq(1)
            with m.Else():
                m.d.sync += since_n.eq(since_n - 1)
        return m
