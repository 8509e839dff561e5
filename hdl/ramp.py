"""Per-axis speed ramp: the next tick's velocity toward a target under an acceleration limit,
optionally jerk-limited (S-curve).

All quantities are in the interpolator's internal scale (``ACC_FRAC`` fraction bits per tick):
velocity ``v`` [steps/tick], acceleration limit ``A`` [steps/tick²], jerk ``J`` [steps/tick³].
The block is combinational: the S-curve state (``a``, ``brake``) comes in and goes out.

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

__all__ = ["RAMP_W", "AxisRamp"]

#: Width of the ramp's internal arithmetic: room for sums of velocity-sized terms.
RAMP_W = VEL_ACC.width + 2


class AxisRamp(wiring.Component):
    """One ramp tick (combinational). The datapath time-shares one instance over its axes and
    keeps each axis' S-curve state (``a``, ``brake``) in its own registers.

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
    a, brake : In(signed(RAMP_W)), In(unsigned(RAMP_W))
        S-curve state before the tick.
    vel_next : Out(signed(VEL_ACC.width))
        Velocity after the tick.
    a_next, brake_next : Out(signed(RAMP_W)), Out(unsigned(RAMP_W))
        S-curve state after the tick (unchanged for the trapezoid, 0 when the target is hit).
    """

    def __init__(self) -> None:
        super().__init__({
            "vel": In(signed(VEL_ACC.width)),
            "target": In(signed(VEL_ACC.width)),
            "accel": In(unsigned(VEL_ACC.width)),
            "jerk": In(unsigned(VEL_ACC.width)),
            "a": In(signed(RAMP_W)),
            "brake": In(unsigned(RAMP_W)),
            "vel_next": Out(signed(VEL_ACC.width)),
            "a_next": Out(signed(RAMP_W)),
            "brake_next": Out(unsigned(RAMP_W)),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        a, brake = self.a, self.brake
        dv = Signal(signed(RAMP_W))
        r = Signal(unsigned(RAMP_W))
        neg = Signal()
        ms = Signal(signed(RAMP_W))  # acceleration toward the target
        m.d.comb += [
            dv.eq(self.target - self.vel),
            neg.eq(dv < 0),
            r.eq(Mux(neg, -dv, dv)),
            ms.eq(Mux(neg, -a, a)),
        ]
        J = self.jerk
        A = self.accel
        trapezoid = J == 0

        # S-curve decision
        m_new = Signal(signed(RAMP_W))
        brake_new = Signal(unsigned(RAMP_W))
        up = Signal(unsigned(RAMP_W))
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

        # one shared velocity adder for both ramp kinds
        amount = Signal(signed(RAMP_W))
        snap = Signal()
        with m.If(trapezoid):
            m.d.comb += [amount.eq(A), snap.eq((A == 0) | (r <= A))]
        with m.Else():
            m.d.comb += amount.eq(Mux(m_new == 0, Mux(r < J, r, J), m_new))
            m.d.comb += snap.eq((r == 0) | ((amount >= 0) & (amount >= r)))
        m.d.comb += self.vel_next.eq(Mux(snap, self.target,
                                         self.vel + Mux(neg, -amount, amount)))
        with m.If(trapezoid):
            m.d.comb += [self.a_next.eq(a), self.brake_next.eq(brake)]
        with m.Elif(~snap):
            m.d.comb += [self.a_next.eq(Mux(neg, -m_new, m_new)), self.brake_next.eq(brake_new)]
        return m
