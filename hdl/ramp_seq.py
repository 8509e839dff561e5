"""Area-first ramp: :class:`hdl.ramp.AxisRamp`'s function computed in :data:`SEQ_RAMP_LATENCY`
cycles by one 52-bit adder whose operands live in two block-RAM register files, for the
iCE40 build.

:class:`hdl.ramp.RampPipeline` accepts an axis every cycle and spends about 1,700 flip-flops
on it (and 1,800 iCE40 LUTs). The datapath needs one result per axis per tick (a tick is
more than 64 cycles on the 4-axis area-first build), so this unit takes one axis at a time:
operands enter with ``in_valid`` in cycle ``e`` and the result is on the outputs with
``out_valid`` in cycle ``e + SEQ_RAMP_LATENCY``, the cycle in which the next axis may enter.
The result is the same integer function (``sim.model.ramp.ramp_tick``, low bits on the
ports), so only the datapath's sequencing differs: axis ``i`` enters in cycle
``tick + SEQ_RAMP_LATENCY * i``.

Ports as :class:`hdl.ramp.RampPipeline`'s but two. An operand port must hold its value for
the cycles :attr:`SeqRamp.operand_cycles` gives, counted from the entry: ``accel`` and
``jerk`` from the cycle after it through step 5 (the datapath reads both from block RAM),
``target``, ``a`` and ``brake`` in the entry cycle and ``vel`` through step 8, where they are
written to a register file (no flip-flop keeps a copy). And there is no ``vel_next``: the new
velocity leaves as its change ``vel' - vel`` on the d2 service's bus (``svc_sum`` with
``svc_valid``, ``svc_axis_out`` and ``vel_delta``) in the cycle before ``out_valid``, which
the axis' interpolator adds to its own ``vel`` (so its velocity needs no fourth source);
``vel_next_zero`` still says whether ``vel'`` is 0. ``a_next`` and ``brake_next`` hold the
result only in the cycle with ``out_valid``, the ``next_*`` tags in the cycle before it,
which is where the datapath reads them; in between they carry intermediate values (the
``next_*`` tags describe the axis in flight). ``flush`` in cycle ``f`` drops the axis that
entered in cycles ``f - SEQ_RAMP_LATENCY + 1 .. f`` (and its ``vel_delta``); a result already
on the outputs in ``f`` keeps ``out_valid``. ``in_valid`` while an axis is in flight is not
allowed (the datapath's sequencer never does it).

The schedule: every step is one add or subtract ``X ± Y``. ``X`` is a word of register file
``rf_x`` or the bypass register ``PX``, ``Y`` a word of ``rf_y`` or ``PY``; the words are
read in the step before (a block RAM's registered read), and both bypass registers hold the
sum of the step before (at the entry: the target and the velocity), which the files cannot
return yet. A sum that a later step reads is written to both files (the writes column; ``x``
or ``y``: one file only); a sign or zero is kept as a flag. Choices (``m'``, ``brake'``,
``applied``) are made by picking the word a later step reads, so no value is copied. Names
follow :mod:`sim.model.ramp` (``r = |target - v|``, ``ms`` the acceleration toward the
target, ``up = ms + J``, ``bm = brake + ms``):

====  ==========================  ========================  ================================
step  adder                       writes (x: rf_x, y: rf_y)  also
====  ==========================  ========================  ================================
0     (entry)                     x B <- brake, y M <- a    PX, PY <- target, vel
1     target - vel (``dv``)       x A <- accel, y J <- jerk neg <- dv < 0; trap <- J == 0;
                                                            a0 <- A == 0; t0 <- target == 0
2     0 ± dv (``r``)              R
3     0 ± a (``ms``)              M                         r0 <- r == 0
4     ms + J (``up``)             U                         mz <- ms == 0; msn <- ms < 0
5     A - up (trapezoid: A - r)   x J <- jerk, y A <- accel le_a; up_nn <- up >= 0
6     B + M (``bm``)              BM
7     R - bm                                                hold <- r >= bm
8     (r - bm) - U                x V <- vel                rise <- r - bm >= up
9     M - J                       T                         ms_ge_j
10    R - J                                                 r_lt_j; m' picked (M, Z, U or T)
                                                            with its zero test
11    B - m'                      BN                        brake' picked (B, Z, BM or BN);
                                                            applied picked (A, R, J or m')
12    applied - R                                           snap
13    V ± applied                                           vz <- ``vel' == 0``: t0 on a snap,
                                                            else the sum's low 46 bits are 0
14    0 ± (r if snap else                                   (the change ``vel' - vel``: PX in
      applied)                                              step 15, ``vel_delta``)
15    0 ± m' (0 on an S-curve                               (PX = a')
      snap)
16    (result)                                              brake_next = rf_x brake' (Z on an
                                                            S-curve snap), a_next = PX
====  ==========================  ========================  ================================

Word ``Z`` is never written: it reads 0 (the files' initial value). A snap sets ``vel' =
target`` (``vel ± r``), so ``vel'`` is 0 there iff the target is. The trapezoid
(``J == 0``) runs the same steps: its ``m'`` is ``ms`` (so ``a' = a``), its ``brake'`` is
``brake``, its ``applied`` is ``A`` and its snap is ``A == 0 or r <= A``.

The d2 service. Outside a sequence (in Run, while no axis ramps) the adder and ``rf_x``
keep each axis' forward-difference ``d2`` for the interpolators, which then have no ``d2``
register or adder of their own (word ``D2 + a``): ``svc_read`` in cycle ``c`` (never with an
axis in flight or entering) reads axis ``svc_axis``'s word (``svc_load``: 0 instead) and
takes ``svc_y``, cycle ``c + 1`` adds them and writes the sum back, and in cycle ``c + 2``
the sum is on ``svc_sum`` with ``svc_valid``. One read per cycle, pipelined, but not one
axis in two cycles in a row (its word is written in the second). The datapath
feeds it the segment FIFO's hand-outs: a record's ``d2`` word after a load (``svc_load``)
and its ``d3`` after each advance, so ``d2 <- d2 + d3``.

Between two flip-flops there is a block RAM's read port (or a bypass register), one LUT
(the operand select, with the subtract's inversion) and the carry chain, then the register
file's write select. On the 4-axis iCE40 build this unit costs 715 LUT4 with its d2 service
(session 11, with copies of its operands: 724, and 695 without the service) and 8 of the 32
block RAMs (909 with the collision logic Yosys adds to files that do not leave collisions
undefined, :mod:`hdl.bram`; the flip-flop version: 1,668 LUT4).
"""

from __future__ import annotations

from typing import ClassVar

from amaranth import Module, Mux, Signal, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import VEL_ACC

from .bram import bram, read_data
from .onehot import and_or
from .ramp import RAMP_W, ramp_unit_members

__all__ = ["SEQ_RAMP_LATENCY", "SeqRamp"]

#: Cycles from operands in to result out of :class:`SeqRamp` (also the least spacing of two
#: entries).
SEQ_RAMP_LATENCY = 16

_W = 52  # every intermediate value of the rule fits (|d - up| < 2**51)
_STEPS = SEQ_RAMP_LATENCY - 1  # steps 1..15
# register-file words (Z is never written: it reads 0; an address with no step
# enabled is 0, word Z)
_Z, _A, _B, _V, _J, _R, _M, _U, _BM, _T, _BN = range(11)
_D2 = 16  # rf_x words 16 + a: axis a's d2 (the d2 service)
_SVC_AXES = 16  # axes the d2 service can serve (in_axis is 4 bits)


class SeqRamp(wiring.Component):
    """One ramp tick in :data:`SEQ_RAMP_LATENCY` cycles on one adder (see the module doc).

    Each operand port must hold its value in the cycles :attr:`operand_cycles` names.
    """

    #: The cycles, counted from the entry (the cycle of ``in_valid``), from the first to the
    #: last in which each operand is read (its port must hold it throughout).
    operand_cycles: ClassVar[dict[str, tuple[int, int]]] = {
        "target": (0, 0), "a": (0, 0), "brake": (0, 0), "vel": (0, 8),
        "accel": (1, 5), "jerk": (1, 5)}

    def __init__(self) -> None:
        members = ramp_unit_members()
        del members["vel_next"]  # (the velocity change instead: vel_delta)
        super().__init__({
            **members, "vel_delta": Out(1),
            "svc_read": In(1), "svc_load": In(1), "svc_axis": In(4),
            "svc_y": In(signed(_W)),
            "svc_valid": Out(1), "svc_axis_out": Out(4), "svc_sum": Out(signed(_W)),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        VW = VEL_ACC.width
        ph = Signal(_STEPS + 1)  # one-hot: ph[k] in step k (0 when idle)
        go = Signal()
        valid = Signal()
        vz = Signal(init=1)  # vel_next == 0 out of reset
        stop, axis = Signal(), Signal(4)
        # flags, each a flip-flop (so every choice below is made from registers)
        neg, le_a, hold, rise, ms_ge_j, r_lt_j, snap = (
            Signal(name=n) for n in ("neg", "le_a", "hold", "rise", "ms_ge_j", "r_lt_j",
                                     "snap"))
        trap, a0, r0, up_nn, msn, mz, m0, t0 = (
            Signal(name=n) for n in ("trap", "a0", "r0", "up_nn", "msn", "mz", "m0", "t0"))
        mp, ap, bp = (Signal(4, name=n) for n in ("m_ptr", "applied_ptr", "brake_ptr"))
        # the register files, one per adder operand (each a block RAM: one read, one write
        # port); word Z is never written and reads 0. No step uses a word read in the cycle
        # it is written (the bypass registers serve that step), so collisions are left
        # undefined (hdl.bram; the tests poison them)
        m.submodules.rf_x = rf_x = bram(_W, _D2 + _SVC_AXES, block=True)
        m.submodules.rf_y = rf_y = bram(_W, 16, block=True)
        xr, xw = rf_x.read_port(), rf_x.write_port()
        yr, yw = rf_y.read_port(), rf_y.write_port()
        xr_data, yr_data = read_data(m, xr, xw, "rf_x"), read_data(m, yr, yw, "rf_y")

        # the adder: S = X + (Y ^ sub) + sub, each operand a register-file word read in the
        # step before or the bypass register PX / PY (the sum of the step before; at the
        # entry the target and the velocity)
        PX, PY = Signal(signed(_W), name="PX"), Signal(signed(_W), name="PY")
        xb, yb, sub = Signal(), Signal(), Signal()
        X, Y, S = Signal(signed(_W)), Signal(signed(_W)), Signal(signed(_W))
        m.d.comb += [
            go.eq(self.in_valid & ~self.flush),
            X.eq(Mux(xb, PX, xr_data.as_signed())),
            Y.eq(Mux(yb, PY, yr_data.as_signed())),
            S.eq(X + Mux(sub, ~Y, Y) + sub),
        ]
        s_neg = S[_W - 1]
        with m.If(go):
            m.d.sync += [PX.eq(self.target), PY.eq(self.vel)]
        with m.Elif(self.svc_read):
            m.d.sync += [PX.eq(S), PY.eq(self.svc_y)]
        with m.Else():
            m.d.sync += [PX.eq(S), PY.eq(S)]
        px_zero = Signal()
        m.d.comb += px_zero.eq(PX == 0)

        # entry and sequencing
        with m.If(go):
            m.d.sync += [stop.eq(self.in_stop), axis.eq(self.in_axis), ph.eq(0b10)]
        with m.Elif(self.flush):
            m.d.sync += ph.eq(0)
        with m.Else():
            m.d.sync += ph.eq(ph << 1)  # past step 15: 0
        last = Signal()  # step 15 of an axis that is not flushed: its result lands next
        m.d.comb += last.eq(ph[_STEPS] & ~self.flush)
        m.d.sync += valid.eq(last)

        # m' (step 10), its zero test, brake' (11) and applied (11): register-file words
        # chosen from the flags (no value is copied)
        raise_ = le_a & rise
        keep = Signal()  # trapezoid (m' = ms, so a' = a; brake' = brake), or hold
        lowered = Signal()
        m.d.comb += [keep.eq(trap | ~r0 & ~msn & ~raise_ & hold),
                     lowered.eq(~trap & ~r0 & ~msn & ~raise_ & ~hold)]
        mp_now, m0_now = Signal(4), Signal()
        with m.If(keep):
            m.d.comb += [mp_now.eq(_M), m0_now.eq(mz)]
        with m.Elif(r0):
            m.d.comb += [mp_now.eq(_Z), m0_now.eq(1)]
        with m.Elif(msn):  # min(up, 0)
            m.d.comb += [mp_now.eq(Mux(up_nn, _Z, _U)), m0_now.eq(up_nn)]
        with m.Elif(raise_):  # up = ms + J > 0 (ms >= 0, J > 0)
            m.d.comb += mp_now.eq(_U)
        with m.Else():  # max(ms - J, 0)
            m.d.comb += [mp_now.eq(Mux(ms_ge_j, _T, _Z)), m0_now.eq(~ms_ge_j | px_zero)]
        ap_now = Signal(4)
        m.d.comb += ap_now.eq(Mux(trap, _A, Mux(m0, Mux(r_lt_j, _R, _J), mp)))
        bp_now = Signal(4)
        with m.If(lowered):  # max(brake - m', 0)
            m.d.comb += bp_now.eq(Mux(s_neg, _Z, _BN))
        with m.Elif(keep):
            m.d.comb += bp_now.eq(_B)
        with m.Elif(r0 | msn):
            m.d.comb += bp_now.eq(_Z)
        with m.Else():  # raised: brake + ms
            m.d.comb += bp_now.eq(_BM)
        snap_zero = snap & ~trap  # an S-curve snap: a' = 0 and brake' = 0

        with m.If(ph[1]):  # accel and jerk come a cycle after the entry; PX = target
            m.d.sync += [neg.eq(s_neg), t0.eq(px_zero),
                         trap.eq(self.jerk == 0), a0.eq(self.accel == 0)]
        with m.If(ph[3]):
            m.d.sync += r0.eq(px_zero)  # PX = r
        with m.If(ph[4]):
            m.d.sync += [mz.eq(px_zero), msn.eq(PX[_W - 1])]  # PX = ms
        with m.If(ph[5]):  # PY = up
            m.d.sync += [le_a.eq(~s_neg), up_nn.eq(~PY[_W - 1])]
        with m.If(ph[7]):
            m.d.sync += hold.eq(~s_neg)
        with m.If(ph[8]):
            m.d.sync += rise.eq(~s_neg)
        with m.If(ph[9]):
            m.d.sync += ms_ge_j.eq(~s_neg)
        with m.If(ph[10]):  # PX = ms - J
            m.d.sync += [r_lt_j.eq(s_neg), mp.eq(mp_now), m0.eq(m0_now)]
        with m.If(ph[11]):
            m.d.sync += [ap.eq(ap_now), bp.eq(bp_now)]
        # S-curve: snap when r == 0 or applied >= r (applied >= 0 then); trapezoid: A == 0
        # or r <= A. A snap steps by r (v + sign * r = target).
        with m.If(ph[12]):
            m.d.sync += snap.eq(Mux(trap, a0 | le_a, r0 | ~s_neg))
        with m.If(ph[13]):  # the new velocity: target on a snap, else this sum
            m.d.sync += vz.eq(Mux(snap, t0, S[:VW] == 0))

        # the operands of step k + 1, chosen in step k: (X word, X bypass, Y word, Y bypass,
        # subtract); the words are read in step k, the bypass registers hold step k's sum
        x_addr, y_addr = Signal(range(_D2 + _SVC_AXES)), Signal(4)
        # the d2 service: read in c (the word, or Z for a load), X + PY in c + 1
        svc_wr, svc_out = Signal(name="svc_write"), Signal(name="svc_out")
        svc_a, svc_a_out = Signal(4, name="svc_write_axis"), Signal(4, name="svc_out_axis")
        m.d.sync += [svc_wr.eq(self.svc_read), svc_a.eq(self.svc_axis),
                     svc_out.eq(svc_wr), svc_a_out.eq(svc_a)]
        # in step 15 PX holds the velocity change of the axis in flight (vel_delta, the cycle
        # before its result)
        m.d.comb += [self.svc_valid.eq(svc_out | last),
                     self.svc_axis_out.eq(Mux(ph[_STEPS], axis, svc_a_out)),
                     self.vel_delta.eq(last), self.svc_sum.eq(PX)]
        with m.If(go):
            m.d.sync += [xb.eq(1), yb.eq(1), sub.eq(1)]  # target - vel
        with m.Elif(self.svc_read):
            m.d.sync += [xb.eq(0), yb.eq(1), sub.eq(0)]  # d2 word (or Z) + PY
        with m.Else():
            m.d.sync += [xb.eq(ph[3] | ph[7]),
                         yb.eq(ph[1] | ph[4] & ~trap | ph[6]),
                         sub.eq(Mux(ph[1], s_neg,
                                    Mux(ph[2] | ph[12] | ph[13] | ph[14], neg,
                                        ~(ph[3] | ph[5]))))]
        m.d.comb += [
            x_addr.eq(and_or([(ph[4], _A), (ph[5] | ph[10], _B), (ph[6] | ph[9], _R),
                             (ph[8], _M), (ph[11], ap_now), (ph[12], _V),
                             (ph[15] & ~snap_zero, bp),
                             (self.svc_read & ~self.svc_load, _D2 + self.svc_axis)])),
            y_addr.eq(and_or([(ph[2] | ph[5], _M), (ph[3] | ph[8] | ph[9], _J),
                             (ph[4] | ph[11], _R), (ph[7], _U), (ph[10], mp_now),
                             (ph[12], ap), (ph[13], Mux(snap, _R, ap)),
                             (ph[14] & ~snap_zero, mp)])),
            xr.addr.eq(x_addr), yr.addr.eq(y_addr),
        ]

        # the writes: a step's sum, or an entry operand in a step whose sum is not kept
        m.d.comb += [
            xw.en.eq(go | ph[1] | ph[2] | ph[3] | ph[4] | ph[5] | ph[6] | ph[8] | ph[9]
                     | ph[11] | svc_wr),
            xw.addr.eq(and_or([(go, _B), (ph[1], _A), (ph[2], _R), (ph[3], _M), (ph[4], _U),
                              (ph[5], _J), (ph[6], _BM), (ph[8], _V), (ph[9], _T),
                              (ph[11], _BN), (svc_wr, _D2 + svc_a)])),
            xw.data.eq(Mux(go, self.brake,
                           Mux(ph[1], self.accel, Mux(ph[5], self.jerk, Mux(ph[8], self.vel, S))))),
            yw.en.eq(go | ph[1] | ph[2] | ph[3] | ph[4] | ph[5] | ph[6] | ph[9] | ph[11]),
            yw.addr.eq(and_or([(go, _M), (ph[1], _J), (ph[2], _R), (ph[3], _M), (ph[4], _U),
                              (ph[5], _A), (ph[6], _BM), (ph[9], _T), (ph[11], _BN)])),
            yw.data.eq(Mux(go, self.a, Mux(ph[1], self.jerk, Mux(ph[5], self.accel, S)))),
        ]

        m.d.comb += [
            self.out_valid.eq(valid), self.out_stop.eq(stop), self.out_axis.eq(axis),
            self.vel_next_zero.eq(vz),
            self.a_next.eq(PX[:RAMP_W]), self.brake_next.eq(xr_data[:RAMP_W]),
            self.next_valid.eq(last), self.next_stop.eq(stop),
            # the new velocity's zero flag is known from step 13 on: a flip-flop already
            self.next_axis.eq(axis), self.next_zero.eq(vz),
        ]
        return m
