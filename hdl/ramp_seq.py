"""Area-first ramp: :class:`hdl.ramp.AxisRamp`'s function computed in :data:`SEQ_RAMP_LATENCY`
cycles by one 52-bit adder, for the iCE40 build.

:class:`hdl.ramp.RampPipeline` accepts an axis every cycle and spends about 1,700 flip-flops
on it (and 1,800 iCE40 LUTs). The datapath needs one result per axis per tick (a tick is
more than 64 cycles on the 4-axis area-first build), so this unit takes one axis at a time,
in 560 flip-flops (its LUTs, as many as the pipeline's, are mostly operand multiplexers):
operands enter with ``in_valid`` in cycle ``e`` and the result is on the outputs with
``out_valid`` in cycle ``e + SEQ_RAMP_LATENCY``, the cycle in which the next axis may enter.
The result is the same integer function (``sim.model.ramp.ramp_tick``, low bits on the
ports), so only the datapath's sequencing differs: axis ``i`` enters in cycle
``tick + SEQ_RAMP_LATENCY * i``.

Ports as :class:`hdl.ramp.RampPipeline`'s, with the same meaning in every cycle that
carries a result (``out_valid``) and in the cycle before it (``next_*``), which is where the
datapath reads them; in between, ``vel_next`` and ``vel_next_zero`` need not agree and the
``next_*`` tags describe the axis in flight. ``flush`` in cycle ``f`` drops the axis that
entered in cycles ``f - SEQ_RAMP_LATENCY + 1 .. f``; a result already on the outputs in ``f``
keeps ``out_valid``. ``in_valid`` while an axis is in flight is not allowed (the datapath's
sequencer never does it).

The schedule: every step is one add or subtract ``X ± Y`` (the register picked for ``X``
and ``Y`` by the step), its result stored in a register, its sign or zero kept as a flag.
Registers are reused once their value is dead; names follow :mod:`sim.model.ramp`
(``r = |target - v|``, ``ms`` the acceleration toward the target, ``up = ms + J``,
``bm = brake + ms``, ``m'`` and ``brake'`` the new state, ``applied`` the step toward the
target):

====  ===========================================  ==========================================
step  adder                                        also
====  ===========================================  ==========================================
0     (entry)                                      V, R, M, B, A, J <- vel, target, a, brake,
                                                   accel, jerk
1     R <- R - V (``dv``)                          neg <- dv < 0; trap <- J == 0; a0 <- A == 0
2     R <- ±R (``r``)
3     M <- ±M (``ms``)                             r0 <- r == 0
4     U <- M + J (``up``; trapezoid: r)
5     A - U                                        le_a <- up <= A (r <= A); u_pos <- up > 0
6     BM <- B + M (``bm``)
7     T <- R - BM (``r - bm``)                     hold <- r >= bm
8     T - U                                        rise <- r - bm >= up
9     T <- M - J (``ms - J``)                      ms_ge_j <- ms >= J
10    R - J                                        r_lt_j <- r < J; U <- m' (a choice)
11    B - U (``brake - m'``)                       BM <- brake' (a choice)
12    applied - R (``applied``: a choice)          T <- applied; snap <- applied >= r (or the
                                                   trapezoid's)
13    (none)
14    V <- V ± (r if snap else T)                  vz <- the sum's low 46 bits are 0
15    M <- ±U (``a'``, 0 on an S-curve snap)       BM <- 0 on an S-curve snap
====  ===========================================  ==========================================

The step is a one-hot register, every flag a flip-flop, and the adder reads two operand
registers loaded in the step before (from the sum itself where a step reads the result of the
one before), so only the carry chain lies between two flip-flops, with a LUT level or two
behind it. (Step 13 is idle so that step 14's operand comes from the snap flip-flop, not from
step 12's carry chain.)

The trapezoid (``J == 0``) runs the same steps: its ``m'`` is ``ms`` (so ``a' = a``), its
``brake'`` is ``brake``, its ``applied`` is ``A`` and its snap is ``A == 0 or r <= A``.
"""

from __future__ import annotations

from amaranth import Cat, Const, Module, Mux, Signal, signed
from amaranth.lib import wiring

from sw.formats import VEL_ACC

from .ramp import RAMP_ACCEL_W, RAMP_JERK_W, RAMP_W, ramp_unit_members

__all__ = ["SEQ_RAMP_LATENCY", "SeqRamp"]

#: Cycles from operands in to result out of :class:`SeqRamp` (also the least spacing of two
#: entries).
SEQ_RAMP_LATENCY = 16

_W = 52  # every intermediate value of the rule fits (|d - up| < 2**51)
_STEPS = SEQ_RAMP_LATENCY - 1  # steps 1..15


class SeqRamp(wiring.Component):
    """One ramp tick in :data:`SEQ_RAMP_LATENCY` cycles on one adder (see the module doc)."""

    def __init__(self) -> None:
        super().__init__(ramp_unit_members())

    def elaborate(self, platform) -> Module:
        m = Module()
        VW = VEL_ACC.width
        V, R, M, B, U, BM, T = (Signal(signed(_W), name=n)
                                for n in ("V", "R", "M", "B", "U", "BM", "T"))
        A = Signal(RAMP_ACCEL_W)
        J = Signal(RAMP_JERK_W)
        stop, axis = Signal(), Signal(4)
        ph = Signal(_STEPS + 1)  # one-hot: ph[k] in step k (0 when idle)
        valid = Signal()
        vz = Signal(init=1)  # V == 0 out of reset
        # flags, each a flip-flop (so every choice below is made from registers)
        neg, le_a, hold, rise, ms_ge_j, r_lt_j, snap = (
            Signal(name=n) for n in ("neg", "le_a", "hold", "rise", "ms_ge_j", "r_lt_j",
                                     "snap"))
        trap, a0, r0, u_pos = (Signal(name=n) for n in ("trap", "a0", "r0", "u_pos"))

        Ax = Cat(A, Const(0, _W - RAMP_ACCEL_W)).as_signed()
        Jx = Cat(J, Const(0, _W - RAMP_JERK_W)).as_signed()

        # the adder: S = Xr + (Yr ^ sub) + sub on operand registers, each loaded in the step
        # before (with the sum itself where a step reads the one before's result), so that
        # only the carry chain sits between two flip-flops
        Xr, Yr = Signal(signed(_W)), Signal(signed(_W))
        sub = Signal()
        S = Signal(signed(_W))
        m.d.comb += S.eq(Xr + Mux(sub, ~Yr, Yr) + sub)
        s_neg = S[_W - 1]

        # entry and sequencing
        with m.If(self.in_valid & ~self.flush):
            m.d.sync += [
                V.eq(self.vel), R.eq(self.target), M.eq(self.a), B.eq(self.brake),
                A.eq(self.accel), J.eq(self.jerk), stop.eq(self.in_stop),
                axis.eq(self.in_axis), ph.eq(0b10),
            ]
        with m.Elif(self.flush):
            m.d.sync += ph.eq(0)
        with m.Else():
            m.d.sync += ph.eq(ph << 1)  # past step 15: 0
        m.d.sync += valid.eq(ph[_STEPS] & ~self.flush)

        # m' (step 10), brake' (11) and applied (12): choices among registers and flags
        ms_neg = M[_W - 1]
        raise_ = le_a & rise
        keep = Signal()  # trapezoid (m' = ms, so a' = a; brake' = brake), or hold
        lowered = Signal()
        m.d.comb += [keep.eq(trap | ~r0 & ~ms_neg & ~raise_ & hold),
                     lowered.eq(~trap & ~r0 & ~ms_neg & ~raise_ & ~hold)]
        m_new = Signal(signed(_W))
        with m.If(keep):
            m.d.comb += m_new.eq(M)
        with m.Elif(r0):
            m.d.comb += m_new.eq(0)
        with m.Elif(ms_neg):
            m.d.comb += m_new.eq(Mux(u_pos, 0, U))  # min(up, 0)
        with m.Elif(raise_):
            m.d.comb += m_new.eq(U)
        with m.Else():
            m.d.comb += m_new.eq(Mux(ms_ge_j, T, 0))  # max(ms - J, 0)
        # brake' without the lowered case (which is max(brake - m', 0), the sum itself)
        b_keep = Signal(signed(_W))
        with m.If(keep):
            m.d.comb += b_keep.eq(B)
        with m.Elif(r0 | ms_neg):
            m.d.comb += b_keep.eq(0)
        with m.Else():
            m.d.comb += b_keep.eq(BM)  # raised: brake + ms
        applied = Signal(signed(_W))
        # read in step 11 (U holds m' from step 10 on, r_lt_j is set in step 10)
        m.d.comb += applied.eq(Mux(trap, Ax, Mux(U == 0, Mux(r_lt_j, R, Jx), U)))

        with m.If(ph[1]):
            m.d.sync += [R.eq(S), neg.eq(s_neg), trap.eq(J == 0), a0.eq(A == 0)]
        with m.If(ph[2]):
            m.d.sync += R.eq(S)
        with m.If(ph[3]):
            m.d.sync += [M.eq(S), r0.eq(R == 0)]
        with m.If(ph[4]):
            m.d.sync += U.eq(Mux(trap, R, S))  # trapezoid: r, for step 5
        with m.If(ph[5]):
            m.d.sync += [le_a.eq(~s_neg), u_pos.eq(~U[_W - 1] & (U != 0))]
        with m.If(ph[6]):
            m.d.sync += BM.eq(S)
        with m.If(ph[7]):
            m.d.sync += [T.eq(S), hold.eq(~s_neg)]
        with m.If(ph[8]):
            m.d.sync += rise.eq(~s_neg)
        with m.If(ph[9]):
            m.d.sync += [T.eq(S), ms_ge_j.eq(~s_neg)]
        with m.If(ph[10]):
            m.d.sync += [r_lt_j.eq(s_neg), U.eq(m_new)]
        with m.If(ph[11]):
            m.d.sync += BM.eq(Mux(lowered & ~s_neg, S, Mux(lowered, 0, b_keep)))
        # step 12 (Xr = applied): S-curve: snap when r == 0 or applied >= 0 and applied >= r,
        # that is applied - r >= 0 (r >= 0); trapezoid: A == 0 or r <= A. A snap steps by r
        # (v + sign * r = target).
        with m.If(ph[12]):
            m.d.sync += [T.eq(Xr), snap.eq(Mux(trap, a0 | le_a, r0 | ~s_neg))]
        with m.If(ph[14]):
            m.d.sync += [V.eq(S), vz.eq(S[:VW] == 0)]
        with m.If(ph[15]):
            m.d.sync += M.eq(Mux(snap & ~trap, 0, S))
            with m.If(snap & ~trap):
                m.d.sync += BM.eq(0)

        # the operands of step k + 1, loaded in step k (at the entry: step 1's)
        x_next = _and_or([(ph[3] | ph[7], S), (ph[4], Ax), (ph[5] | ph[10], B),
                          (ph[6] | ph[9], R), (ph[8], M), (ph[11], applied), (ph[13], V)])
        y_next = _and_or([(ph[1] | ph[6] | ph[4] & ~trap, S), (ph[4] & trap | ph[11], R),
                          (ph[2] | ph[5], M), (ph[3] | ph[8] | ph[9], Jx),
                          (ph[7] | ph[14], U), (ph[10], m_new), (ph[13] & snap, R),
                          (ph[13] & ~snap, T)])
        sub_next = Mux(ph[1], s_neg, Mux(ph[2] | ph[13] | ph[14], neg, ~(ph[3] | ph[5])))
        with m.If(self.in_valid & ~self.flush):
            m.d.sync += [Xr.eq(self.target), Yr.eq(self.vel), sub.eq(1)]
        with m.Else():
            m.d.sync += [Xr.eq(x_next), Yr.eq(y_next), sub.eq(sub_next)]

        m.d.comb += [
            self.out_valid.eq(valid), self.out_stop.eq(stop), self.out_axis.eq(axis),
            self.vel_next.eq(V[:VW]), self.vel_next_zero.eq(vz),
            self.a_next.eq(M[:RAMP_W]), self.brake_next.eq(BM[:RAMP_W]),
            self.next_valid.eq(ph[_STEPS] & ~self.flush), self.next_stop.eq(stop),
            # the velocity is final from step 14 on: its zero flag is a flip-flop already
            self.next_axis.eq(axis), self.next_zero.eq(vz),
        ]
        return m


def _and_or(terms: list[tuple[object, object]]) -> object:
    """The OR of ``value if enable else 0`` (one-hot enables)."""
    out = 0
    for en, value in terms:
        out = out | Mux(en, value, 0)
    return out
