"""``MotionCore``: the whole FPGA motion core behind one AXI4-Lite slave.

AXI4-Lite → CSR bank (built from :data:`sw.regmap.REGMAP`) → segment FIFO → per-axis
interpolator / ramp / DDS step generator (:class:`hdl.datapath.MotionDatapath`), beside the
input conditioning, interlocks and watchdog. This module only wires: every behaviour lives in
the blocks, every register in the map.
"""

from __future__ import annotations

from amaranth import Cat, Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import ACC_FRAC
from sw.regmap import REGMAP, RegisterMap, build_regmap

from .axi_lite import AXI4LiteSlave, axil_members, forward_axil
from .csr import CSRBank
from .datapath import MotionDatapath, State
from .inputs import DEBOUNCE_SHIFT, InputConditioner
from .interlocks import FAULT_NAMES, SPARE_NAMES, Interlocks
from .watchdog import Watchdog

__all__ = ["AXI_ADDR_WIDTH", "MotionCore"]

#: The registers the area-first ramp reads from the bank's block RAM.
_RAMP_REGS = ("JOG_ACCEL", "JOG_JERK", "STOP_DECEL")
# area-first: what each of the bank's fabric ports reads (the ramp's two, the jog starts')
_PORT_REGS = (("JOG_ACCEL", "STOP_DECEL"), ("JOG_JERK",), ("JOG_VEL",))
# area-first: the step timing registers, whose zero test the bank keeps (zero_flags)
_TIMING_REGS = ("STEP_LEN", "STEP_SPACE", "DIR_SETUP", "DIR_HOLD")

AXI_ADDR_WIDTH = 12
"""Byte-address bits of the AXI4-Lite slave (a 4 KiB window)."""

# The datapath's sticky flags (bit order of MotionDatapath.flags) as interlocks spare faults.
_DATAPATH_FLAGS = ("underrun", "overflow", "timing_wait", "bad_value")
ALL_FAULTS = (*FAULT_NAMES, *SPARE_NAMES)  # the FAULT register's bit order


class MotionCore(wiring.Component):
    """The motion core.

    Parameters
    ----------
    clk_hz : int
        Clock frequency [Hz]; only reported in ``CLK_HZ`` (all timing is in cycles and ticks).
    tick_log2 : int
        Interpolator tick = every ``2**tick_log2`` cycles.
    axes : int
        Number of axes (default 4).
    fifo_depth : int
        Segment FIFO depth [records], a power of two (default 256).
    area_first : int
        1: the area-first blocks (see :class:`hdl.datapath.MotionDatapath`), with
        ``JOG_ACCEL``, ``JOG_JERK`` and ``STOP_DECEL`` kept only in the bank's read-back RAM
        (``CSRBank(ram_only=...)``), which the ramp reads, and an AXI4-Lite slave with
        one-entry buffers (``AXI4LiteSlave(full_rate=False)``: a beat every second cycle
        per channel); 0 (default): the timing-first blocks, every register in flip-flops.
        The same behaviour in every cycle either way, but for the ramp's schedule
        (:class:`hdl.ramp_seq.SeqRamp`) and the step generators acting on the command one
        cycle earlier (:class:`hdl.stepgen_area.AreaStepGen`), both followed by
        ``CoreModel(area_first=1)``, and the bus rate.

    Members
    -------
    s_axil_* : AXI4-Lite slave ports (cocotbext-axi naming, prefix ``s_axil``)
        32-bit data, 12-bit byte addresses; unmapped addresses answer SLVERR.
    step, dir : Out(axes)
        Step pulse and direction per axis.
    enable : Out(axes)
        Drive enables: ``ENABLE`` request gated by the interlocks (dropped on faults).
    gripper : Out(1)
        Gripper output (``OUTPUTS.gripper``).
    irq : Out(1)
        Interrupt (enabled faults, material event, FIFO below low water).
    estop_n : In(1)
        E-stop, active low and hard-wired so (a broken wire stops the machine).
    limit_min, limit_max, alarm : In(axes)
        Limit switches and servo alarms; polarity in ``INPUT_POLARITY`` (active low by default).
    material : In(1)
        Material-detect sensor (active high by default).
    """

    def __init__(self, clk_hz: int = 50_000_000, tick_log2: int = 10, axes: int = 4,
                 fifo_depth: int = 256, area_first: int = 0) -> None:
        if not isinstance(clk_hz, int) or not 1 <= clk_hz < 1 << 32:
            self._MustUse__silence = True  # never elaborated: do not warn about it
            raise ValueError(f"Clock frequency must be an integer in 1..{(1 << 32) - 1} Hz, "
                             f"not {clk_hz!r}")
        if not isinstance(fifo_depth, int) or fifo_depth < 2 or fifo_depth & (fifo_depth - 1):
            self._MustUse__silence = True
            raise ValueError(f"FIFO depth must be a power of two >= 2 records, not {fifo_depth!r}")
        self.clk_hz, self.tick_log2 = clk_hz, tick_log2
        if area_first not in (0, 1, False, True):
            self._MustUse__silence = True
            raise ValueError(f"area_first must be 0 or 1, not {area_first!r}")
        self.axes, self.fifo_depth, self.area_first = axes, fifo_depth, int(area_first)
        self.regmap: RegisterMap = REGMAP if axes == REGMAP.axes else build_regmap(axes)
        # Build the datapath now so a bad tick_log2 is reported at construction.
        try:
            self._datapath = MotionDatapath(axes, tick_log2, fifo_depth, registered_inputs=True,
                                            area_first=bool(area_first))
        except ValueError:
            self._MustUse__silence = True
            raise
        ones = (1 << axes) - 1
        super().__init__({
            **axil_members(AXI_ADDR_WIDTH),
            "step": Out(axes), "dir": Out(axes), "enable": Out(axes),
            "gripper": Out(1), "irq": Out(1),
            "estop_n": In(1, init=1),
            "limit_min": In(axes, init=ones), "limit_max": In(axes, init=ones),
            "alarm": In(axes, init=ones),
            "material": In(1),
        })

    def elaborate(self, platform: object) -> Module:
        m = Module()
        n = self.axes
        # area-first: the ramp's registers live in the bank's read-back RAM only, read by
        # the datapath through two more copies of it (no flip-flops, no 4:1 multiplexers);
        # that RAM is written in the bus write's own cycle (no bypass logic around its ports)
        ram_only = [f"AXIS{i}_{r}" for i in range(n) for r in (*_RAMP_REGS, "JOG_VEL")] \
            if self.area_first else []
        m.submodules.bank = bank = CSRBank(self.regmap, AXI_ADDR_WIDTH - 2,
                                           external_w1c=["FAULT", "MATERIAL_EVENT"],
                                           predecoded_writes=True, ram_only=ram_only,
                                           ram_read_ports=3 if self.area_first else 0,
                                           ram_read_regs=[
                                               [f"AXIS{i}_{r}" for i in range(n) for r in regs]
                                               for regs in _PORT_REGS] if self.area_first
                                           else None,
                                           raw_ports=[2] if self.area_first else (),
                                           early_ram_writes=bool(self.area_first),
                                           bare_strobes=["SEG_DATA"] if self.area_first
                                           else [],
                                           zero_flags=[f"AXIS{i}_{r}" for i in range(n)
                                                       for r in _TIMING_REGS]
                                           if self.area_first else [])
        m.submodules.axil = axil = AXI4LiteSlave(AXI_ADDR_WIDTH, bank,
                                                 full_rate=not self.area_first)
        m.submodules.datapath = dp = self._datapath
        # (area-first: the debouncers count ticks of a shared prescaler, DEBOUNCE_SHIFT)
        m.submodules.inputs = cond = InputConditioner(
            n, debounce_shift=DEBOUNCE_SHIFT if self.area_first else 0)
        m.submodules.interlocks = ilk = Interlocks(n)
        m.submodules.watchdog = wdt = Watchdog()

        forward_axil(m, self, axil)
        wiring.connect(m, axil.csr, bank.bus)
        wiring.connect(m, cond.conditioned, ilk.inputs)

        # --- pins and input conditioning --------------------------------------------------
        pol = bank.input_polarity
        m.d.comb += [
            cond.estop_pin.eq(self.estop_n), cond.limit_min_pin.eq(self.limit_min),
            cond.limit_max_pin.eq(self.limit_max), cond.alarm_pin.eq(self.alarm),
            cond.material_pin.eq(self.material),
            cond.debounce.eq(bank.debounce.cycles),
            cond.limit_min_active_low.eq(pol.limit_min),
            cond.limit_max_active_low.eq(pol.limit_max),
            cond.alarm_active_low.eq(pol.alarm), cond.material_active_low.eq(pol.material),
            self.step.eq(dp.step), self.dir.eq(dp.dir), self.enable.eq(ilk.enable),
            self.gripper.eq(bank.outputs.gripper),
        ]

        # --- faults: the interlocks keep the sticky register; datapath flags are spares -----
        spare = [len(FAULT_NAMES) + SPARE_NAMES.index(name) for name in _DATAPATH_FLAGS]
        clr = Signal(len(ALL_FAULTS))
        m.d.comb += clr.eq(Cat(*(getattr(bank.fault, f"{name}_clr") for name in ALL_FAULTS)))
        # A datapath flag is a level into the interlocks; hide it in the cycle its clear is
        # applied, so the clear is not refused as "input still active" (the datapath drops it
        # on the next cycle).
        # ext_faults is in the interlocks' spare order (SPARE_NAMES), which is not the
        # datapath's flag order: map by name, or timing_wait would latch as bad_value.
        ext = [dp.flags[_DATAPATH_FLAGS.index(name)] & ~clr[len(FAULT_NAMES) + j]
               for j, name in enumerate(SPARE_NAMES)]
        m.d.comb += [
            ilk.ext_faults.eq(Cat(*ext)),
            ilk.clear.eq(clr), ilk.clear_stb.eq(clr.any()),
            dp.clear_flags.eq(Cat(*(clr[b] for b in spare))),
            ilk.watchdog_expired.eq(wdt.expired), ilk.idle.eq(dp.idle),
            ilk.reaction.eq(Cat(*(getattr(bank.fault_reaction, f) for f in ALL_FAULTS))),
            ilk.stop_enable.eq(Cat(*(getattr(bank.fault_stop_enable, f) for f in ALL_FAULTS))),
            ilk.enable_request.eq(bank.enable.axes),
            ilk.material_clear.eq(bank.material_event.event_clr),
            wdt.period.eq(bank.wdt_period.cycles), wdt.kick.eq(bank.wdt_kick.stb),
        ]
        for bit, name in enumerate(ALL_FAULTS):
            m.d.comb += getattr(bank.fault, name).eq(ilk.faults[bit])
        m.d.comb += [
            # FAULT_CAUSE.source: 0 = none, else the fault bit index + 1.
            bank.fault_cause.source.eq(Mux(ilk.cause_valid, ilk.cause_source + 1, 0)),
            bank.fault_cause.axis.eq(ilk.cause_axis),
            bank.fault_cause.side.eq(ilk.cause_side),
            bank.material_event.event.eq(ilk.material_event),
        ]

        # --- IRQ: interlocks' sources plus the FIFO low-water mark --------------------------
        fifo_low = Signal()
        m.d.comb += fifo_low.eq(dp.fifo_level < bank.fifo_low_water.records)
        irq_names = [f.name for f in self.regmap.by_name("IRQ_ENABLE").fields]
        en = bank.irq_enable
        m.d.comb += [
            ilk.irq_enable.eq(Cat(*(getattr(en, f) for f in irq_names[:-1]))),
            self.irq.eq(ilk.irq | (fifo_low & en.fifo_low)),
        ]
        for i, f in enumerate(irq_names[:-1]):
            m.d.comb += getattr(bank.irq_status, f).eq(ilk.irq_pending[i])
        m.d.comb += bank.irq_status.fifo_low.eq(fifo_low & en.fifo_low)

        # --- motion control and status -------------------------------------------------------
        # The interlocks' stop reactions reach the datapath through one register (the
        # datapath's registered_inputs): their logic (every fault source, its enable and
        # reaction, the clear masks) and the datapath's (step generators, state, FIFO) would
        # otherwise share one clock cycle. So a kill in cycle c blocks new step rises from
        # c + 1 (no rise after c + 1): 3 cycles after the synchronised E-stop with the minimum
        # debounce, the enables still drop in cycle c. The limit inhibits take the same
        # register (a switch read in cycle c admits no rise toward it after c + 1);
        # AXIS_STATUS shows them unregistered. The host's abort takes the same register
        # (CTRL.ABORT acts from the second cycle after its write strobe, not the first): the
        # bank's strobe flip-flop sits far from the step generators it blocks.
        ctrl = bank.ctrl
        m.d.comb += [
            # (area-first: SEG_DATA is a bare strobe, its word the bus' in the strobe's cycle)
            dp.word_data.eq(bank.seg_data.word), dp.word_stb.eq(bank.seg_data.stb),
            dp.start.eq(ctrl.start), dp.stop.eq(ctrl.stop), dp.abort.eq(ctrl.abort),
            dp.kill.eq(ilk.kill), dp.stop_request.eq(ilk.stop_request),
            dp.inhibit_pos.eq(ilk.inhibit_pos), dp.inhibit_neg.eq(ilk.inhibit_neg),
            bank.config.axes.eq(n),
            bank.config.fifo_depth_log2.eq(self.fifo_depth.bit_length() - 1),
            bank.config.tick_log2.eq(self.tick_log2),
            bank.config.frac_bits.eq(ACC_FRAC),
            bank.clk_hz.hz.eq(self.clk_hz),
            bank.status.state.eq(Cat(dp.running | dp.stopping, dp.ramping | dp.stopping)),
            bank.status.fifo_empty.eq(dp.fifo_empty), bank.status.fifo_full.eq(dp.fifo_full),
            bank.status.fault.eq(ilk.fault), bank.status.estop_in.eq(cond.conditioned.estop),
            bank.status.enabled.eq(ilk.enable.any()), bank.status.jogging.eq(dp.ramping),
            bank.fifo_level.records.eq(dp.fifo_level),
            bank.seg_done.records.eq(dp.records_done),
            bank.inputs.estop.eq(cond.conditioned.estop),
            bank.inputs.material.eq(cond.conditioned.material),
            bank.inputs.limit_min.eq(cond.conditioned.limit_min),
            bank.inputs.limit_max.eq(cond.conditioned.limit_max),
            bank.inputs.alarm.eq(cond.conditioned.alarm),
        ]
        ticks = Signal(64)
        with m.If(dp.tick):
            m.d.sync += ticks.eq(ticks + 1)
        # RUN_TICK: the tick count just after a program's first record loaded (Armed → Run),
        # so the host can place the trajectory's tick 0 on the clock: cycle RUN_TICK·2^k − 1.
        run_tick = Signal(64)
        was_armed = Signal()
        m.d.sync += was_armed.eq(dp.state == State.ARMED)
        with m.If(was_armed & (dp.state == State.RUN)):
            m.d.sync += run_tick.eq(ticks)
        m.d.comb += [bank.ticks.value.eq(ticks), bank.run_tick.value.eq(run_tick)]

        jog_start, jog_stop = [], []
        for i in range(n):
            a = lambda name, i=i: bank.port(f"AXIS{i}_{name}")  # noqa: E731
            m.d.comb += [
                dp.step_len[i].eq(a("STEP_LEN").cycles),
                dp.step_space[i].eq(a("STEP_SPACE").cycles),
                dp.dir_setup[i].eq(a("DIR_SETUP").cycles),
                dp.dir_hold[i].eq(a("DIR_HOLD").cycles),
            ]
            if not self.area_first:  # (area-first: read from the bank's RAM, below)
                m.d.comb += [
                    dp.jog_vel[i].eq(a("JOG_VEL").value),
                    dp.jog_accel[i].eq(a("JOG_ACCEL").value),
                    dp.jog_jerk[i].eq(a("JOG_JERK").value),
                    dp.stop_decel[i].eq(a("STOP_DECEL").value),
                ]
            m.d.comb += [
                dp.vmax[i].eq(a("VMAX").value),
                a("POS").steps.eq(dp.pos[i]), a("VEL").value.eq(dp.vel[i]),
            ]
            st = a("AXIS_STATUS")
            m.d.comb += [
                st.moving.eq(dp.vel[i] != 0), st.dir.eq(dp.dir[i]),
                st.limit_min.eq(cond.conditioned.limit_min[i]),
                st.limit_max.eq(cond.conditioned.limit_max[i]),
                st.alarm.eq(cond.conditioned.alarm[i]),
                st.inhibit_pos.eq(ilk.inhibit_pos[i]), st.inhibit_neg.eq(ilk.inhibit_neg[i]),
                st.enabled.eq(ilk.enable[i]),
            ]
            jog_start.append(a("AXIS_CTRL").jog_start)
            jog_stop.append(a("AXIS_CTRL").jog_stop)
        m.d.comb += [dp.jog_start.eq(Cat(*jog_start)), dp.jog_stop.eq(Cat(*jog_stop))]
        if self.area_first:
            def word(i: int, reg: str) -> int:
                return self.regmap.by_name(f"AXIS{i}_{reg}").offset >> 2

            with m.Switch(dp.ramp_cfg_axis):
                for i in range(n):
                    with m.Case(i):
                        m.d.comb += [
                            bank.ram_rd0.addr.eq(Mux(dp.ramp_cfg_stop, word(i, "STOP_DECEL"),
                                                     word(i, "JOG_ACCEL"))),
                            bank.ram_rd1.addr.eq(word(i, "JOG_JERK")),
                        ]
            with m.Switch(dp.jog_rd_axis):
                for i in range(n):
                    with m.Case(i):
                        m.d.comb += bank.ram_rd2.addr.eq(word(i, "JOG_VEL"))
            # read in entry cycles only (16 cycles apart), as early_ram_writes needs, with bus
            # writes at least two cycles apart (the half-rate slave above)
            m.d.comb += [dp.ramp_accel.eq(bank.ram_rd0.data), dp.ramp_jerk.eq(bank.ram_rd1.data),
                         bank.ram_rd0.en.eq(dp.ramp_cfg_en), bank.ram_rd1.en.eq(dp.ramp_cfg_en)]
            # a jog start's JOG_VEL, read in the strobe's cycle: the cycle after an AXIS_CTRL
            # write, which writes no RAM word, and before the next bus write, so the read
            # never meets a write (held or not)
            m.d.comb += [dp.jog_word.eq(bank.ram_rd2.data), dp.jog_valid.eq(bank.ram_rd2.valid),
                         bank.ram_rd2.en.eq(dp.jog_rd_en)]
            m.d.comb += dp.timing_zero.eq(Cat(*(bank.port(f"AXIS{i}_{r}").zero for i in range(n)
                                                for r in _TIMING_REGS)).any())
        return m
