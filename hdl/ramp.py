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

import itertools

from amaranth import Module, Mux, Signal, signed, unsigned
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import VEL_ACC

__all__ = ["RAMP_LATENCY", "RAMP_W", "AxisRamp", "RampPipeline"]

#: Width of the ramp's internal arithmetic: room for sums of velocity-sized terms.
RAMP_W = VEL_ACC.width + 2
#: Cycles from operands in to result out of :class:`RampPipeline`.
RAMP_LATENCY = 6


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


class RampPipeline(wiring.Component):
    """:class:`AxisRamp`'s function split into :data:`RAMP_LATENCY` register stages, so no
    cycle holds more than two wide carry chains. Operands enter with ``in_valid`` in cycle c;
    the result is on the outputs with ``out_valid`` in cycle ``c + RAMP_LATENCY`` (to be
    registered at its end). One axis may enter every cycle; ``flush`` drops everything.

    Members
    -------
    in_valid, in_stop : In(1)
        Operands valid; stop-mode tag carried along.
    in_axis : In(4)
        Axis tag carried along.
    vel, target, accel, jerk, a, brake : In
        As :class:`AxisRamp`.
    flush : In(1)
        Invalidate every stage.
    out_valid, out_stop, out_axis : Out
        The tags of the result on the outputs.
    vel_next, a_next, brake_next : Out
        As :class:`AxisRamp`.
    """

    def __init__(self) -> None:
        super().__init__({
            "in_valid": In(1), "in_stop": In(1), "in_axis": In(4),
            "vel": In(signed(VEL_ACC.width)), "target": In(signed(VEL_ACC.width)),
            "accel": In(unsigned(VEL_ACC.width)), "jerk": In(unsigned(VEL_ACC.width)),
            "a": In(signed(RAMP_W)), "brake": In(unsigned(RAMP_W)),
            "flush": In(1),
            "out_valid": Out(1), "out_stop": Out(1), "out_axis": Out(4),
            "vel_next": Out(signed(VEL_ACC.width)),
            "a_next": Out(signed(RAMP_W)), "brake_next": Out(unsigned(RAMP_W)),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        W = RAMP_W + 2
        # tags and pass-through operands, one set per stage 1..6
        stages = []
        for k in range(1, RAMP_LATENCY + 1):
            stages.append({
                "ok": Signal(name=f"ok{k}"), "stop": Signal(name=f"stop{k}"),
                "axis": Signal(4, name=f"axis{k}"),
                "v": Signal(signed(VEL_ACC.width), name=f"v{k}"),
                "t": Signal(signed(VEL_ACC.width), name=f"t{k}"),
                "A": Signal(unsigned(VEL_ACC.width), name=f"A{k}"),
                "J": Signal(unsigned(VEL_ACC.width), name=f"J{k}"),
                "a": Signal(signed(RAMP_W), name=f"a{k}"),
                "b": Signal(unsigned(RAMP_W), name=f"b{k}"),
            })
        s1, s2, s3, s4, s5, s6 = stages
        m.d.sync += [s1["ok"].eq(self.in_valid & ~self.flush), s1["stop"].eq(self.in_stop),
                     s1["axis"].eq(self.in_axis), s1["v"].eq(self.vel), s1["t"].eq(self.target),
                     s1["A"].eq(self.accel), s1["J"].eq(self.jerk), s1["a"].eq(self.a),
                     s1["b"].eq(self.brake)]
        for prev, nxt in itertools.pairwise(stages):
            for key in prev:
                m.d.sync += nxt[key].eq(prev[key])
            m.d.sync += nxt["ok"].eq(prev["ok"] & ~self.flush)

        # stage 1 -> 2: difference and the negated acceleration
        dv2, na2 = Signal(signed(W)), Signal(signed(W))
        m.d.sync += [dv2.eq(s1["t"] - s1["v"]), na2.eq(-s1["a"])]
        # 2 -> 3: direction, distance, acceleration toward the target
        neg3, r3, ms3 = Signal(), Signal(unsigned(W)), Signal(signed(W))
        m.d.sync += [neg3.eq(dv2 < 0), r3.eq(Mux(dv2 < 0, -dv2, dv2)),
                     ms3.eq(Mux(dv2 < 0, na2, s2["a"]))]
        # 3 -> 4: the two partial sums
        neg4, r4, ms4 = Signal(), Signal(unsigned(W)), Signal(signed(W))
        up4, bm4 = Signal(signed(W)), Signal(signed(W))
        m.d.sync += [neg4.eq(neg3), r4.eq(r3), ms4.eq(ms3),
                     up4.eq(ms3 + s3["J"]), bm4.eq(s3["b"] + ms3)]
        # 4 -> 5: the S-curve decision
        J4, A4 = s4["J"], s4["A"]
        neg5, r5, bm5, m5 = Signal(), Signal(unsigned(W)), Signal(signed(W)), Signal(signed(W))
        br5 = Signal(3)  # 0: r == 0 or away, 1: up, 2: hold, 3: down
        trap5, tsnap5, rltj5 = Signal(), Signal(), Signal()
        m.d.sync += [neg5.eq(neg4), r5.eq(r4), bm5.eq(bm4), trap5.eq(J4 == 0),
                     tsnap5.eq((A4 == 0) | (r4 <= A4)), rltj5.eq(r4 < J4)]
        with m.If(r4 == 0):
            m.d.sync += [m5.eq(0), br5.eq(0)]
        with m.Elif(ms4 < 0):
            m.d.sync += [m5.eq(Mux(up4 > 0, 0, up4)), br5.eq(0)]
        with m.Elif((up4 <= A4) & (r4 >= up4 + bm4)):
            m.d.sync += [m5.eq(up4), br5.eq(1)]
        with m.Elif(r4 >= bm4):
            m.d.sync += [m5.eq(ms4), br5.eq(2)]
        with m.Else():
            m.d.sync += [m5.eq(Mux(ms4 >= J4, ms4 - J4, 0)), br5.eq(3)]
        # 5 -> 6: new brake, step amount, snap
        neg6, m6, bn6 = Signal(), Signal(signed(W)), Signal(unsigned(W))
        amt6, snap6, trap6 = Signal(signed(W)), Signal(), Signal()
        b5 = s5["b"]
        amount = Signal(signed(W))
        m.d.comb += amount.eq(Mux(trap5, s5["A"], Mux(m5 == 0, Mux(rltj5, r5, s5["J"]), m5)))
        m.d.sync += [neg6.eq(neg5), m6.eq(m5), trap6.eq(trap5), amt6.eq(amount),
                     snap6.eq(Mux(trap5, tsnap5, (r5 == 0) | ((amount >= 0) & (amount >= r5))))]
        with m.Switch(br5):
            with m.Case(1):
                m.d.sync += bn6.eq(bm5)
            with m.Case(2):
                m.d.sync += bn6.eq(b5)
            with m.Case(3):
                m.d.sync += bn6.eq(Mux(b5 > m5, b5 - m5, 0))
            with m.Default():
                m.d.sync += bn6.eq(0)
        # stage 6 outputs
        m.d.comb += [
            self.out_valid.eq(s6["ok"] & ~self.flush), self.out_stop.eq(s6["stop"]),
            self.out_axis.eq(s6["axis"]),
            self.vel_next.eq(Mux(snap6, s6["t"], s6["v"] + Mux(neg6, -amt6, amt6))),
        ]
        with m.If(trap6):
            m.d.comb += [self.a_next.eq(s6["a"]), self.brake_next.eq(s6["b"])]
        with m.Elif(~snap6):
            m.d.comb += [self.a_next.eq(Mux(neg6, -m6, m6)), self.brake_next.eq(bn6)]
        return m
