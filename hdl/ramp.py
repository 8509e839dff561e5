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

from amaranth import Cat, Const, Module, Mux, Signal, signed, unsigned
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import ACC_FRAC, ACCEL, JERK, VEL_ACC

__all__ = ["RAMP_ACCEL_W", "RAMP_JERK_W", "RAMP_LATENCY", "RAMP_W", "AxisRamp", "RampPipeline",
           "ramp_unit_members"]

#: Width of the ramp's internal arithmetic: room for sums of velocity-sized terms.
RAMP_W = VEL_ACC.width + 2
#: Cycles from operands in to result out of :class:`RampPipeline`.
RAMP_LATENCY = 6
#: Width of :class:`RampPipeline`'s ``accel``: the 32-bit ``ACCEL`` register at ``ACC_FRAC``
#: (the datapath feeds ``reg << 6``), so it never needs more bits.
RAMP_ACCEL_W = ACCEL.width + ACC_FRAC - ACCEL.frac
#: Width of :class:`RampPipeline`'s ``jerk``: the 32-bit ``JERK`` register is already at
#: ``ACC_FRAC``.
RAMP_JERK_W = JERK.width + ACC_FRAC - JERK.frac


def ramp_unit_members() -> dict[str, object]:
    """The ports of a time-shared ramp unit (:class:`RampPipeline`,
    :class:`hdl.ramp_seq.SeqRamp`)."""
    return {
        "in_valid": In(1), "in_stop": In(1), "in_axis": In(4),
        "vel": In(signed(VEL_ACC.width)), "target": In(signed(VEL_ACC.width)),
        "accel": In(unsigned(RAMP_ACCEL_W)), "jerk": In(unsigned(RAMP_JERK_W)),
        "a": In(signed(RAMP_W)), "brake": In(unsigned(RAMP_W)),
        "flush": In(1),
        "out_valid": Out(1), "out_stop": Out(1), "out_axis": Out(4),
        "vel_next": Out(signed(VEL_ACC.width)),
        "a_next": Out(signed(RAMP_W)), "brake_next": Out(unsigned(RAMP_W)),
        "vel_next_zero": Out(1),
        "next_valid": Out(1), "next_stop": Out(1), "next_axis": Out(4),
        "next_zero": Out(1),
    }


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


def _add1(m: Module, x, y, width: int) -> Signal:
    """``x + y + 1`` in ``width`` bits signed, the +1 as the adder's carry-in: ``x - r`` is
    ``_add1(m, x, ~r)`` with no inverter in front of the carry chain."""
    xe, ye, s = Signal(signed(width)), Signal(signed(width)), Signal(signed(width))
    m.d.comb += [xe.eq(x), ye.eq(y),
                 s.eq((Cat(Const(1, 1), xe) + Cat(Const(1, 1), ye))[1:])]
    return s


def _add3(m: Module, x, y, z, width: int, plus2: bool = False) -> Signal:
    """``x + y + z`` (``+ 2`` with ``plus2``) in ``width`` bits signed, as a carry-save layer
    (one LUT per bit for the sum, one for the carry) and a single carry chain: three
    operands cost one LUT level more than two, not a second chain. The ``+ 2`` is the
    shifted carry's free bit 0 and the chain's carry-in."""
    xe, ye, ze = (Signal(signed(width)) for _ in range(3))
    s, c = Signal(width), Signal(width)
    out = Signal(signed(width))
    m.d.comb += [xe.eq(x), ye.eq(y), ze.eq(z),
                 s.eq(xe ^ ye ^ ze), c.eq((xe & ye) | (xe & ze) | (ye & ze))]
    if plus2:  # s + (2c + 1) + 1
        m.d.comb += out.eq((Cat(Const(1, 1), s) + Cat(Const(1, 1), Const(1, 1), c))[1:])
    else:
        m.d.comb += out.eq(s + Cat(Const(0, 1), c))
    return out


class RampPipeline(wiring.Component):
    """:class:`AxisRamp`'s function split into :data:`RAMP_LATENCY` register stages. Operands
    enter with ``in_valid`` in cycle c; the result is on the outputs with ``out_valid`` in cycle
    ``c + RAMP_LATENCY`` (to be registered at its end). One axis may enter every cycle;
    ``flush`` in cycle f drops every operand that entered in cycles f - RAMP_LATENCY + 1 .. f
    (the result on the outputs in cycle f itself still has ``out_valid``: no gate after the
    stage-6 flip-flop).

    Every output comes straight from a stage-6 flip-flop: the velocity add happens before that
    register, so the consumer's logic starts at a flip-flop. Each operand is carried only as
    far as the last stage that reads it, and no cycle holds more than one carry chain in
    series with a few LUT levels:

    ====  ==================================================================================
    1     the operands as they came
    2     direction ``neg``, distance ``r = |target - v|`` (kept inverted), ``ms = ±a``
          toward the target
    3     ``up = ms + J``, ``dn = ms - J``, ``bm = brake + ms``; ``r`` against ``A``, ``J``, 0;
          the tests ``r >= bm`` (hold) and ``dn >= r``, each a three-operand sum, and
          ``q = bm - r - 1`` (that is ``-d - 1`` with ``d = r - bm``) for the raise test
    4     every branch of the rule but "raise" resolved (its step amount, new ``a`` and
          ``brake``, snap); ``up <= A`` for the raise test
    5     raise or not (``d >= up``, i.e. ``r >= up + brake + ms``) picks the result; amount
          and new ``a`` in one's complement when ``neg``
    6     ``vel_next = v ± amount``, ``a_next = ±m``, ``brake_next``, ``vel_next_zero``
    ====  ==================================================================================

    Snap (``v' = target``) is folded into the amount: ``v + sign * r == target``.

    Members
    -------
    in_valid, in_stop : In(1)
        Operands valid; stop-mode tag carried along.
    in_axis : In(4)
        Axis tag carried along.
    vel, target, a, brake : In
        As :class:`AxisRamp`.
    accel : In(unsigned(RAMP_ACCEL_W))
        As :class:`AxisRamp`, but only :data:`RAMP_ACCEL_W` bits wide: the datapath feeds
        a 32-bit ``ACCEL`` register shifted to ``ACC_FRAC`` (``reg << 6``).
    jerk : In(unsigned(RAMP_JERK_W))
        As :class:`AxisRamp`, but only :data:`RAMP_JERK_W` bits wide: the 32-bit ``JERK``
        register as it is.
    flush : In(1)
        Invalidate every stage at the end of this cycle.
    out_valid, out_stop, out_axis : Out
        The tags of the result on the outputs.
    vel_next, a_next, brake_next : Out
        As :class:`AxisRamp`.
    vel_next_zero : Out(1)
        ``vel_next == 0``, from its own stage-6 flip-flop (no compare after the outputs).
    next_valid, next_stop, next_axis, next_zero : Out
        What ``out_valid``, ``out_stop``, ``out_axis`` and ``vel_next_zero`` will be in the
        next cycle (the inputs of their flip-flops, ``flush`` applied), for a consumer that
        registers a decision on the next result a cycle ahead.
    """

    def __init__(self) -> None:
        super().__init__(ramp_unit_members())

    def elaborate(self, platform) -> Module:
        m = Module()
        VW = VEL_ACC.width
        # Value ranges behind the widths (VW = 46, RAMP_W = 48; the ports bound the operands):
        # |r| <= 2**46 - 1; ms = ±a in [-(2**47 - 1), 2**47] -> 49 bits signed; up = ms + J and
        # dn = ms - J stay within ±(2**47 + 2**32) -> 49 bits; bm = brake + ms < 1.5 * 2**48 ->
        # 50 bits; bdn = brake - dn < 2**48 + 2**47 + 2**32 -> 50 bits.
        MW = RAMP_W + 1
        # The outputs are the low VW / RAMP_W bits of exact integer results (as before), and
        # + and ^ commute with that truncation: the step amount needs only VW bits and the new
        # ``a`` RAMP_W bits once the decisions (made on full-width values) are taken.

        # tags, one set per stage 1..6
        ok = [Signal(name=f"ok{k}") for k in range(1, RAMP_LATENCY + 1)]
        stop = [Signal(name=f"stop{k}") for k in range(1, RAMP_LATENCY + 1)]
        axis = [Signal(4, name=f"axis{k}") for k in range(1, RAMP_LATENCY + 1)]
        m.d.sync += [ok[0].eq(self.in_valid & ~self.flush), stop[0].eq(self.in_stop),
                     axis[0].eq(self.in_axis)]
        for k in range(1, RAMP_LATENCY):
            m.d.sync += [ok[k].eq(ok[k - 1] & ~self.flush), stop[k].eq(stop[k - 1]),
                         axis[k].eq(axis[k - 1])]
        # the velocity rides to stage 5, where the final add reads it
        v = [Signal(signed(VW), name=f"v{k}") for k in range(1, 6)]
        m.d.sync += v[0].eq(self.vel)
        m.d.sync += [v[k].eq(v[k - 1]) for k in range(1, 5)]
        neg = [Signal(name=f"neg{k}") for k in range(2, 6)]  # neg[0] is stage 2
        m.d.sync += [neg[k].eq(neg[k - 1]) for k in range(1, 4)]

        # stage 1: the operands as they came (the datapath's operand mux ends here)
        t1 = Signal(signed(VW))
        A1 = Signal(RAMP_ACCEL_W)
        J1 = Signal(RAMP_JERK_W)
        a1 = Signal(signed(RAMP_W))
        b1 = Signal(RAMP_W)
        m.d.sync += [t1.eq(self.target), A1.eq(self.accel), J1.eq(self.jerk), a1.eq(self.a),
                     b1.eq(self.brake)]

        # 1 -> 2: p = t + ~v = t - v - 1 and dv = p + 1 (carry-in) share one inverter, and
        # v - t = ~p, so |dv| is a mux, not a negation after the subtraction. The distance is
        # kept inverted, nr = ~r = -r - 1: a subtraction "x - r" is then x + nr + 1, an adder
        # with a carry-in and no inverter in front (on iCE40 an inverter costs a LUT a bit).
        nv1, te1 = Signal(signed(VW + 1)), Signal(signed(VW + 1))
        m.d.comb += [nv1.eq(~v[0]), te1.eq(t1)]
        p = Signal(signed(VW + 1))
        m.d.comb += p.eq(te1 + nv1)
        dv = _add1(m, te1, nv1, VW + 1)
        nr2 = Signal(VW)
        ms2 = Signal(signed(MW))
        A2, J2, b2 = Signal(RAMP_ACCEL_W), Signal(RAMP_JERK_W), Signal(RAMP_W)
        trap2, A0_2, az2, bz2 = Signal(), Signal(), Signal(), Signal()
        m.d.sync += [
            neg[0].eq(dv < 0), nr2.eq(Mux(dv < 0, p, ~dv)),
            ms2.eq(Mux(dv < 0, -a1, a1)),
            A2.eq(A1), J2.eq(J1), b2.eq(b1),
            trap2.eq(J1 == 0), A0_2.eq(A1 == 0), az2.eq(a1 == 0), bz2.eq(b1 == 0),
        ]

        # 2 -> 3: candidate accelerations (toward the target), r against the limits
        nr3, ms3, up3, dn3 = Signal(VW), Signal(signed(MW)), Signal(signed(MW)), Signal(signed(MW))
        bm3 = Signal(signed(MW + 1))
        A3, b3 = Signal(RAMP_ACCEL_W), Signal(RAMP_W)
        # the trapezoid's amount (r if it snaps, else A) or the S-curve's creep min(r, J)
        alt3 = Signal(VW)
        rleA, rleJ = Signal(), Signal()
        trap3, A0_3, az3, bz3 = Signal(), Signal(), Signal(), Signal()
        r0_3, rleA3, rleJ3 = Signal(), Signal(), Signal()
        up_sum, bm_sum = Signal(signed(MW)), Signal(signed(MW + 1))
        m.d.comb += [up_sum.eq(ms2 + J2), bm_sum.eq(b2 + ms2)]
        # the 3 -> 4 branch decisions hold (r >= bm) and dnger (dn >= r) from flip-flops:
        # q = bm - r - 1 = brake + ms + nr and dn - r = ms + ~J + nr + 2, three operands each
        nrx2 = Cat(nr2, Const(1, 1)).as_signed()  # -r - 1, sign-extended
        q_sum = _add3(m, nrx2, b2, ms2, MW + 2)
        dr_sum = _add3(m, ms2, Cat(~J2, Const(1, 1)).as_signed(), nrx2, MW + 2, plus2=True)
        q3, hold3, dnger3 = Signal(signed(MW + 2)), Signal(), Signal()
        m.d.sync += [q3.eq(q_sum), hold3.eq(q_sum < 0), dnger3.eq(dr_sum >= 0)]
        m.d.sync += [
            nr3.eq(nr2), ms3.eq(ms2), A3.eq(A2), b3.eq(b2),
            up3.eq(up_sum), dn3.eq(ms2 - J2), bm3.eq(bm_sum),
            trap3.eq(trap2), A0_3.eq(A0_2), az3.eq(az2), bz3.eq(bz2),
            r0_3.eq(nr2.all()), rleA3.eq(rleA), rleJ3.eq(rleJ),
            # ~nr2 = r: the inversion folds into the mux
            alt3.eq(Mux(trap2, Mux(A0_2 | rleA, ~nr2, A2), Mux(rleJ, ~nr2, J2))),
        ]
        # r <= X for X < 2**w: r's bits from w up are 0 and X - r[:w] >= 0 (w + 1 bits)
        def r_le(x, w):
            nr_lo = Cat(nr2[:w], Const(1, 1)).as_signed()  # -r[:w] - 1
            return nr2[w:].all() & (_add1(m, x, nr_lo, w + 2) >= 0)
        m.d.comb += [rleA.eq(r_le(A2, RAMP_ACCEL_W)), rleJ.eq(r_le(J2, RAMP_JERK_W))]

        # 3 -> 4: resolve every branch but "raise". With r = 0, away = ms < 0, hold = r >= bm:
        #   away:  m' = min(up, 0); it creeps (min(r, J)) when up >= 0 and then snaps iff r <= J
        #   hold:  m' = ms; creeps iff ms == 0 (a == 0); else snaps iff ms >= r, which with
        #          r >= ms + brake means brake == 0 and r == bm
        #   down:  m' = max(dn, 0); snaps iff dn >= r (dn > 0), else creeps
        #   raise: m' = up > 0; r >= up + bm >= up, so it snaps iff bm == 0 and r == up, and
        #          then r == up: the amount is up either way
        # A creep's amount is min(r, J) (alt3; it snaps iff r <= J), a snap's is r.
        # (Kept in terms of "~nr3" where the inversion is free, see 1 -> 2.)
        away, upneg, hold, upleA = Signal(), Signal(), Signal(), Signal()
        dnpos, dnger, req = Signal(), Signal(), Signal()
        r3 = Signal(VW)  # only where the inversion folds into the LUT: equality, mux input
        q = Signal(signed(MW + 2))  # bm - r - 1 = -(r - bm) - 1
        bdn = Signal(signed(MW + 1))
        m.d.comb += [
            r3.eq(~nr3),
            away.eq(ms3 < 0), upneg.eq(up3 < 0),
            # A < 2**RAMP_ACCEL_W: compare only the low bits
            upleA.eq((up3 < 0) | ((up3[RAMP_ACCEL_W:] == 0) & (up3[:RAMP_ACCEL_W] <= A3))),
            q.eq(q3), hold.eq(hold3), req.eq(r3 == bm3),
            dnpos.eq(dn3 > 0), dnger.eq(dnger3), bdn.eq(b3 - dn3),
        ]
        # hold and dnger come from flip-flops (made in 2 -> 3); they pick between values
        # muxed in parallel, so the only carry chains here (away, upneg, dnpos, upleA, bdn)
        # meet one or two LUT levels. "down" = none of trapezoid, r == 0, away, hold.
        down = Signal()
        m.d.comb += down.eq(~trap3 & ~r0_3 & ~away & ~hold)
        # amount when not down: alt3 for the trapezoid, r == 0 (creep min(0, J) = 0), away
        # with up >= 0 and hold with ms == 0; up when away and up < 0; else ms (a hold that
        # snaps has r == bm == ms)
        amt_e = Signal(RAMP_W)
        amt_d = Signal(RAMP_W)
        sel_up, sel_ms = Signal(), Signal()
        m.d.comb += [
            sel_up.eq(~trap3 & ~r0_3 & away & upneg),
            sel_ms.eq(~trap3 & ~r0_3 & ~away & ~az3),
            amt_e.eq(Mux(sel_up, up3, Mux(sel_ms, ms3, alt3))),
            amt_d.eq(Mux(dnpos & dnger, r3, Mux(dnpos, dn3, alt3))),  # r3 = ~nr3 folds in
        ]
        snap_e, snap_fb, zero_fb = Signal(), Signal(), Signal()
        m.d.comb += [
            snap_e.eq(Mux(trap3, A0_3 | rleA3,
                          r0_3 | Mux(away, ~upneg & rleJ3, (az3 & rleJ3) | (bz3 & req)))),
            snap_fb.eq(Mux(down, Mux(dnpos, dnger, rleJ3), snap_e)),
            # every case with m' == 0 (the amount may differ: creep), and every snap
            zero_fb.eq(~trap3 & (snap_fb | (away & ~upneg) | (~down & ~away & az3)
                                 | (down & ~dnpos))),
        ]
        # Step amount toward the target, mod 2**RAMP_W. Without the trapezoid it is also m'
        # wherever a' is not forced to 0 (zero_fb: snaps and m' == 0), so a' = sign * amount;
        # the trapezoid keeps a' = a = sign * ms.
        amt_fb4 = Signal(RAMP_W)
        ms4, trap4 = Signal(RAMP_W), Signal()
        bn_fb4 = Signal(RAMP_W)
        m.d.sync += [
            amt_fb4.eq(Mux(down, amt_d, amt_e)),
            ms4.eq(ms3), trap4.eq(trap3),
        ]
        # brake: 0 when away (and r == 0, which snaps); max(brake - dn, 0) when down with
        # dn > 0; else unchanged. A snap's 0 is applied a cycle later (bsnap4), off this
        # cycle's longest path.
        bsnap4 = Signal()
        m.d.sync += bsnap4.eq(~trap3 & snap_fb)
        with m.If((~trap3 & away) | (down & dnpos & (bdn < 0))):
            m.d.sync += bn_fb4.eq(0)
        with m.Elif(down & dnpos):
            m.d.sync += bn_fb4.eq(bdn)
        with m.Else():
            m.d.sync += bn_fb4.eq(b3)
        # the raise branch
        # Where raise is a candidate, 0 < up <= A < 2**RAMP_ACCEL_W (J > 0, ms >= 0, up <= A)
        # and 0 <= d = r - bm <= r < 2**VW (hold), so q = -d - 1 fits VW + 1 bits: up4 and q4
        # are kept that narrow; they are read only under cand_up4.
        up4 = Signal(RAMP_ACCEL_W)
        q4 = Signal(signed(VW + 1))
        snap_up4, cand_up4, zero_fb4 = Signal(), Signal(), Signal()
        bn_up4 = Signal(RAMP_W)
        # the raise's snap (bm == 0 and r == up): equalities of this stage's registers, not
        # tests after the sums' carry chains in 2 -> 3
        snap_up = Signal()
        m.d.comb += snap_up.eq((bm3 == 0) & (r3 == up3))
        m.d.sync += [
            up4.eq(up3), q4.eq(q), zero_fb4.eq(zero_fb),
            snap_up4.eq(snap_up),
            # up > 0 here, so r >= up + bm implies hold (d >= 0)
            cand_up4.eq(~trap3 & ~r0_3 & ~away & hold & upleA),
            bn_up4.eq(Mux(snap_up, 0, bm3)),
        ]

        # 4 -> 5: raise iff r >= up + bm, i.e. up <= d, i.e. up + q < 0. Amount and m' leave
        # in one's complement when neg (x ^ -1 = -x - 1); the +1 rides the next add's carry-in.
        raise_ = Signal()
        m.d.comb += raise_.eq(cand_up4 & (up4 + q4 < 0))
        nv = Signal(VW)
        na = Signal(RAMP_W)
        m.d.comb += [nv.eq(-neg[2]), na.eq(-neg[2])]  # all ones when neg
        amtx5, mx5, bn5 = Signal(VW), Signal(RAMP_W), Signal(RAMP_W)
        zero5 = Signal()
        m.d.sync += [
            amtx5.eq(Mux(raise_, up4, amt_fb4) ^ nv),
            mx5.eq(Mux(raise_, up4, Mux(trap4, ms4, amt_fb4)) ^ na),
            zero5.eq(Mux(raise_, snap_up4, zero_fb4)),
            bn5.eq(Mux(raise_, bn_up4, Mux(bsnap4, 0, bn_fb4))),
        ]

        # 5 -> 6: v + sign * amount = v + amtx5 + neg; a' = sign * m' = mx5 + neg. The zero
        # test of the sum sits after its carry chain here, so the consumer gets it from a
        # flip-flop. (A chain-free form, bit i of v ^ amtx5 == carry into bit i, measured 80
        # LUTs more for no gain in Fmax.)
        vel6, an6, bn6 = Signal(signed(VW)), Signal(signed(RAMP_W)), Signal(RAMP_W)
        vz6 = Signal(init=1)  # matches vel6 == 0 out of reset too
        n5 = neg[3]
        s = Signal(VW + 1)
        m.d.comb += s.eq(Cat(n5, v[4]) + Cat(n5, amtx5))
        m.d.sync += [
            vel6.eq(s[1:]),
            vz6.eq(s[1:] == 0),
            an6.eq(Mux(zero5, 0, mx5 + n5)),
            bn6.eq(bn5),
        ]

        m.d.comb += [
            self.out_valid.eq(ok[-1]), self.out_stop.eq(stop[-1]),
            self.out_axis.eq(axis[-1]),
            self.vel_next.eq(vel6), self.vel_next_zero.eq(vz6),
            self.a_next.eq(an6), self.brake_next.eq(bn6),
            self.next_valid.eq(ok[-2] & ~self.flush), self.next_stop.eq(stop[-2]),
            self.next_axis.eq(axis[-2]), self.next_zero.eq(s[1:] == 0),
        ]
        return m
