"""Step/dir generator for one axis: the emitted position follows the commanded position one
step at a time, never violating step length, step space, direction setup or direction hold.

Timing in clock cycles (``L``, ``S``, ``DS``, ``DH``; a value of 0 acts as 1):

- a step pulse is high for exactly ``L`` cycles;
- after it falls, ``step`` stays low for at least ``S`` cycles;
- ``dir`` changes only while ``step`` is low and at least ``DH`` cycles after the last fall;
- the next rise comes at least ``DS`` cycles after a ``dir`` change.

Limit switches: pending steps toward an inhibited side are dropped and counted in ``slip``;
motion away is immediate. The generator follows ``cmd - slip``, not ``cmd``: while a switch
inhibits a side, the command may keep moving into it (a flag-only limit, a controlled stop),
and holding those steps would release them as a burst at the pulse-timing limit, with no
command, once the switch opens. ``pos`` stays truthful: it counts the pulses on the pin.
``slip`` is kept until ``block`` (the datapath rebases the command on ``pos`` then), so an
absolute record start after a slip stays offset by the steps the switch took away.

Per cycle (registered outputs, decided from this cycle's inputs): with ``diff = cmd - slip -
pos`` (32-bit wrap-around), ``fwd = diff > 0``, ``drop = diff != 0`` and the side ``diff``
points to inhibited (``inhibit_pos`` if ``fwd``, else ``inhibit_neg``), ``pending = diff != 0``
and not ``drop``:

- ``block``: ``slip <- 0``; else ``drop``: ``slip <- cmd - pos`` (from the next cycle nothing
  is pending; no step and no ``dir`` change toward the switch).
- ``step`` high: count down ``t_high``; at 1 fall, ``t_space <- S-1``, ``t_hold <- DH-1``.
- ``step`` low: counters ``t_space``, ``t_hold``, ``t_setup`` count down to 0; if ``pending``
  and not ``block``: if ``fwd != dir`` and ``t_hold == 0``: ``dir <- fwd``,
  ``t_setup <- DS-1``; if ``fwd == dir``, ``t_space == 0`` and ``t_setup == 0``:
  ``step <- 1``, ``t_high <- L``, ``pos <- pos ± 1`` (counted at the rise).
- ``timing_wait`` pulses when a step is pending, not blocked, and held back by pulse timing:
  ``step`` high, or ``fwd == dir`` with ``t_space != 0``, or ``fwd != dir`` with
  ``t_hold != 0``. (The setup wait after a reversal and dropped steps are not timing waits.)

``block`` (kill, abort) and ``inhibit_*`` act in the same cycle: with either high in cycle
``c`` no rise toward that side appears in cycle ``c + 1``. A pulse already high completes its
full length.
"""

from __future__ import annotations

from collections.abc import Callable

from amaranth import Cat, Module, Mux, Signal, Value, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import POSITION, STEP_TIMING

__all__ = ["StepGen", "side_decisions", "stepgen_members"]

_T = STEP_TIMING.width
_P = POSITION.width


def stepgen_members(cmd_port: str = "cmd_next") -> dict[str, object]:
    """The ports of a step generator: :class:`StepGen` takes next cycle's command
    (``cmd_next``), :class:`hdl.stepgen_area.AreaStepGen` this cycle's (``cmd``)."""
    return {
        cmd_port: In(signed(_P)),
        "step_len": In(_T), "step_space": In(_T), "dir_setup": In(_T), "dir_hold": In(_T),
        "inhibit_pos": In(1), "inhibit_neg": In(1), "block": In(1),
        "step": Out(1), "dir": Out(1), "pos": Out(signed(_P)), "timing_wait": Out(1),
    }


class StepGen(wiring.Component):
    """Step/dir pulse generator with position counter.

    Members
    -------
    cmd_next : In(signed(32))
        Commanded position [steps] of the next cycle: the generator registers it (``cmd`` in
        the rules above is that register, 0 out of reset), so that the compare of the next
        cycle can be prepared in this one.
    step_len, step_space, dir_setup, dir_hold : In(16)
        Timing [clock cycles], 0 acts as 1.
    inhibit_pos, inhibit_neg : In(1)
        No step toward + / − while high (limit switches): a step due toward that side is
        dropped (counted in the internal ``slip`` register), steps away are immediate.
    block : In(1)
        No new step rises (kill, abort).
    step, dir : Out(1)
        The pins (registered). ``dir`` high = positive direction.
    pos : Out(signed(32))
        Emitted position [steps].
    timing_wait : Out(1)
        Pulse: a due step waited for pulse timing this cycle.
    """


    def __init__(self) -> None:
        super().__init__(stepgen_members())

    def elaborate(self, platform) -> Module:
        m = Module()
        # Implementation (the rules above, with fewer logic levels and adders per cycle):
        #
        # * ``ntarget = ~(slip + pos)`` replaces ``slip`` as the register, updated in lockstep
        #   (``~pos`` on block, ``~cmd`` on a drop, -+1 with every rise), so that
        #   ``diff = cmd - target`` is one carry chain and the drop needs no adder. It is
        #   stored inverted so the chain needs no inverter in front of it.
        # * ``due`` (``diff != 0``) and ``back`` (``diff < 0``) are registers: each cycle
        #   prepares them for the next one, for each target the next cycle can have (kept,
        #   moved by the rise, or set to ``pos`` / ``cmd`` by block / drop), from the next
        #   command ``cmd_next``, and this cycle's decision only chooses. No carry chain is in
        #   the loop from the compare through the decision back to the compare.
        # * A timer holds the raw timing value ``v`` and stands for ``max(v, 1) - 1``
        #   (``t_high``: for ``max(v, 1)``): a value <= 1 reads as 0, so a load needs neither
        #   the "0 acts as 1" mux nor a decrement; a timer counts down only while above 1.
        # * Timers whose values are never needed at the same time share a register:
        #   ``t_pulse`` is ``t_high`` while ``step`` is high and ``t_space`` while it is low
        #   (``t_space`` is only read and counted while low and is reloaded at every fall);
        #   ``t_dir`` is ``t_setup`` after a ``dir`` change (``setup``) and ``t_hold`` after a
        #   fall (``t_setup`` is 0 from the rise it allowed until the next change, and
        #   ``t_hold`` is 0 from the change it allowed until the next fall).
        # * Each timer's "reads 0" (``done``) is a flip-flop of its own, prepared with the
        #   timer: for every value the timer can take next (loaded, counted down, kept) from
        #   values known early, so the decision chooses, and no zero test sits in front of it.
        t_pulse = Signal(_T)
        t_dir = Signal(_T)
        setup = Signal()  # t_dir holds t_setup (else t_hold)
        pulse_done = Signal(init=1)  # t_pulse[1:] == 0 (t_pulse is 0 out of reset)
        dir_done = Signal(init=1)  # t_dir[1:] == 0

        def done(t):  # the timer reads 0 (t_high: 1)
            return pulse_done if t is t_pulse else dir_done

        def zero(v):  # a raw timing value that reads 0 once loaded
            return v[1:] == 0

        # ~(slip + pos) [steps], 32-bit wrap-around; slip = 0 and pos = 0 at reset
        ntarget = Signal(_P, init=(1 << _P) - 1)
        cmd = Signal(signed(_P))
        m.d.sync += cmd.eq(self.cmd_next)
        due = Signal()  # cmd != target (registered, see above)
        back = Signal()  # cmd - target < 0 (when due): the pending step is toward -
        drop = Signal()
        rise = Signal()
        turn = Signal()
        fall = Signal()
        hold_done = Signal()  # t_hold == 0
        setup_done = Signal()  # t_setup == 0
        # ntarget is unsigned on purpose: ``as_unsigned()`` of a signed port comes out of the
        # Verilog backend as the bare signed name, and a 33-bit sum of two signed names would
        # be sign-extended by Verilog (not by the Amaranth simulator). One unsigned operand
        # makes the Verilog sum unsigned too.
        cmd_u = self.cmd_next.as_unsigned()
        # Everything that does not depend on the compare is decided once per side, in parallel
        # with it: the step (or reversal) a pending step toward + (``*_p``) or toward -
        # (``*_n``) would make. The compare's registers (``due``, ``back``) then only make a
        # 2:1 choice by ``back`` and an AND with ``due``.
        rise_p, rise_n, turn_p, turn_n, wait_p, wait_n = side_decisions(
            m, self, lambda: done(t_pulse), hold_done, setup_done)
        m.d.comb += [
            drop.eq(due & Mux(back, self.inhibit_neg, self.inhibit_pos)),
            hold_done.eq(setup | done(t_dir)),
            setup_done.eq(~setup | done(t_dir)),
            self.timing_wait.eq(due & Mux(back, wait_n, wait_p)),
            rise.eq(due & Mux(back, rise_n, rise_p)),
            turn.eq(due & Mux(back, turn_n, turn_p)),
            fall.eq(self.step & done(t_pulse)),
        ]

        # block: the datapath rebases the command on pos in this cycle, so nothing slipped.
        # Written as one enable and one data choice: the enable (block, a drop or a rise) is a
        # single function of the two carries, ``back`` and values known before them; the data
        # does not need ``due`` at all (with the enable on and no block, ``due`` is 1, so the
        # inhibit on ``back``'s side alone tells a drop from a rise).
        upd = Signal()
        reset_to = Signal()  # with upd: the target becomes pos (block) or cmd (drop)
        m.d.comb += [
            upd.eq(self.block | due & Mux(back, self.inhibit_neg | rise_n,
                                          self.inhibit_pos | rise_p)),
            reset_to.eq(self.block | Mux(back, self.inhibit_neg, self.inhibit_pos)),
        ]
        # The target's neighbours target + 1 and target - 1 are registers too, kept in lockstep
        # (a rise makes one of them the target: no adder on the target itself), so that the
        # next compare's "d == 1" and "d == -1" are equalities of registers, not zero tests
        # after the subtraction's carry chain.
        # Block (late: the interlocks' kill) only chooses between pos and cmd and their
        # neighbours, all made before it: cmd + 1 and cmd - 1 are registers beside cmd (from
        # cmd_next), pos + 1 and pos - 1 adders on a register.
        x = Signal(_P)  # the target block or drop would set: pos or cmd
        tp1 = Signal(_P, init=1)  # target + 1
        tm1 = Signal(_P, init=(1 << _P) - 1)  # target - 1
        target = Signal(_P)
        cmd_p1, cmd_m1 = Signal(_P, init=1), Signal(_P, init=(1 << _P) - 1)
        pos_p1, pos_m1 = Signal(_P), Signal(_P)
        m.d.sync += [cmd_p1.eq(self.cmd_next + 1), cmd_m1.eq(self.cmd_next - 1)]
        m.d.comb += [x.eq(Mux(self.block, self.pos, cmd)), target.eq(~ntarget),
                     pos_p1.eq(self.pos + 1), pos_m1.eq(self.pos - 1)]
        with m.If(upd):
            with m.If(reset_to):
                m.d.sync += [ntarget.eq(~x), tp1.eq(Mux(self.block, pos_p1, cmd_p1)),
                             tm1.eq(Mux(self.block, pos_m1, cmd_m1))]
            with m.Elif(self.dir):  # a rise toward +
                m.d.sync += [ntarget.eq(~tp1), tp1.eq(tp1 + 1), tm1.eq(target)]
            with m.Else():  # a rise toward -
                m.d.sync += [ntarget.eq(~tm1), tm1.eq(tm1 - 1), tp1.eq(target)]

        # Next cycle's compare, per candidate target, from cmd_next (the + 1 of each
        # subtraction as a carry into bit 0). Kept: d = cmd_next - target. Moved by the rise
        # (target + 1 toward +, - 1 toward -): d - 1 or d + 1, whose flags follow from d's:
        # d - 1 is 0 iff cmd_next == target + 1 and flips d's sign bit iff d's low 31 bits are
        # 0 (cmd_next and target agree there); d + 1 is 0 iff cmd_next == target - 1 and
        # flips it iff d's low 31 bits are all 1 (cmd_next and target - 1 agree there). Set to
        # pos or cmd: cmd_next - pos and cmd_next - cmd, both, so that block (late: the
        # interlocks' kill) only chooses. Every "is 0" is an equality of two registers, tested
        # bit by bit beside the subtraction: only the sign bits come out of a carry chain.
        d = Signal(_P)
        d_pos, d_cmd = Signal(_P), Signal(_P)
        m.d.comb += [d.eq((Cat(1, cmd_u) + Cat(1, ntarget))[1:]),
                     d_pos.eq((Cat(1, cmd_u) + Cat(1, ~self.pos))[1:]),
                     d_cmd.eq((Cat(1, cmd_u) + Cat(1, ~cmd))[1:])]
        low_eq = Signal()  # d's bits 0..30 are 0: cmd_next and target agree there
        low_eq_m1 = Signal()  # d's bits 0..30 are all 1: cmd_next and target - 1 agree there
        m.d.comb += [low_eq.eq(cmd_u[:_P - 1] == target[:_P - 1]),
                     low_eq_m1.eq(cmd_u[:_P - 1] == tm1[:_P - 1])]
        due_keep, due_up, due_dn, back_up, back_dn = (Signal() for _ in range(5))
        m.d.comb += [
            due_keep.eq(cmd_u != target),
            due_up.eq(cmd_u != tp1),  # d != 1
            due_dn.eq(cmd_u != tm1),  # d != -1
            back_up.eq(d[_P - 1] ^ low_eq),
            back_dn.eq(d[_P - 1] ^ low_eq_m1),
        ]
        due_pos, due_cmd = Signal(), Signal()
        m.d.comb += [due_pos.eq(cmd_u != self.pos.as_unsigned()),
                     due_cmd.eq(cmd_u != cmd.as_unsigned())]
        # The choice, with due and back (this cycle's flip-flops) as its last selects: for
        # each side the pending step can be on, what the side's drop or rise would leave, from
        # values made before them (a rise toward + has dir = 1, toward - dir = 0, so the side
        # names the rise's direction).
        nxt = {}
        for name, keep, up, dn, cmd_c in (("due", due_keep, due_up, due_dn, due_cmd),
                                          ("back", d[_P - 1], back_up, back_dn, d_cmd[_P - 1])):
            side_p, side_n = Signal(name=f"{name}_side_p"), Signal(name=f"{name}_side_n")
            m.d.comb += [
                side_p.eq(Mux(self.inhibit_pos, cmd_c, Mux(rise_p, up, keep))),
                side_n.eq(Mux(self.inhibit_neg, cmd_c, Mux(rise_n, dn, keep))),
            ]
            nxt[name] = Mux(due, Mux(back, side_n, side_p), keep)
        with m.If(self.block):
            m.d.sync += [due.eq(due_pos), back.eq(d_pos[_P - 1])]
        with m.Else():
            m.d.sync += [due.eq(nxt["due"]), back.eq(nxt["back"])]

        # counted down from t (> 1 here), a timer reads 0 next iff t == 2
        with m.If(rise):
            m.d.sync += [
                self.step.eq(1),
                t_pulse.eq(self.step_len), pulse_done.eq(zero(self.step_len)),
                self.pos.eq(Mux(self.dir, pos_p1, pos_m1)),
            ]
        with m.Elif(fall):
            m.d.sync += [self.step.eq(0), t_pulse.eq(self.step_space),
                         pulse_done.eq(zero(self.step_space))]
        with m.Elif(~done(t_pulse)):  # t_high while high, t_space while low
            m.d.sync += [t_pulse.eq(t_pulse - 1), pulse_done.eq(t_pulse == 2)]

        with m.If(turn):
            m.d.sync += [self.dir.eq(~back), t_dir.eq(self.dir_setup), setup.eq(1),
                         dir_done.eq(zero(self.dir_setup))]
        with m.Elif(fall):
            m.d.sync += [t_dir.eq(self.dir_hold), setup.eq(0), dir_done.eq(zero(self.dir_hold))]
        with m.Elif(~self.step & ~done(t_dir)):
            m.d.sync += [t_dir.eq(t_dir - 1), dir_done.eq(t_dir == 2)]
        return m


def side_decisions(m: Module, gen: wiring.Component, pulse_done: Callable[[], Value],
                   hold_done: Value, setup_done: Value) -> tuple[Signal, ...]:
    """The step generator's decisions per side, made before the compare (shared by
    :class:`StepGen` and :class:`hdl.stepgen_area.AreaStepGen`): what a pending step toward
    + (``*_p``) or toward - (``*_n``) would do, so that the compare's sign bit and zero test
    only make a 2:1 choice and an AND. Returns ``(rise_p, rise_n, turn_p, turn_n, wait_p,
    wait_n)``: a rise (the pulse starts), a turn (dir changes first), a timing wait.
    ``pulse_done()`` gives the step length / space test (called where it is used)."""
    ready = Signal()  # no pulse high, step space and setup over, not blocked
    rise_p, rise_n, turn_p, turn_n = Signal(), Signal(), Signal(), Signal()
    wait_p, wait_n = Signal(), Signal()
    m.d.comb += [
        ready.eq(~gen.block & ~gen.step & pulse_done() & setup_done),
        # toward + (back = 0): dir_ok = dir; toward - (back = 1): dir_ok = ~dir
        rise_p.eq(ready & gen.dir & ~gen.inhibit_pos),
        rise_n.eq(ready & ~gen.dir & ~gen.inhibit_neg),
        turn_p.eq(~gen.block & ~gen.step & ~gen.dir & hold_done & ~gen.inhibit_pos),
        turn_n.eq(~gen.block & ~gen.step & gen.dir & hold_done & ~gen.inhibit_neg),
        wait_p.eq(~gen.block & ~gen.inhibit_pos
                  & (gen.step | Mux(gen.dir, ~pulse_done(), ~hold_done))),
        wait_n.eq(~gen.block & ~gen.inhibit_neg
                  & (gen.step | Mux(gen.dir, ~hold_done, ~pulse_done()))),
    ]
    return rise_p, rise_n, turn_p, turn_n, wait_p, wait_n
