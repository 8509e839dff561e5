"""Area-first step/dir generator: the cycle rules of :mod:`hdl.stepgen`, written for the
fewest logic cells rather than the shortest paths (the iCE40 HX8K build, 50 MHz).

Same registered outputs and the same behaviour in every cycle, with two differences:

- the command arrives in its own cycle (``cmd``, which must come from a register: the
  interpolator's accumulator) instead of a cycle ahead (``cmd_next``), so the generator keeps
  no copy of it (32 flip-flops, each a logic cell of its own). In the datapath the area-first
  generators therefore act on the interpolator's command one cycle earlier;
- ``block`` sets the target to the command, as a drop does (``slip <- cmd - pos``), not to
  ``pos`` (``slip <- 0``): the target's load then has one source, not two (32 logic cells).
  In the datapath the two are the same: a block ends only after the rebased command, which
  is ``pos``, has reached the generator, and ``pos`` cannot change while blocked
  (:mod:`hdl.datapath`).

Fed ``cmd[c]`` where :class:`hdl.stepgen.StepGen` is fed ``cmd[c + 1]``, the two agree in
every cycle but after a block that ends with ``cmd != pos``: the golden model
:class:`sim.model.stepgen.StepGenModel` (``block_to_cmd``) and the tests of
``tests/test_hdl_stepgen.py`` hold for both. ``DatapathModel(area_first=True)`` follows both.

What :class:`hdl.stepgen.StepGen` adds for 100 MHz on ECP5 is left out: the prepared next-cycle
compares, the registered target neighbours ``target ± 1`` and ``cmd ± 1`` and the
per-timer ``done`` flip-flops (together about 130 flip-flops and 600 LUTs per axis). Here the
compare is one subtraction ``cmd - target`` per cycle, its zero test an equality of two
registers beside the carry chain, and the decision follows from its sign bit.

Kept from :class:`hdl.stepgen.StepGen`, because they cost nothing in time and save cells:

- ``target = slip + pos`` is the register instead of ``slip`` (block and a drop set it to
  ``cmd``, a rise moves it with ``pos``), so the compare is one carry chain; it is kept
  complemented (``nt = ~target``), so the chain adds ``cmd + nt + 1`` straight from the two
  registers, with no LUT to invert an operand in front of it (the complement costs nothing
  where ``nt`` is written);
- a timer holds the raw timing value ``v`` and stands for ``max(v, 1) - 1`` (``t_high``: for
  ``max(v, 1)``), so a load needs no "0 acts as 1" mux and no decrement;
- ``t_pulse`` is ``t_high`` while ``step`` is high and ``t_space`` while it is low; ``t_dir``
  is ``t_setup`` after a ``dir`` change and ``t_hold`` after a fall.
"""

from __future__ import annotations

from amaranth import Cat, Module, Mux, Signal
from amaranth.lib import wiring

from sw.formats import POSITION, STEP_TIMING

from .stepgen import side_decisions, stepgen_members

__all__ = ["AreaStepGen"]

_T = STEP_TIMING.width
_P = POSITION.width


class AreaStepGen(wiring.Component):
    """:class:`hdl.stepgen.StepGen`'s rules and ports, in fewer cells (see the module doc),
    with ``cmd`` (this cycle's command, from a register) instead of ``cmd_next`` and a block
    that sets the target to ``cmd``."""

    def __init__(self) -> None:
        super().__init__(stepgen_members("cmd"))

    def elaborate(self, platform) -> Module:
        m = Module()
        cmd = self.cmd.as_unsigned()
        nt = Signal(_P, init=(1 << _P) - 1)  # ~target, target = slip + pos (32-bit wrap)
        pos = Signal(_P)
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
        # diff = cmd - target = cmd + nt + 1, the + 1 as a carry into an extra low bit
        m.d.comb += [diff.eq((Cat(1, cmd) + Cat(1, nt))[1:]), due.eq((cmd ^ nt) != (1 << _P) - 1),
                     back.eq(diff[_P - 1])]
        # Everything but the compare is decided per side beforehand (``*_p``: the pending step
        # is toward +, ``*_n``: toward -; a rise toward + needs dir = 1), so that the compare's
        # sign bit and zero test only make a 2:1 choice and an AND.
        # Kept as wires: Yosys' ABC does not see that the compare's sign bit leaves a carry
        # chain late, and would otherwise fold it deep into these decisions (six LUT levels
        # between the chain and the timer enables instead of two).
        decisions = side_decisions(m, self, lambda: pulse_done, hold_done, setup_done)
        names = ("rise_p", "rise_n", "turn_p", "turn_n", "wait_p", "wait_n")
        kept = [Signal(name=f"{n}_kept", attrs={"keep": 1}) for n in names]
        m.d.comb += [k.eq(d) for k, d in zip(kept, decisions, strict=True)]
        rise_p, rise_n, turn_p, turn_n, wait_p, wait_n = kept
        rise, turn, fall = Signal(), Signal(), Signal()
        m.d.comb += [
            rise.eq(due & Mux(back, rise_n, rise_p)),
            turn.eq(due & Mux(back, turn_n, turn_p)),
            fall.eq(self.step & pulse_done),
            self.timing_wait.eq(due & Mux(back, wait_n, wait_p)),
        ]

        # the target: block and a drop set it to cmd, a rise moves it with pos. Written as
        # one enable and one data choice, each a single function of the compare's sign bit
        # and values known before it (with the enable on and no block, due is 1, so the
        # inhibit on back's side alone tells a drop from a rise).
        upd, reset_to = Signal(), Signal()
        m.d.comb += [
            upd.eq(self.block | due & Mux(back, self.inhibit_neg | rise_n,
                                          self.inhibit_pos | rise_p)),
            reset_to.eq(self.block | Mux(back, self.inhibit_neg, self.inhibit_pos)),
        ]
        with m.If(upd):
            m.d.sync += nt.eq(Mux(reset_to, ~cmd, nt + Mux(self.dir, -1, 1)))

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
