"""One axis of the interpolator: forward differencing once per tick, and the DDS position
accumulator that spreads each tick's increment over the tick's clock cycles.

The accumulator ``acc`` has ``ACC_FRAC + tick_log2`` fraction bits and adds the velocity
register ``vel`` (``ACC_FRAC`` fraction bits) every clock, so over the ``2**tick_log2`` cycles
of a tick it advances by exactly ``vel / 2**ACC_FRAC`` steps: at every tick boundary ``acc`` is
the forward-difference position, nothing lost. The commanded integer position ``cmd`` is the
integer part (floor) of ``acc``.

Per cycle (priority order), at the end of the cycle:

- ``rebase``: ``acc <- rebase_pos + 1/2`` step (the mid-step bias), ``vel, d2, d3 <- 0``;
- ``load``: ``acc <- p0``, ``vel <- d1`` (0 with ``zero_vel``), ``d2 <- d2_in``,
  ``d3 <- d3_in`` (record start);
- otherwise ``acc <- acc + vel`` and, with ``zero_vel``: ``vel <- 0``; else with ``advance``:
  ``vel <- vel + d2``, ``d2 <- d2 + d3``; with ``set_vel`` instead: ``vel <- vel_in`` (the
  ramp's value).

With ``registered_next`` (the area-first build), ``vel_next`` is ``vel + d2`` of the cycle
before, from a flip-flop, and ``advance`` takes that register: the same as long as ``vel`` and
``d2`` have not changed in the cycle before an advance, which the datapath guarantees (they
change only at ticks, loads, ramp results and stops, and it advances only at Run ticks). The
VMAX check then starts at a flip-flop instead of behind this adder's carry chain, and the
register sits in the adder's own logic cells.

With ``external_d2`` (the area-first build) there is no ``d2`` or ``d3`` register: the
datapath keeps ``d2`` elsewhere (the ramp's d2 service, :class:`hdl.ramp_seq.SeqRamp`) and
brings each new ``d2`` in a cycle after a load or an advance (``d2_slot`` with ``d2_now``),
where ``vel_next`` takes ``vel + d2_now`` (it holds otherwise); ``advance`` takes
``vel_next`` as with ``registered_next``. That cycle comes before the next advance, the only
use of ``vel_next`` but the VMAX check's (both at the next tick), never in a rebase's. The
ramp's results arrive the same way, as a velocity change (the ramp's ``vel_delta``, in the
cycle before its result), and ``set_vel`` takes ``vel_next`` too: there is no ``vel_in``, so
the velocity has three sources (0, ``d1``, ``vel_next``), not four (a logic cell a bit).

With ``rebase_p0`` (the area-first build) there is no ``rebase_pos``: a rebase takes ``acc``
from ``p0`` as a load does, and the datapath puts the rebase position there (``rebase_pos +
1/2`` as a ``P0`` value, in the FIFO's shadow, :class:`hdl.segment_fifo.SegmentFifo`). So the
accumulator's load has one source, not two (a logic cell a bit for its 36 high bits).

``zero_vel`` lets the datapath stop an axis at once and rebase it one cycle later: the wide
``acc``/``d2``/``d3`` rebase then hangs off a register instead of the interlocks' ``kill``.
It wins over ``load`` for the velocity, so the datapath need not take its load decision
back in the cycle of a kill (the rebase that follows overwrites the rest).
"""

from __future__ import annotations

from amaranth import Cat, Const, Module, Mux, Signal, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import ACC_FRAC, D1, D2, D2_ACC, D3, P0, POSITION, VEL_ACC

__all__ = ["AxisInterpolator", "acc_width"]


def acc_width(tick_log2: int) -> int:
    """Width of the DDS accumulator: 32 integer bits + ACC_FRAC + tick_log2 fraction bits."""
    return POSITION.width + ACC_FRAC + tick_log2


class AxisInterpolator(wiring.Component):
    """Forward-difference interpolator and DDS accumulator for one axis.

    Parameters
    ----------
    tick_log2 : int
        A tick lasts ``2**tick_log2`` clock cycles.
    registered_next : bool
        ``vel_next`` from a register (see the module doc); default: combinational.
    external_d2 : bool
        No ``d2`` / ``d3`` registers (see the module doc; needs ``registered_next``):
        ``d2_slot`` and ``d2_now`` instead of ``d2_in`` / ``d3_in`` and ``vel_in``.
    rebase_p0 : bool
        A rebase takes the position from ``p0`` (see the module doc): no ``rebase_pos``.

    Members
    -------
    load : In(1)
        Start a record this cycle with ``p0``, ``d1``, ``d2_in``, ``d3_in`` (raw record formats).
    p0, d1, d2_in, d3_in : In(signed)
        Record fields, formats ``P0``, ``D1``, ``D2``, ``D3``.
    advance : In(1)
        Tick step of the forward differences (only without ``load``).
    set_vel : In(1)
        Replace the velocity by ``vel_in`` (ramp; only without ``load``/``advance``); with
        ``external_d2`` by ``vel_next``.
    vel_in : In(signed(VEL_ACC.width))
        New velocity [steps/tick, ACC_FRAC fraction bits]; not with ``external_d2``.
    rebase : In(1)
        Set the position to ``rebase_pos`` (+1/2 step) and stop.
    zero_vel : In(1)
        Set the velocity to 0 (also with ``load``); the position keeps its value.
    rebase_pos : In(signed(32))
        Position [steps] to rebase on (the emitted position after an abort); not with
        ``rebase_p0``.
    cmd : Out(signed(32))
        Commanded integer position [steps], floor of ``acc``.
    vel : Out(signed(VEL_ACC.width))
        Current per-tick increment [steps/tick, ACC_FRAC fraction bits].
    vel_next : Out(signed(VEL_ACC.width + 1))
        ``vel + d2``: the increment ``advance`` would produce (checked against vmax first);
        with ``registered_next``, that of the cycle before.
    """

    def __init__(self, tick_log2: int, registered_next: bool = False,
                 external_d2: bool = False, rebase_p0: bool = False) -> None:
        if not isinstance(tick_log2, int) or not 1 <= tick_log2 <= 16:
            raise ValueError(f"tick_log2 must be an integer in 1..16, not {tick_log2!r}")
        self.tick_log2 = tick_log2
        self.registered_next = bool(registered_next)
        self.external_d2 = bool(external_d2)
        self.rebase_p0 = bool(rebase_p0)
        if self.external_d2 and not self.registered_next:
            self._MustUse__silence = True  # never elaborated: do not warn about it
            raise ValueError("external_d2 needs registered_next")
        if self.external_d2:  # d2, or a ramp result's velocity change (|v' - v| < 2**46)
            d23 = {"d2_slot": In(1), "d2_now": In(signed(VEL_ACC.width + 1))}
        else:
            d23 = {"d2_in": In(signed(D2.width)), "d3_in": In(signed(D3.width))}
        super().__init__({
            "load": In(1),
            "p0": In(signed(P0.width)),
            "d1": In(signed(D1.width)),
            **d23,
            "advance": In(1),
            "set_vel": In(1),
            **({} if self.external_d2 else {"vel_in": In(signed(VEL_ACC.width))}),
            "rebase": In(1),
            "zero_vel": In(1),
            **({} if self.rebase_p0 else {"rebase_pos": In(signed(POSITION.width))}),
            "cmd": Out(signed(POSITION.width)),
            "vel": Out(signed(VEL_ACC.width)),
            "vel_next": Out(signed(VEL_ACC.width + 1)),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        frac = ACC_FRAC + self.tick_log2
        half = 1 << (frac - 1)
        acc = Signal(signed(acc_width(self.tick_log2)), init=half)
        if not self.external_d2:
            d2 = Signal(signed(D2_ACC.width))
            d3 = Signal(signed(D3.width))

        m.d.comb += self.cmd.eq(acc[frac:])
        if self.external_d2:
            with m.If(self.d2_slot):
                m.d.sync += self.vel_next.eq(self.vel + self.d2_now)
            advanced = self.vel_next
        elif self.registered_next:
            m.d.sync += self.vel_next.eq(self.vel + d2)
            advanced = self.vel_next
        else:
            m.d.comb += self.vel_next.eq(self.vel + d2)
            advanced = self.vel + d2
        loaded = self.p0 << (frac - P0.frac)
        with m.If(self.rebase):
            if self.rebase_p0:  # the datapath puts rebase_pos + 1/2 into p0
                m.d.sync += acc.eq(loaded)
            else:
                m.d.sync += acc.eq(Cat(Const(half, frac), self.rebase_pos))
            m.d.sync += self.vel.eq(0)
            if not self.external_d2:
                m.d.sync += [d2.eq(0), d3.eq(0)]
        with m.Elif(self.load):
            m.d.sync += [
                acc.eq(loaded),
                self.vel.eq(Mux(self.zero_vel, 0, self.d1 << (ACC_FRAC - D1.frac))),
            ]
            if not self.external_d2:
                m.d.sync += [d2.eq(self.d2_in << (ACC_FRAC - D2.frac)), d3.eq(self.d3_in)]
        with m.Else():
            m.d.sync += acc.eq(acc + self.vel)
            with m.If(self.zero_vel):
                m.d.sync += self.vel.eq(0)
            with m.Elif(self.advance):
                m.d.sync += self.vel.eq(advanced)
                if not self.external_d2:
                    m.d.sync += d2.eq(d2 + d3)
            with m.Elif(self.set_vel):
                m.d.sync += self.vel.eq(self.vel_next if self.external_d2 else self.vel_in)
        return m
