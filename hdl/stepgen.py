"""Step/dir generator for one axis: the emitted position follows the commanded position one
step at a time, never violating step length, step space, direction setup or direction hold.

Timing in clock cycles (``L``, ``S``, ``DS``, ``DH``; a value of 0 acts as 1):

- a step pulse is high for exactly ``L`` cycles;
- after it falls, ``step`` stays low for at least ``S`` cycles;
- ``dir`` changes only while ``step`` is low and at least ``DH`` cycles after the last fall;
- the next rise comes at least ``DS`` cycles after a ``dir`` change.

Per cycle (registered outputs, decided from this cycle's inputs): with ``pending = cmd != pos``
and ``fwd = cmd > pos`` (32-bit wrap-around difference):

- ``step`` high: count down ``t_high``; at 1 fall, ``t_space <- S-1``, ``t_hold <- DH-1``.
- ``step`` low: counters ``t_space``, ``t_hold``, ``t_setup`` count down to 0; if ``pending``
  and not ``block``: if ``fwd != dir`` and ``t_hold == 0``: ``dir <- fwd``,
  ``t_setup <- DS-1``; if ``fwd == dir``, ``t_space == 0``, ``t_setup == 0`` and that side is
  not inhibited: ``step <- 1``, ``t_high <- L``, ``pos <- pos ± 1`` (counted at the rise).
- ``timing_wait`` pulses when a step is pending, not blocked, and held back by pulse timing:
  ``step`` high, or ``fwd == dir`` with ``t_space != 0``, or ``fwd != dir`` with
  ``t_hold != 0``. (The setup wait after a reversal and inhibits are not timing waits.)

``block`` (kill, abort) and ``inhibit_*`` act in the same cycle: with either high in cycle
``c`` no rise appears in cycle ``c + 1``. A pulse already high completes its full length.
"""

from __future__ import annotations

from amaranth import Module, Mux, Signal, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import POSITION, STEP_TIMING

__all__ = ["StepGen"]

_T = STEP_TIMING.width


class StepGen(wiring.Component):
    """Step/dir pulse generator with position counter.

    Members
    -------
    cmd : In(signed(32))
        Commanded position [steps].
    step_len, step_space, dir_setup, dir_hold : In(16)
        Timing [clock cycles], 0 acts as 1.
    inhibit_pos, inhibit_neg : In(1)
        No step toward + / − while high (limit switches); steps away allowed.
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
        super().__init__({
            "cmd": In(signed(POSITION.width)),
            "step_len": In(_T),
            "step_space": In(_T),
            "dir_setup": In(_T),
            "dir_hold": In(_T),
            "inhibit_pos": In(1),
            "inhibit_neg": In(1),
            "block": In(1),
            "step": Out(1),
            "dir": Out(1),
            "pos": Out(signed(POSITION.width)),
            "timing_wait": Out(1),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        t_high = Signal(_T)
        t_space = Signal(_T)
        t_hold = Signal(_T)
        t_setup = Signal(_T)

        def at_least_1(v):
            return Mux(v == 0, 1, v)

        diff = Signal(signed(POSITION.width))
        pending = Signal()
        fwd = Signal()
        dir_ok = Signal()
        inhibited = Signal()
        m.d.comb += [
            diff.eq(self.cmd - self.pos),
            pending.eq(diff != 0),
            fwd.eq(diff > 0),
            dir_ok.eq(fwd == self.dir),
            inhibited.eq(Mux(self.dir, self.inhibit_pos, self.inhibit_neg)),
            self.timing_wait.eq(pending & ~self.block & (
                self.step | (dir_ok & (t_space != 0)) | (~dir_ok & (t_hold != 0)))),
        ]

        with m.If(self.step):
            with m.If(t_high <= 1):
                m.d.sync += [
                    self.step.eq(0),
                    t_space.eq(at_least_1(self.step_space) - 1),
                    t_hold.eq(at_least_1(self.dir_hold) - 1),
                ]
            with m.Else():
                m.d.sync += t_high.eq(t_high - 1)
        with m.Else():
            for t in (t_space, t_hold, t_setup):
                with m.If(t != 0):
                    m.d.sync += t.eq(t - 1)
            with m.If(pending & ~self.block):
                with m.If(~dir_ok):
                    with m.If(t_hold == 0):
                        m.d.sync += [
                            self.dir.eq(fwd),
                            t_setup.eq(at_least_1(self.dir_setup) - 1),
                        ]
                with m.Elif((t_space == 0) & (t_setup == 0) & ~inhibited):
                    m.d.sync += [
                        self.step.eq(1),
                        t_high.eq(at_least_1(self.step_len)),
                        self.pos.eq(Mux(self.dir, self.pos + 1, self.pos - 1)),
                    ]
        return m
