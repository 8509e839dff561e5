"""Area-first step/dir generator: the cycle rules of :mod:`hdl.stepgen`, written for the
fewest logic cells rather than the shortest paths (the iCE40 HX8K build, 50 MHz).

Same ports, same registered outputs, same behaviour in every cycle: the golden model
:class:`sim.model.stepgen.StepGenModel` and the tests of ``tests/test_hdl_stepgen.py`` hold for
both. What :class:`hdl.stepgen.StepGen` adds for 100 MHz on ECP5 is left out: the prepared
next-cycle compares, the registered target neighbours ``target ± 1`` and ``cmd ± 1`` and the
per-timer ``done`` flip-flops (together about 130 flip-flops and 600 LUTs per axis). Here the
compare is one subtraction ``cmd - target`` per cycle, its zero test an equality of two
registers beside the carry chain, and the decision follows from its sign bit.

Kept from :class:`hdl.stepgen.StepGen`, because they cost nothing in time and save cells:

- ``target = slip + pos`` is the register instead of ``slip`` (block sets it to ``pos``, a drop
  to ``cmd``, a rise moves it with ``pos``), so the compare is one carry chain;
- a timer holds the raw timing value ``v`` and stands for ``max(v, 1) - 1`` (``t_high``: for
  ``max(v, 1)``), so a load needs no "0 acts as 1" mux and no decrement;
- ``t_pulse`` is ``t_high`` while ``step`` is high and ``t_space`` while it is low; ``t_dir``
  is ``t_setup`` after a ``dir`` change and ``t_hold`` after a fall.
"""

from __future__ import annotations

from amaranth import Module, Mux, Signal
from amaranth.lib import wiring

from sw.formats import POSITION, STEP_TIMING

from .stepgen import stepgen_members

__all__ = ["AreaStepGen"]

_T = STEP_TIMING.width
_P = POSITION.width


class AreaStepGen(wiring.Component):
    """:class:`hdl.stepgen.StepGen`'s rules and ports, in fewer cells (see the module doc)."""

    def __init__(self) -> None:
        super().__init__(stepgen_members())

    def elaborate(self, platform) -> Module:
        m = Module()
        cmd = Signal(_P)
        target = Signal(_P)  # slip + pos, 32-bit wrap-around
        pos = Signal(_P)
        m.d.sync += cmd.eq(self.cmd_next.as_unsigned())
        m.d.comb += self.pos.eq(pos)

        t_pulse = Signal(_T)  # t_high while step is high, t_space while low (raw values)
        t_dir = Signal(_T)  # t_setup after a dir change (setup = 1), t_hold after a fall
        setup = Signal()
        pulse_done = Signal()
        dir_done = Signal()
        hold_done = Signal()
        setup_done = Signal()
        m.d.comb += [
            pulse_done.eq(t_pulse[1:] == 0),
            dir_done.eq(t_dir[1:] == 0),
            hold_done.eq(setup | dir_done),
            setup_done.eq(~setup | dir_done),
        ]

        diff = Signal(_P + 1)
        due = Signal()  # diff != 0
        back = Signal()  # diff < 0: the pending step is toward -
        m.d.comb += [diff.eq(cmd - target), due.eq(cmd != target), back.eq(diff[_P - 1])]
        inhibited = Signal()
        drop = Signal()
        pending = Signal()
        dir_ok = Signal()  # dir already points where the pending step goes
        m.d.comb += [
            inhibited.eq(Mux(back, self.inhibit_neg, self.inhibit_pos)),
            drop.eq(due & inhibited),
            pending.eq(due & ~inhibited & ~self.block),
            dir_ok.eq(self.dir != back),
        ]
        rise, turn, fall = Signal(), Signal(), Signal()
        m.d.comb += [
            rise.eq(pending & ~self.step & dir_ok & pulse_done & setup_done),
            turn.eq(pending & ~self.step & ~dir_ok & hold_done),
            fall.eq(self.step & pulse_done),
            self.timing_wait.eq(pending & (self.step | Mux(dir_ok, ~pulse_done, ~hold_done))),
        ]

        with m.If(self.block):
            m.d.sync += target.eq(pos)
        with m.Elif(drop):
            m.d.sync += target.eq(cmd)
        with m.Elif(rise):
            m.d.sync += target.eq(target + Mux(self.dir, 1, -1))

        with m.If(rise):
            m.d.sync += [self.step.eq(1), t_pulse.eq(self.step_len),
                         pos.eq(pos + Mux(self.dir, 1, -1))]
        with m.Elif(fall):
            m.d.sync += [self.step.eq(0), t_pulse.eq(self.step_space)]
        with m.Elif(~pulse_done):
            m.d.sync += t_pulse.eq(t_pulse - 1)

        with m.If(turn):
            m.d.sync += [self.dir.eq(~back), t_dir.eq(self.dir_setup), setup.eq(1)]
        with m.Elif(fall):
            m.d.sync += [t_dir.eq(self.dir_hold), setup.eq(0)]
        with m.Elif(~self.step & ~dir_done):
            m.d.sync += t_dir.eq(t_dir - 1)
        return m
