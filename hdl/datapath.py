"""The motion datapath: segment FIFO → per-axis interpolator/DDS (or ramp) → step generators,
on one shared tick. This is the block the top-level ``MotionCore`` instantiates.

Cycle rules (the golden model ``sim.model.datapath`` implements exactly these)
-------------------------------------------------------------------------------
- ``tick`` is high in every cycle ``c`` with ``c % 2**tick_log2 == 2**tick_log2 - 1`` (cycle 0
  is the first after reset). Strobes and levels are sampled in the cycle they are high.
- ``kill`` (level) or ``abort`` (strobe) in cycle ``c``: no step rises after ``c`` (pulses
  already high complete), every axis is rebased on its emitted position (velocity 0, pending
  steps discarded, slip cleared), the FIFO is flushed, the state becomes Idle. Words written
  in ``c`` drop.
- ``inhibit_pos`` / ``inhibit_neg`` (limit switches): a step due toward an inhibited side is
  dropped, not held (counted in the step generator's ``slip``, :mod:`hdl.stepgen`), so a
  released switch never lets out a burst; motion away is immediate.
- Idle: ``start`` (without stop/stop_request) → Armed. ``jog_start[i]`` → Jog with
  ``target[i] = jog_vel[i]``.
- Armed: at a tick with a record in the shadow, the record loads (→ Run).
- Run, at a tick: inside a record the forward differences advance; at a record's last tick
  ``records_done`` increments and the next record loads if present; else a ``last`` record
  ends the program normally (velocity 0, → Idle); else the FIFO ran dry while moving:
  ``underrun`` rises and a controlled stop starts from the current velocity (→ Stop).
- vmax (``bad_value``): checked at every Run/Armed tick on the increment about to take effect
  (``|vel + d2|`` when advancing, ``|d1|`` when loading), compared in the cycle before the tick
  (registered, so a ``vmax`` written in the tick cycle itself counts from the next tick on);
  on any axis beyond its ``vmax`` the
  new increment is not applied and a controlled stop starts from the current, legal velocity.
  A jog target beyond ``vmax`` is refused at ``jog_start`` (the axis keeps its old target);
  that compare is registered too (``jog_vel`` and ``vmax`` of the cycle before the strobe).
  A step timing value of 0 also raises ``bad_value`` (it acts as 1).
- Ramp sequence: one pipelined ramp unit is time-shared. A tick in Jog or Stop feeds axis 0's
  operands (velocity, target, limits, S-curve state) in the tick cycle and axis ``i``'s in
  cycle ``tick + i``; axis ``i``'s new velocity is written at the end of cycle
  ``tick + i + RAMP_LATENCY`` (6). The mode (jog or stop) is the state's in the cycle the
  axis enters and travels with it, so a stop that begins during a Jog sequence ramps the axes
  still to come at their ``stop_decel`` from that tick on; the decision to go Idle is taken
  in the cycle the last axis lands. A record left running into Stop does not advance any
  more. On the area-first build (``area_first``) the unit is sequential: axis ``i`` enters in
  cycle ``tick + 16 i`` and lands 16 cycles later (``SEQ_RAMP_LATENCY``), the rest as here.
- Step generators: in cycle ``c`` they act on the commanded position (the interpolator's
  accumulator) of cycle ``c - 1``, through a register; on the area-first build, of ``c``.
- Jog: each axis ramps toward its target (jog accel, jerk); when every axis ends its step at
  velocity 0 with all targets 0 (and no ``jog_start`` in that cycle) → Idle. ``jog_stop[i]``
  sets the target to 0. A ramp entry takes the target of the cycle before it; on the
  area-first build that of two cycles before (a jog start or stop of its axis acting in the
  cycle right before the entry counts from the next one).
- Area-first: the jog strobes act two cycles after they arrive (``jog_start`` / ``jog_stop``
  in ``s`` act as above in ``s + 2``), because the starting axis' ``jog_vel`` is read from
  the bank's block RAM in ``s`` (``jog_rd_*``, ``jog_word``): the target is that word, the
  vmax check compares it with ``vmax`` of ``s + 1``. A kill, abort or stop in ``s`` or
  ``s + 1`` drops them (as one in ``s + 2`` does).
- ``stop`` / ``stop_request`` in Armed → Idle (flush); in Run or Jog → Stop: every axis ramps
  to 0 at its ``stop_decel`` (trapezoid); when all are 0 → Idle + flush.
- End of program vs underrun: the ``last`` flag of the record header.

Velocities, accelerations and jerks at the ports use the formats of :mod:`sw.formats`
(``VELOCITY``/``VMAX`` = d1 scale, ``ACCEL`` = d2 scale, ``JERK`` = d3 scale); ``vel`` outputs
the internal ``VEL_ACC`` scale.
"""

from __future__ import annotations

from amaranth import Cat, Const, Module, Mux, Signal, Value, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import (
    ACC_FRAC,
    ACCEL,
    D1,
    D2,
    D2_ACC,
    D3,
    JERK,
    N_MAX_LOG2,
    P0,
    POSITION,
    STEP_TIMING,
    VEL_ACC,
    VELOCITY,
    VMAX,
    check_sequential_ramp_tick,
    min_tick_log2,
)

from .bram import bram, read_data
from .interpolator import AxisInterpolator
from .magnitude import beyond
from .onehot import and_or
from .ramp import RAMP_LATENCY, RAMP_W, RampPipeline
from .ramp_seq import SEQ_RAMP_LATENCY, SeqRamp
from .segment_fifo import SegmentFifo
from .stepgen import StepGen
from .stepgen_area import AreaStepGen

__all__ = ["FLAG_BAD_VALUE", "FLAG_OVERFLOW", "FLAG_TIMING_WAIT", "FLAG_UNDERRUN",
           "MotionDatapath", "State"]

FLAG_UNDERRUN, FLAG_OVERFLOW, FLAG_TIMING_WAIT, FLAG_BAD_VALUE = 0, 1, 2, 3


class State:
    """Datapath state encoding (``state`` output)."""

    IDLE, ARMED, RUN, JOG, STOP = range(5)


class MotionDatapath(wiring.Component):
    """FIFO, interpolators, ramps and step generators for ``axes`` axes on one tick.

    Parameters
    ----------
    axes : int
        Number of axes (default 4).
    tick_log2 : int
        Tick = ``2**tick_log2`` cycles; at least :func:`sw.formats.min_tick_log2` (5 for 4 axes).
    fifo_depth : int
        FIFO capacity [records].
    registered_inputs : bool
        ``kill``, ``abort``, ``stop_request`` and ``inhibit_pos`` / ``inhibit_neg`` pass one
        register first: each acts one cycle later than the rules above say (for the top,
        whose interlocks and bus sit a register away from the step generators). The step
        generators' block then comes from a flip-flop of its own, prepared from the
        unregistered inputs.
    area_first : bool
        Build the area-first blocks, for the iCE40 build (default: the timing-first ones):
        :class:`hdl.stepgen_area.AreaStepGen` and the sequential ramp
        :class:`hdl.ramp_seq.SeqRamp`, which change two rules: axis ``i`` enters the ramp in
        cycle ``tick + SEQ_RAMP_LATENCY * i`` and its result lands ``SEQ_RAMP_LATENCY`` (16)
        cycles later (``2**tick_log2`` must exceed ``axes * SEQ_RAMP_LATENCY``); and the step
        generators act on the interpolator's command of the same cycle, not of the cycle
        before (no copy of it), so every step and direction edge that follows a command
        change comes one cycle earlier. The jog targets are kept in block RAM and read in
        the cycle before each ramp entry, which changes a third rule: a jog start or jog
        stop of axis ``i`` acting in the cycle right before axis ``i``'s entry counts from
        its next entry. ``jog_vel`` is not a port: the starting axis' word comes from the
        bank's RAM (``jog_rd_*``, ``jog_word``), so the jog strobes act two cycles late (the
        module doc). And it needs what the core's bus gives: at most one ``jog_start`` bit
        per cycle and jog starts at least two cycles apart.

    Members
    -------
    word_data : In(32)
        Segment record word (layout in :mod:`sw.segments`).
    word_stb : In(1)
        Push ``word_data`` this cycle.
    start, stop, abort : In(1)
        Strobes: begin executing queued records; controlled stop; immediate stop + flush.
    kill : In(1)
        Level (interlocks): no new step rise after this cycle, then as ``abort``.
    stop_request : In(1)
        Level (interlocks): controlled stop; blocks ``start`` and jogs while high.
    clear_flags : In(4)
        Strobe mask clearing sticky flags (bit order as ``flags``).
    jog_start, jog_stop : In(axes)
        Per-axis strobes.
    jog_vel : In(signed(32)).array(axes)
        Jog target velocity, format ``VELOCITY`` [steps/tick] (not on the area-first build).
    jog_rd_axis, jog_rd_en : Out(range(axes)), Out(1)
        Area-first build only: the axis of this cycle's ``jog_start`` (when there is one),
        whose ``jog_vel`` the top reads from the bank's block RAM.
    timing_zero : In(1)
        Area-first build only: some axis' ``step_len``, ``step_space``, ``dir_setup`` or
        ``dir_hold`` is 0 (the top takes it from the bank's zero flags, which follow the
        registers: the same cycles as a compare of these ports).
    jog_word, jog_valid : In(signed(32)), In(1)
        Area-first build only: in the two cycles after a ``jog_rd_en``, that axis'
        ``jog_vel`` as it was in the ``jog_rd_en`` cycle, and whether it was written since
        reset (if not, it is taken as 0 and ``jog_word`` means nothing).
    jog_accel, stop_decel : In(32).array(axes)
        Format ``ACCEL`` [steps/tick²], 0 = no limit (not on the area-first build).
    jog_jerk : In(32).array(axes)
        Format ``JERK`` [steps/tick³], 0 = trapezoid (not on the area-first build).
    ramp_cfg_axis, ramp_cfg_stop, ramp_cfg_en : Out(range(axes)), Out(1), Out(1)
        Area-first build only, instead of the three above: the axis entering the ramp in
        this cycle (when one does), its mode (1 = stop), and whether one does (entries are
        ``SEQ_RAMP_LATENCY`` cycles apart).
    ramp_accel, ramp_jerk : In(32), In(32)
        Area-first build only: in the cycle after an entry, the values of that axis'
        ``stop_decel`` (``ramp_cfg_stop``) or ``jog_accel``, and of its ``jog_jerk``, as
        they were in the entry cycle (the top reads them from the bank's block RAM; the same
        rules as the arrays on the other build).
    vmax : In(32).array(axes)
        Format ``VMAX``: largest |increment| accepted [steps/tick].
    step_len, step_space, dir_setup, dir_hold : In(16).array(axes)
        Step timing [clock cycles].
    inhibit_pos, inhibit_neg : In(axes)
        Levels (limit switches): no step toward that side.
    step, dir : Out(axes)
        Pins.
    pos : Out(signed(32)).array(axes)
        Emitted step positions [steps].
    vel : Out(signed(46)).array(axes)
        Current per-tick increments, format ``VEL_ACC``.
    state : Out(3)
        :class:`State`.
    idle, running, ramping, stopping : Out(1)
        Idle; Armed or Run; Jog; Stop.
    fifo_level : Out(range(fifo_depth + 1))
        Queued records.
    fifo_empty, fifo_full : Out(1)
        FIFO status.
    flags : Out(4)
        Sticky: underrun, overflow, timing_wait, bad_value.
    records_done : Out(32)
        Records completed since reset.
    tick : Out(1)
        The shared tick enable.
    """

    def __init__(self, axes: int = 4, tick_log2: int = 10, fifo_depth: int = 256,
                 registered_inputs: bool = False, area_first: bool = False) -> None:
        if not isinstance(tick_log2, int) or not min_tick_log2(axes) <= tick_log2 <= 16:
            self._MustUse__silence = True  # never elaborated: do not warn about it
            raise ValueError(
                f"tick_log2 must be an integer in {min_tick_log2(axes)}..16 for {axes} axes, "
                f"not {tick_log2!r}"
            )
        self.axes, self.tick_log2, self.fifo_depth = axes, tick_log2, fifo_depth
        self.registered_inputs = registered_inputs
        self.area_first = bool(area_first)
        if self.area_first:
            # the sequential ramp takes SEQ_RAMP_LATENCY cycles per axis, within one tick
            try:
                check_sequential_ramp_tick(axes, tick_log2, SEQ_RAMP_LATENCY)
            except ValueError:
                self._MustUse__silence = True  # never elaborated: do not warn about it
                raise
        assert (1 << tick_log2) > axes + RAMP_LATENCY  # a ramp sequence ends within its tick
        tw = STEP_TIMING.width
        if self.area_first:  # the ramp's configuration and JOG_VEL, from the bank's RAM
            ramp_cfg = {"ramp_cfg_axis": Out(range(max(axes, 2))), "ramp_cfg_stop": Out(1),
                        "ramp_cfg_en": Out(1),
                        "ramp_accel": In(ACCEL.width), "ramp_jerk": In(JERK.width),
                        "jog_rd_axis": Out(range(max(axes, 2))), "jog_rd_en": Out(1),
                        "jog_word": In(signed(VELOCITY.width)), "jog_valid": In(1),
                        "timing_zero": In(1)}
        else:
            ramp_cfg = {"jog_vel": In(signed(VELOCITY.width)).array(axes),
                        "jog_accel": In(ACCEL.width).array(axes),
                        "jog_jerk": In(JERK.width).array(axes),
                        "stop_decel": In(ACCEL.width).array(axes)}
        super().__init__({
            "word_data": In(32), "word_stb": In(1),
            "start": In(1), "stop": In(1), "abort": In(1), "kill": In(1),
            "stop_request": In(1), "clear_flags": In(4),
            "jog_start": In(axes), "jog_stop": In(axes),
            **ramp_cfg,
            "vmax": In(VMAX.width).array(axes),
            "step_len": In(tw).array(axes), "step_space": In(tw).array(axes),
            "dir_setup": In(tw).array(axes), "dir_hold": In(tw).array(axes),
            "inhibit_pos": In(axes), "inhibit_neg": In(axes),
            "step": Out(axes), "dir": Out(axes),
            "pos": Out(signed(POSITION.width)).array(axes),
            "vel": Out(signed(VEL_ACC.width)).array(axes),
            "state": Out(3),
            "idle": Out(1), "running": Out(1), "ramping": Out(1), "stopping": Out(1),
            "fifo_level": Out(range(fifo_depth + 1)),
            "fifo_empty": Out(1), "fifo_full": Out(1),
            "flags": Out(4),
            "records_done": Out(32),
            "tick": Out(1),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        n = self.axes
        # area-first: d2 / d3 handed from the FIFO's block RAM to the ramp's d2 service
        # instead of kept in its shadow and the interpolators; vel + d2 from a register (in
        # the adder's own cells), so the VMAX check's carry chain does not follow the adder's
        # in one cycle
        m.submodules.fifo = fifo = SegmentFifo(n, self.fifo_depth, late_d23=self.area_first,
                                               rebase_p0=self.area_first)
        ip = [AxisInterpolator(self.tick_log2, registered_next=self.area_first,
                               external_d2=self.area_first, rebase_p0=self.area_first)
              for _ in range(n)]
        # one pipelined ramp, time-shared by the axes (2**tick_log2 > axes + RAMP_LATENCY);
        # area-first: one sequential ramp, an axis every SEQ_RAMP_LATENCY cycles
        m.submodules.ramp = rp = SeqRamp() if self.area_first else RampPipeline()
        sg = [(AreaStepGen if self.area_first else StepGen)() for _ in range(n)]
        for i in range(n):
            m.submodules[f"interp{i}"] = ip[i]
            m.submodules[f"stepgen{i}"] = sg[i]

        tick_cnt = Signal(self.tick_log2)
        state = Signal(3)
        remaining = Signal(N_MAX_LOG2 + 1)
        rem_one = Signal()  # remaining == 1, kept in step with it (a flag instead of a compare)
        last = Signal()
        if not self.area_first:  # (the area-first build keeps them in block RAM)
            target = [Signal(signed(VEL_ACC.width), name=f"target{i}") for i in range(n)]
        jog_set = Signal(n)  # area-first: axis i's new target is written this cycle
        t_on = Signal(n)  # target[i] holds the axis' jog target (else it is 0)
        flags = Signal(4)
        set_flags = Signal(4)
        m.d.sync += tick_cnt.eq(tick_cnt + 1)
        # registered: high in the cycle tick_cnt reads 2**k - 1, decided one cycle ahead
        tick = Signal()
        m.d.sync += tick.eq(tick_cnt == (1 << self.tick_log2) - 2)
        tick_next = Signal()  # tick of the next cycle (the same compare)

        if self.registered_inputs:
            kill, abort, stop_req = Signal(name="kill_q"), Signal(name="abort_q"), Signal(
                name="stop_request_q")
            inh_pos, inh_neg = Signal(n, name="inhibit_pos_q"), Signal(n, name="inhibit_neg_q")
            m.d.sync += [kill.eq(self.kill), abort.eq(self.abort),
                         stop_req.eq(self.stop_request),
                         inh_pos.eq(self.inhibit_pos), inh_neg.eq(self.inhibit_neg)]
        else:
            kill, abort, stop_req = self.kill, self.abort, self.stop_request
            inh_pos, inh_neg = self.inhibit_pos, self.inhibit_neg
        blk = Signal()
        stop_any = Signal()
        m.d.comb += [blk.eq(abort | kill), stop_any.eq(self.stop | stop_req)]
        # kill / abort in cycle c: the velocities drop to 0 and no step rises after c at once;
        # the wide position rebase and the S-curve state clear follow at the end of c + 1, from
        # a register (blk_d). The step generators take the command through one register
        # (their cmd_next input), so they see the rebased command only in c + 3 and stay blocked
        # through c + 2 (blk_dd); the area-first ones see it in c + 2, still blocked. Nothing
        # can see the difference: the command moves only into the blocked generators, the
        # state is Idle in c + 1 (no record, ramp or vmax check uses the old values before
        # c + 2), and the emitted position the rebase takes cannot change while blocked. This
        # keeps the interlocks' kill off ~1,000 flip-flop inputs.
        blk_d, blk_dd = Signal(name="blk_d"), Signal(name="blk_dd")
        m.d.sync += [blk_d.eq(blk), blk_dd.eq(blk_d)]
        # the step generators' block: blk | blk_d | blk_dd, from one flip-flop when the
        # unregistered kill / abort are at hand (the interlocks' kill would otherwise pass a
        # flip-flop and an OR before its ~100 loads per generator)
        sg_block = Signal()
        if self.registered_inputs:
            m.d.sync += sg_block.eq(self.kill | self.abort | blk | blk_d)
        else:
            m.d.comb += sg_block.eq(blk | blk_d | blk_dd)

        # FIFO, status
        m.d.comb += [
            fifo.w_data.eq(self.word_data), fifo.w_stb.eq(self.word_stb),
            self.fifo_level.eq(fifo.level), self.fifo_empty.eq(fifo.empty),
            self.fifo_full.eq(fifo.full), self.tick.eq(tick), self.state.eq(state),
            self.idle.eq(state == State.IDLE),
            self.running.eq((state == State.RUN) | (state == State.ARMED)),
            self.ramping.eq(state == State.JOG), self.stopping.eq(state == State.STOP),
            self.flags.eq(flags),
        ]

        # per-axis wiring and vmax checks
        sh_v = ACC_FRAC - VELOCITY.frac
        bad_adv_now = Signal(n)
        bad_load_now = Signal(n)
        # registered: vel, d2 and the shadow's d1 words are stable for cycles before a tick, so
        # the check made in the cycle before it is the same and the long compare leaves the FSM.
        # In Run, vel and d2 change only at ticks, so the sum vel + d2 is registered once more
        # (vel_next_q): the check reads it from a flip-flop, two cycles after the change.
        bad_adv = Signal(n)
        bad_load = Signal(n)
        m.d.sync += [bad_adv.eq(bad_adv_now), bad_load.eq(bad_load_now)]
        # registered as well: on the core, JOG_VEL / VMAX and the AXIS_CTRL strobe come from
        # different bus writes, so the values compared in the cycle before a jog_start are the
        # ones of its own cycle
        bad_jog_now = Signal(n)
        bad_jog = Signal(n)
        m.d.sync += bad_jog.eq(bad_jog_now)
        if self.area_first:
            jog_start, jog_stop = self._jog_reads(m, blk | stop_any, bad_jog_now)
            jog_word = self.jog_word
            jog_zero = Signal()  # (a JOG_VEL not written since reset is 0)
            m.d.comb += jog_zero.eq(~self.jog_valid | (jog_word == 0))
        else:
            jog_start, jog_stop = self.jog_start, self.jog_stop
        zero_timing = Signal(n)
        targets_zero = Signal()
        if self.area_first:
            # the normal program end (forces every velocity to 0; the timing-first build
            # writes it out where it uses it, as its measured netlist has it)
            prog_end = Signal()
            m.d.comb += prog_end.eq((state == State.RUN) & tick & rem_one & ~fifo.rec_valid
                                    & last)
            # The interpolators' vel_next takes vel + d2_now in its slot: d2 from the ramp's d2
            # service, or a ramp result's velocity change (vel_delta), which is wider
            d2_now = Signal(signed(VEL_ACC.width + 1))
            m.d.comb += d2_now.eq(Mux(rp.vel_delta, rp.svc_sum[:VEL_ACC.width + 1],
                                      rp.svc_sum[:D2_ACC.width].as_signed()))
            # One compare per axis for both tick checks: a tick either advances (Run inside a
            # record) or loads (Armed, Run at a record's last tick), known since the tick
            # before (state enters Run and rem_one changes only at ticks), so the operand is
            # chosen by a register of that (the choice, the sign and the operand bits meet in
            # the compare's own XOR LUT) and the other check's result is never used.
            tick_adv = Signal()
            m.d.sync += tick_adv.eq((state == State.RUN) & ~rem_one)
        for i in range(n):
            vm = self.vmax[i]
            vel_next_q = Signal.like(ip[i].vel_next, name=f"vel_next_q{i}")
            if self.area_first:
                # the interpolator's vel_next is registered already: in Run vel + d2 changes
                # only at ticks (>= 32 cycles apart), so the check of the cycle before a tick
                # sees the same sum
                m.d.comb += vel_next_q.eq(ip[i].vel_next)
            else:
                m.d.sync += vel_next_q.eq(ip[i].vel_next)
            assert D1.frac == VELOCITY.frac == VMAX.frac
            if self.area_first:
                bad_tick = beyond(m, Mux(tick_adv, vel_next_q, fifo.rec_d1[i] << sh_v), vm,
                                  sh_v, f"bad_tick{i}")
                m.d.comb += [bad_adv_now[i].eq(bad_tick), bad_load_now[i].eq(bad_tick)]
            else:
                m.d.comb += [
                    # |vel + d2| > vmax, vmax shifted to the internal scale
                    bad_adv_now[i].eq(beyond(m, vel_next_q, vm, sh_v, f"bad_adv{i}")),
                    # same scale: compare the raw 32-bit fields
                    bad_load_now[i].eq(beyond(m, fifo.rec_d1[i], vm, 0, f"bad_load{i}")),
                ]
            if not self.area_first:  # (area-first: one compare in _jog_reads; timing_zero)
                m.d.comb += bad_jog_now[i].eq(beyond(m, self.jog_vel[i], vm, 0, f"bad_jog{i}"))
                m.d.comb += zero_timing[i].eq(
                    (self.step_len[i] == 0) | (self.step_space[i] == 0)
                    | (self.dir_setup[i] == 0) | (self.dir_hold[i] == 0))
            m.d.comb += [
                ip[i].p0.eq(fifo.rec_p0[i]), ip[i].d1.eq(fifo.rec_d1[i]),
                *([ip[i].d2_slot.eq(rp.svc_valid & (rp.svc_axis_out == i)),
                   ip[i].d2_now.eq(d2_now)] if self.area_first
                  else [ip[i].d2_in.eq(fifo.rec_d2[i]), ip[i].d3_in.eq(fifo.rec_d3[i])]),
                *([fifo.rebase_to[i].eq(Cat(Const(1 << (P0.frac - 1), P0.frac), sg[i].pos))]
                  if self.area_first else [ip[i].rebase_pos.eq(sg[i].pos)]),
                # (area-first: a ramp result arrives as a velocity change, through d2_now)
                *([] if self.area_first else [ip[i].vel_in.eq(rp.vel_next)]),
                # the timing-first step generator registers the command (its compare of the
                # next cycle is prepared from cmd_next), so the DDS carry never reaches it in
                # a cycle; the area-first one compares the accumulator's own register
                (sg[i].cmd if self.area_first else sg[i].cmd_next).eq(ip[i].cmd),
                sg[i].block.eq(sg_block),
                # (area-first: the program end's velocity 0 through zero_vel, as there is no
                # vel_in; the same, as nothing loads or advances then)
                ip[i].rebase.eq(blk_d),
                ip[i].zero_vel.eq(blk | prog_end if self.area_first else blk),
                sg[i].step_len.eq(self.step_len[i]), sg[i].step_space.eq(self.step_space[i]),
                sg[i].dir_setup.eq(self.dir_setup[i]), sg[i].dir_hold.eq(self.dir_hold[i]),
                sg[i].inhibit_pos.eq(inh_pos[i]), sg[i].inhibit_neg.eq(inh_neg[i]),
                self.step[i].eq(sg[i].step), self.dir[i].eq(sg[i].dir),
                self.pos[i].eq(sg[i].pos), self.vel[i].eq(ip[i].vel),
            ]
        # one flag per target, written with it (a 46-bit compare per axis off the state logic)
        tzero = Signal(n, init=(1 << n) - 1)
        m.d.comb += targets_zero.eq(tzero.all())
        assert ACCEL.frac + 6 == ACC_FRAC and JERK.frac == ACC_FRAC

        # ramp sequencer: a Jog/Stop tick feeds axis 0 into the ramp pipeline in the tick cycle,
        # axis i i cycles later; its result lands RAMP_LATENCY cycles after it entered. The mode
        # (jog or stop) is the state's in the cycle an axis enters, and travels with it; Idle
        # is decided when the last axis lands. A stop that begins while a Jog sequence is in
        # flight therefore feeds the axes still to come in stop mode: they must not ramp to
        # the just-cleared targets at their jog accel (0 = no limit would stop them dead).
        seq = Signal(range(max(n, 2)))  # next axis to enter, 0 = none pending
        seq_zero = Signal()
        ra = [Signal(signed(RAMP_W), name=f"ramp_a{i}") for i in range(n)]
        rb = [Signal(RAMP_W, name=f"ramp_brake{i}") for i in range(n)]
        r_on = Signal(n)  # ra[i] / rb[i] hold the axis' S-curve state (else it is 0)
        ramp_on = Signal()
        ramp_stop = Signal()
        cur = Signal(range(max(n, 2)))
        ramp_clear = Signal()
        # seq is 0 in every tick cycle (a sequence ends within its tick), so the axis select
        # is seq alone. Stop is left only when the last axis lands (after the sequence) or by
        # a kill / abort (which ends the sequence), so a sequence never runs Stop -> Jog.
        m.d.comb += [cur.eq(seq), ramp_stop.eq(state == State.STOP)]
        if self.area_first:
            # the next axis enters SEQ_RAMP_LATENCY cycles after the one before (gap counts
            # the cycles still to wait), the cycle its result lands
            gap = Signal(range(SEQ_RAMP_LATENCY))
            with m.If(tick & ((state == State.JOG) | (state == State.STOP))):
                m.d.comb += ramp_on.eq(1)
            with m.Elif((seq != 0) & (gap == 0)):
                m.d.comb += ramp_on.eq(1)
            with m.If(ramp_on):
                m.d.sync += gap.eq(SEQ_RAMP_LATENCY - 1)
            with m.Elif(gap != 0):
                m.d.sync += gap.eq(gap - 1)
        else:
            with m.If(tick & ((state == State.JOG) | (state == State.STOP))):
                m.d.comb += ramp_on.eq(1)
            with m.Elif(seq != 0):
                m.d.comb += ramp_on.eq(1)
        m.d.comb += [rp.in_valid.eq(ramp_on), rp.in_stop.eq(ramp_stop), rp.in_axis.eq(cur),
                     rp.flush.eq(blk)]
        sel_target = Signal(signed(VEL_ACC.width))
        if not self.area_first:  # (the area-first build reads them from the bank's RAM)
            sel_accel = Signal(ACCEL.width)
            sel_decel = Signal(ACCEL.width)
            sel_jerk = Signal(JERK.width)
        # the area-first ramp reads vel through its step 8 (SeqRamp.operand_cycles): the axis
        # in flight's, which only its own landing changes
        vel_axis = cur
        if self.area_first:
            vel_axis = Signal.like(cur, name="ramp_vel_axis")
            m.d.comb += vel_axis.eq(Mux(ramp_on, cur, rp.out_axis))
        with m.Switch(vel_axis):
            for i in range(n):
                with m.Case(i):
                    m.d.comb += rp.vel.eq(ip[i].vel)
                    if not self.area_first:
                        m.d.comb += [sel_accel.eq(self.jog_accel[i]),
                                     sel_decel.eq(self.stop_decel[i]),
                                     sel_jerk.eq(self.jog_jerk[i])]
        # The S-curve state and the targets are cleared through one flag per axis (r_on,
        # t_on) rather than in their own flip-flops: the state machine's clear decisions
        # reach 2 * n flags, not ~570 flip-flops. A cleared value reads 0 here, where the
        # flag joins the axis select, so the operands are the same in every cycle.
        a_en = [Signal(name=f"ramp_a_en{i}") for i in range(n)]
        m.d.comb += [a_en[i].eq((cur == i) & r_on[i]) for i in range(n)]
        if not self.area_first:  # (area-first: the targets' block RAM, _target_ram)
            t_en = [Signal(name=f"target_en{i}") for i in range(n)]
            m.d.comb += [t_en[i].eq((cur == i) & t_on[i]) for i in range(n)]
        if self.area_first:
            # the cycle before each ramp entry (a tick's, or the gap's last) reads the entering
            # axis' jog target
            reading = Signal(name="ramp_reading")
            m.d.comb += reading.eq(tick_next | ((seq != 0) & (gap == 1)))
            self._target_ram(m, seq, reading, t_on, jog_set, jog_word, sel_target)
            # the S-curve state in block RAM (one word per axis), read every cycle at seq, the
            # next axis to enter: the word is there in the cycle it enters (a landing writes
            # its own axis, which is read again only a tick later)
            # (a few words: Yosys would build it from flip-flops unless told to use a block)
            # (a landing writes the word of an axis that is not the next to enter, so a read in
            # a write's cycle is never used: collisions are left undefined, see hdl.bram)
            m.submodules.ramp_state = st_mem = bram(2 * RAMP_W, max(n, 2), block=True)
            st_rd, st_wr = st_mem.read_port(), st_mem.write_port()
            st_data = read_data(m, st_rd, st_wr, "ramp_state")
            st_on = Signal()
            m.d.comb += [
                st_rd.addr.eq(seq), st_on.eq(and_or([(cur == i, r_on[i]) for i in range(n)])),
                rp.a.eq(Mux(st_on, st_data[:RAMP_W], 0)),
                rp.brake.eq(Mux(st_on, st_data[RAMP_W:], 0)),
                st_wr.addr.eq(rp.out_axis), st_wr.en.eq(rp.out_valid),
                st_wr.data.eq(Cat(rp.a_next, rp.brake_next)),
            ]
        else:
            m.d.comb += [
                rp.a.eq(and_or([(a_en[i], ra[i]) for i in range(n)])),
                rp.brake.eq(and_or([(a_en[i], rb[i]) for i in range(n)])),
                sel_target.eq(and_or([(t_en[i], target[i]) for i in range(n)])),
            ]
        if self.area_first:
            # the entering axis and mode ask for its STOP_DECEL or JOG_ACCEL and its JOG_JERK
            # (of the entry cycle), which arrive a cycle later, when SeqRamp reads them
            cfg_stop = Signal()  # (held: SeqRamp reads jerk through its step 5)
            with m.If(ramp_on):
                m.d.sync += cfg_stop.eq(ramp_stop)
            m.d.comb += [
                self.ramp_cfg_axis.eq(cur), self.ramp_cfg_stop.eq(ramp_stop),
                self.ramp_cfg_en.eq(ramp_on),
                rp.target.eq(Mux(ramp_stop, 0, sel_target)), rp.accel.eq(self.ramp_accel << 6),
                rp.jerk.eq(Mux(cfg_stop, 0, self.ramp_jerk)),
            ]
        else:
            with m.If(ramp_stop):
                m.d.comb += [rp.target.eq(0), rp.accel.eq(sel_decel << 6)]
            with m.Else():
                m.d.comb += [rp.target.eq(sel_target), rp.accel.eq(sel_accel << 6),
                             rp.jerk.eq(sel_jerk)]
        with m.If(ramp_on):
            m.d.sync += seq.eq(Mux(cur == n - 1, 0, cur + 1))
        # results landing. A result that lands in a kill / abort cycle (the pipeline's flush
        # clears the stages, not the output) changes nothing visible: zero_vel wins over
        # set_vel, the S-curve state is cleared by blk_d before the next read (seq is 0, the
        # state Idle), and the state machine is in its blk branch.
        for i in range(n):
            with m.If(rp.out_valid & (rp.out_axis == i)):
                m.d.comb += ip[i].set_vel.eq(1)
                if self.area_first:  # the S-curve state: written to block RAM above
                    m.d.sync += r_on[i].eq(1)
                else:
                    m.d.sync += [ra[i].eq(rp.a_next), rb[i].eq(rp.brake_next), r_on[i].eq(1)]
        # zero_so_far: this result and every earlier one of its sequence are 0; stop_done: the
        # last axis' stop result ends the sequence with every axis at 0. Both are registers,
        # decided from the pipeline's next-cycle tags (the stop's end flushes the FIFO, a
        # wide fan-out that must not hang off the velocity's zero test).
        zero_so_far = Signal(init=1)  # vel_next_zero is 1 out of reset, out_axis 0
        stop_done = Signal()
        last_axis = Signal()
        seq_zero_next = Signal()
        zero_next = Signal()
        m.d.comb += [
            last_axis.eq(rp.out_valid & (rp.out_axis == n - 1)),
            seq_zero_next.eq(Mux(rp.out_valid, zero_so_far, seq_zero)),
            zero_next.eq(Mux(rp.next_axis == 0, 1, seq_zero_next) & rp.next_zero),
        ]
        m.d.sync += [
            seq_zero.eq(seq_zero_next),
            zero_so_far.eq(zero_next),
            stop_done.eq(rp.next_valid & (rp.next_axis == n - 1) & rp.next_stop & zero_next),
        ]

        # The wide loads and advances (FIFO take, every interpolator's acc / vel / d2 / d3)
        # come from decisions registered a cycle ahead: a tick is known one cycle early, and
        # in the cycle before it (never a tick itself) the state can only stay or go Idle /
        # Stop, or Idle go Armed on start. Only the stop strobe / request of the tick cycle
        # itself (Armed: no load) is applied after the register. A kill or abort in the tick
        # cycle is not: the FIFO's flush wins over take, and the interpolators' zero_vel over
        # load and advance, with the rebase of the cycle after overwriting the rest; the
        # state machine below takes the same decisions for its own registers.
        armed_next, run_next = Signal(), Signal()
        load_armed, load_run, advance_all, load_go = Signal(), Signal(), Signal(), Signal()
        m.d.comb += [
            tick_next.eq(tick_cnt == (1 << self.tick_log2) - 2),
            armed_next.eq(~blk & ~stop_any & ((state == State.ARMED)
                                              | ((state == State.IDLE) & self.start))),
            run_next.eq(~blk & ~stop_any & (state == State.RUN)),
        ]
        pre = tick_next & fifo.rec_valid_next & ~bad_load_now.any()
        m.d.sync += [
            load_armed.eq(pre & armed_next),
            load_run.eq(pre & run_next & rem_one),
            advance_all.eq(tick_next & run_next & ~rem_one & ~bad_adv_now.any()),
        ]
        m.d.comb += [
            load_go.eq(load_run | (load_armed & ~stop_any)),
            fifo.take.eq(load_go),
        ]
        m.d.comb += [ip[i].load.eq(load_go) for i in range(n)]
        m.d.comb += [ip[i].advance.eq(advance_all) for i in range(n)]
        if self.area_first:
            # the interpolators' d2 lives in the ramp's register file (its d2 service, idle
            # ramp only: loads and advances are Armed / Run ticks): the FIFO hands out a
            # record's d2 words after the load (d2 = word) and its d3 words after each
            # advance (d2 += d3), the service adds and keeps them, and each interpolator
            # takes its new d2 two cycles later for vel + d2
            word = fifo.d23_data
            m.d.comb += [
                fifo.advance.eq(advance_all),
                rp.svc_read.eq(fifo.d23_d2 | fifo.d23_d3), rp.svc_load.eq(fifo.d23_d2),
                rp.svc_axis.eq(fifo.d23_axis),
                rp.svc_y.eq(Mux(fifo.d23_d2, word.as_signed() << (ACC_FRAC - D2.frac),
                                word[32 - D3.width:].as_signed())),
            ]

        def load_all():
            m.d.sync += [remaining.eq(fifo.rec_n_minus1 + 1), last.eq(fifo.rec_last),
                         rem_one.eq(fifo.rec_n_minus1 == 0)]

        def enter_stop():
            m.d.sync += state.eq(State.STOP)
            m.d.comb += ramp_clear.eq(1)

        m.d.comb += set_flags[FLAG_OVERFLOW].eq(fifo.refused)
        m.d.comb += set_flags[FLAG_TIMING_WAIT].eq(sum(sg[i].timing_wait for i in range(n)) != 0)
        with m.If(self.timing_zero if self.area_first else zero_timing.any()):
            m.d.comb += set_flags[FLAG_BAD_VALUE].eq(1)

        # The FIFO flush, written once outside the state machine (which takes the same three
        # decisions for its state): a kill / abort, a stop while Armed, the end of a stop. Not
        # gated by blk inside, so the interlocks' kill meets it in one OR.
        m.d.comb += [
            fifo.flush.eq(blk | ((state == State.ARMED) & stop_any)
                          | ((state == State.STOP) & stop_done)),
        ]
        if self.area_first:
            # the rebase of cycle c + 1 takes p0 (rebase_p0): the shadow holds pos + 1/2 from
            # c + 1 on (pos does not change after c, where the generators are blocked already)
            m.d.comb += fifo.rebase.eq(blk)
        with m.If(blk):
            m.d.sync += [state.eq(State.IDLE), seq.eq(0), tzero.eq((1 << n) - 1), t_on.eq(0)]
        with m.Else():
            # An If/Elif chain rather than a Switch: Yosys writes one Verilog process per
            # assigned signal, and a Switch whose Cases assign different signals becomes an
            # incomplete case statement in each (Verilator CASEINCOMPLETE).
            with m.If(state == State.IDLE):
                with m.If(self.start & ~stop_any):
                    m.d.sync += state.eq(State.ARMED)
                with m.Elif(jog_start.any() & ~stop_any):
                    with m.If((jog_start & ~bad_jog).any()):
                        m.d.sync += state.eq(State.JOG)
                        m.d.comb += ramp_clear.eq(1)
            with m.Elif(state == State.ARMED):
                with m.If(stop_any):
                    m.d.sync += state.eq(State.IDLE)
                with m.Elif(tick & fifo.rec_valid):
                    with m.If(bad_load.any()):
                        m.d.comb += set_flags[FLAG_BAD_VALUE].eq(1)
                        enter_stop()
                    with m.Else():
                        load_all()
                        m.d.sync += state.eq(State.RUN)
            with m.Elif(state == State.RUN):
                with m.If(tick):
                    with m.If(~rem_one):
                        with m.If(bad_adv.any()):
                            m.d.comb += set_flags[FLAG_BAD_VALUE].eq(1)
                            enter_stop()
                        with m.Else():
                            m.d.sync += [remaining.eq(remaining - 1),
                                         rem_one.eq(remaining == 2)]
                    with m.Else():
                        m.d.sync += self.records_done.eq(self.records_done + 1)
                        with m.If(fifo.rec_valid):
                            with m.If(bad_load.any()):
                                m.d.comb += set_flags[FLAG_BAD_VALUE].eq(1)
                                enter_stop()
                            with m.Else():
                                load_all()
                        with m.Elif(last):
                            m.d.comb += [ip[i].set_vel.eq(1) for i in range(n)]
                            m.d.comb += ramp_clear.eq(1)
                            # vel_in = ramp output; force 0 through a zero target below
                            m.d.sync += state.eq(State.IDLE)
                        with m.Else():
                            m.d.comb += set_flags[FLAG_UNDERRUN].eq(1)
                            enter_stop()
                with m.If(stop_any):
                    enter_stop()
            with m.Elif(state == State.JOG):
                with m.If(last_axis & ~rp.out_stop & zero_so_far & targets_zero
                          & ~jog_start.any()):
                    m.d.sync += state.eq(State.IDLE)
                with m.If(stop_any):
                    enter_stop()
            with m.Elif(state == State.STOP):
                with m.If(stop_done):
                    m.d.sync += state.eq(State.IDLE)

            # jog targets (Idle or Jog only, not while a stop is requested)
            with m.If(((state == State.IDLE) & ~self.start) | (state == State.JOG)):
                with m.If(~stop_any):
                    for i in range(n):
                        with m.If(jog_start[i]):
                            with m.If(bad_jog[i]):
                                m.d.comb += set_flags[FLAG_BAD_VALUE].eq(1)
                            with m.Else():
                                if self.area_first:  # (the word: _target_ram)
                                    m.d.comb += jog_set[i].eq(1)
                                    m.d.sync += [t_on[i].eq(self.jog_valid),
                                                 tzero[i].eq(jog_zero)]
                                else:
                                    m.d.sync += [target[i].eq(self.jog_vel[i] << sh_v),
                                                 t_on[i].eq(1),
                                                 tzero[i].eq(self.jog_vel[i] == 0)]
                        with m.Elif(jog_stop[i]):
                            m.d.sync += [t_on[i].eq(0), tzero[i].eq(1)]
            with m.If(stop_any):
                m.d.sync += [t_on.eq(0), tzero.eq((1 << n) - 1)]

        # the normal program end forces velocity 0 through vel_in
        if not self.area_first:
            with m.If((state == State.RUN) & tick & rem_one & ~fifo.rec_valid & last):
                m.d.comb += [ip[i].vel_in.eq(0) for i in range(n)]

        with m.If(ramp_clear | blk_d):
            m.d.sync += r_on.eq(0)
        m.d.sync += flags.eq((flags & ~self.clear_flags) | set_flags)
        return m

    def _jog_reads(self, m: Module, cancel: Value, bad_jog_now: Signal
                   ) -> tuple[Signal, Signal]:
        """Area-first: the jog strobes' ``JOG_VEL`` read and their two-cycle delay; returns
        the strobes as they act (``jog_start``, ``jog_stop``).

        A ``jog_start`` strobe in cycle ``s`` asks for its axis' ``JOG_VEL`` (``jog_rd_axis``,
        ``jog_rd_en``), which is on ``jog_word`` in ``s + 1`` and ``s + 2`` (the bank's block
        RAM holds a read until the next, and starts are at least two cycles apart). In
        ``s + 1`` one compare checks it against that axis' ``vmax`` (registered, as on the
        other build); in ``s + 2`` the start acts, with the check and the word. A ``jog_stop``
        acts two cycles late too, so starts and stops keep their order. A kill, an abort or a
        stop (``cancel``) in ``s`` or ``s + 1`` drops both, as it would in ``s + 2``.
        """
        n = self.axes
        starts = [Signal(n, name=f"jog_start_d{k}") for k in (1, 2)]
        stops = [Signal(n, name=f"jog_stop_d{k}") for k in (1, 2)]
        for src, (d1, d2) in ((self.jog_start, starts), (self.jog_stop, stops)):
            m.d.sync += [d1.eq(Mux(cancel, 0, src)), d2.eq(Mux(cancel, 0, d1))]
        axis = Signal.like(self.jog_rd_axis, name="jog_axis")
        m.d.comb += [
            self.jog_rd_en.eq(self.jog_start.any()),
            self.jog_rd_axis.eq(and_or([(self.jog_start[i], i) for i in range(1, n)])
                                if n > 1 else 0),
        ]
        with m.If(self.jog_rd_en):
            m.d.sync += axis.eq(self.jog_rd_axis)
        vmax = and_or([(axis == i, self.vmax[i]) for i in range(n)]) if n > 1 else self.vmax[0]
        bad = beyond(m, self.jog_word, vmax, 0, "bad_jog")
        m.d.comb += bad_jog_now.eq((bad & self.jog_valid).replicate(n))
        return starts[1], stops[1]

    def _target_ram(self, m: Module, seq: Signal, reading: Signal, t_on: Signal,
                    jog_set: Signal, jog_word: Value, sel_target: Signal) -> None:
        """Area-first: the jog targets in block RAM, two words per axis (the raw ``jog_vel``
        bits), instead of 32 flip-flops each and a 4:1 multiplexer.

        The word of ``seq`` (the next axis to enter) that its pointer bit names is read, with
        its ``t_on``, in the cycle before each ramp entry: a tick's (``tick_next``) or the
        gap's last. A jog start writes ``jog_word`` into its axis' other word and flips the
        pointer a cycle later: a read in the start's own cycle still takes the old word (an
        entry in the cycle after counts from the old target, the rule of the module doc),
        and never meets the write.
        """
        n = self.axes
        sh_v = ACC_FRAC - VELOCITY.frac
        m.submodules.targets = mem = bram(VELOCITY.width, 2 * max(n, 2), block=True)
        rd, wr = mem.read_port(), mem.write_port()
        data = read_data(m, rd, wr, "targets")
        on_q = Signal(name="target_on_q")
        ptr = Signal(n, name="target_ptr")  # the word in use per axis
        m.d.comb += [rd.addr.eq(Cat((ptr >> seq)[0], seq)), rd.en.eq(reading)]
        with m.If(reading):
            m.d.sync += on_q.eq((t_on >> seq)[0])
        m.d.comb += sel_target.eq(Mux(on_q, data.as_signed() << sh_v, 0))

        axis = Signal(range(max(n, 2)), name="target_w_axis")
        m.d.comb += axis.eq(and_or([(jog_set[i], i) for i in range(1, n)]) if n > 1 else 0)
        m.d.sync += ptr.eq(ptr ^ jog_set)
        m.d.comb += [
            wr.addr.eq(Cat(~(ptr >> axis)[0], axis)), wr.en.eq(jog_set.any()),
            wr.data.eq(jog_word),
        ]
