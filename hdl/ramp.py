"""Per-axis speed ramp: the next tick's velocity toward a target under an acceleration limit,
optionally jerk-limited (S-curve).

All quantities are in the interpolator's internal scale (``ACC_FRAC`` fraction bits per tick):
velocity ``v`` [steps/tick], acceleration limit ``A`` [steps/tick²], jerk ``J`` [steps/tick³].
``vel_next`` is combinational; the S-curve state (``a``, ``brake``) updates when ``step``.

Trapezoid (``J == 0``): ``v' = target`` if ``|target - v| <= A`` else ``v + sign * A``.
``A == 0`` means "no limit": ``v' = target`` (a stop deceleration of 0 is an immediate stop).

S-curve (``J > 0``), with ``r = |target - v|``, ``s = sign(target - v)``, ``m = s * a`` the
acceleration toward the target and ``brake`` the velocity change the ramp-down from ``m`` to 0
in steps of ``J`` still adds (``J k (k-1) / 2`` for ``m = k J``; never below 0):

1. ``r == 0``: ``a <- 0``, ``brake <- 0``.
2. ``m < 0`` (accelerating away, after a target change): ``m' = min(m + J, 0)``, ``brake <- 0``.
3. else, the jerk-down rule that prevents overshoot: raise to ``m + J`` if ``m + J <= A`` and
   ``r >= (m + J) + brake + m`` (after this tick the ramp-down still fits); else hold ``m`` if
   ``r >= m + brake``; else lower to ``max(m - J, 0)`` (``brake -= m'``).
4. The tick applies ``m'`` (``min(r, J)`` when ``m' == 0``, the final creep); if that reaches or
   passes the target, ``v' = target`` and ``a <- 0``, ``brake <- 0``.
"""

from __future__ import annotations

from amaranth import Module, Mux, Signal, signed, unsigned
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import VEL_ACC

__all__ = ["AxisRamp"]

_W = VEL_ACC.width + 2  # room for sums of velocity-sized terms


class AxisRamp(wiring.Component):
    """Velocity ramp generator for one axis.

    Members
    -------
    vel : In(signed(VEL_ACC.width))
        Current velocity [steps/tick, ACC_FRAC fraction bits].
    target : In(signed(VEL_ACC.width))
        Target velocity, same scale.
    accel : In(unsigned(VEL_ACC.width))
        Acceleration limit [steps/tick², ACC_FRAC fraction bits]; 0 = no limit.
    jerk : In(unsigned(VEL_ACC.width))
        Jerk limit [steps/tick³, ACC_FRAC fraction bits]; 0 = trapezoid.
    step : In(1)
        A ramp tick: update the S-curve state.
    clear : In(1)
        Zero the S-curve state (entering a new ramp).
    vel_next : Out(signed(VEL_ACC.width))
        Velocity after this tick.
    """


    def __init__(self) -> None:
        super().__init__({
            "vel": In(signed(VEL_ACC.width)),
            "target": In(signed(VEL_ACC.width)),
            "accel": In(unsigned(VEL_ACC.width)),
            "jerk": In(unsigned(VEL_ACC.width)),
            "step": In(1),
            "clear": In(1),
            "vel_next": Out(signed(VEL_ACC.width)),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        a = Signal(signed(_W))  # signed acceleration being applied
        brake = Signal(unsigned(_W))

        dv = Signal(signed(_W))
        r = Signal(unsigned(_W))
        neg = Signal()
        ms = Signal(signed(_W))  # acceleration toward the target
        m.d.comb += [
            dv.eq(self.target - self.vel),
            neg.eq(dv < 0),
            r.eq(Mux(neg, -dv, dv)),
            ms.eq(Mux(neg, -a, a)),
        ]
        J = self.jerk
        A = self.accel

        # trapezoid
        trap = Signal(signed(_W))
        m.d.comb += trap.eq(Mux((A == 0) | (r <= A), self.target,
                                Mux(neg, self.vel - A, self.vel + A)))

        # S-curve
        m_new = Signal(signed(_W))
        brake_new = Signal(unsigned(_W))
        up = Signal(unsigned(_W))
        m.d.comb += up.eq(ms + J)
        with m.If(r == 0):
            m.d.comb += [m_new.eq(0), brake_new.eq(0)]
        with m.Elif(ms < 0):
            m.d.comb += [m_new.eq(Mux(ms + J > 0, 0, ms + J)), brake_new.eq(0)]
        with m.Elif((up <= A) & (r >= up + brake + ms)):
            m.d.comb += [m_new.eq(up), brake_new.eq(brake + ms)]
        with m.Elif(r >= ms + brake):
            m.d.comb += [m_new.eq(ms), brake_new.eq(brake)]
        with m.Else():
            m.d.comb += m_new.eq(Mux(ms >= J, ms - J, 0))
            m.d.comb += brake_new.eq(Mux(brake > m_new, brake - m_new, 0))
        applied = Signal(signed(_W))
        m.d.comb += applied.eq(Mux(m_new == 0, Mux(r < J, r, J), m_new))
        snap = Signal()
        m.d.comb += snap.eq((r == 0) | ((applied >= 0) & (applied >= r)))
        scurve = Signal(signed(_W))
        moved = Mux(neg, self.vel - applied, self.vel + applied)
        m.d.comb += scurve.eq(Mux(snap, self.target, moved))

        m.d.comb += self.vel_next.eq(Mux(J == 0, trap, scurve))
        with m.If(self.clear):
            m.d.sync += [a.eq(0), brake.eq(0)]
        with m.Elif(self.step & (J != 0)):
            with m.If(snap):
                m.d.sync += [a.eq(0), brake.eq(0)]
            with m.Else():
                m.d.sync += [a.eq(Mux(neg, -m_new, m_new)), brake.eq(brake_new)]
        return m
