"""cocotb testbench of the whole MotionCore through its AXI4-Lite slave and pins.

The host side is the project's own driver (:class:`sw.driver.MotionDriver`) over
:class:`sim.cocotb_bus.CocotbAxiLiteBus`: the same code that drives the golden model.
Parameters come from the environment (set by ``cocotb_tests/test_core.py``).
"""

from __future__ import annotations

import os
from typing import Any

import cocotb
import numpy as np
from cocotb.triggers import ClockCycles, RisingEdge
from cocotb.utils import get_sim_time

from sim.analysis import analyse
from sim.cocotb_bus import CocotbAxiLiteBus
from sim.pins import StepMonitor
from sw.driver import AxisConfig, MotionDriver
from sw.segments import pack, quantise
from sw.spline import bspline_trajectory

CLK_HZ = int(os.environ.get("PM_CLK_HZ", "1000000"))
TICK_LOG2 = int(os.environ.get("PM_TICK_LOG2", "6"))
FIFO_DEPTH = int(os.environ.get("PM_FIFO_DEPTH", "32"))
PERIOD_NS = round(1e9 / CLK_HZ)
AXES = 4
STEP_LATENCY = int(os.environ.get("PM_STEP_LATENCY", "2"))


class TB:
    """Clock, reset, the AXI4-Lite host bus, the driver and the pin monitors."""

    def __init__(self, dut: Any) -> None:
        self.dut = dut
        # The clock is made in Verilog by the runner's wrapper (no Python callback per cycle).
        self.bus = CocotbAxiLiteBus(dut, dut.clk, dut.rst)
        self.driver = MotionDriver(self.bus)
        self.pins = StepMonitor(dut, AXES, PERIOD_NS)

    async def reset(self) -> None:
        self.dut.rst.value = 1
        self.dut.estop_n.value = 1
        self.dut.limit_min.value = (1 << AXES) - 1
        self.dut.limit_max.value = (1 << AXES) - 1
        self.dut.alarm.value = (1 << AXES) - 1
        self.dut.material.value = 0
        for name in ("awvalid", "wvalid", "arvalid", "bready", "rready"):
            getattr(self.dut, f"s_axil_{name}").value = 0
        await ClockCycles(self.dut.clk, 4)
        self.dut.rst.value = 0
        await RisingEdge(self.dut.clk)  # the first edge that samples rst low ends cycle 0
        self.pins.origin_ns = get_sim_time("ns")
        self.pins.start()


@cocotb.test()
async def identity_and_configuration(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    info = await tb.driver.connect()
    assert (info.axes, info.clk_hz, info.tick_log2, info.fifo_depth_records) == (
        AXES, CLK_HZ, TICK_LOG2, FIFO_DEPTH), info
    await tb.driver.configure_axis(2, AxisConfig(step_len=3, step_space=4, dir_setup=5,
                                                 dir_hold=6, max_rate_steps_s=5000,
                                                 stop_decel_steps_s2=1e5))
    got = [(await tb.driver.read(f"AXIS2_{n}"))["cycles"]
           for n in ("STEP_LEN", "STEP_SPACE", "DIR_SETUP", "DIR_HOLD")]
    assert got == [3, 4, 5, 6], got


@cocotb.test()
async def short_move_reaches_every_waypoint(dut: Any) -> None:
    """A 4-axis move through 4 waypoints: the counters end where the plan ends, exactly."""
    tb = TB(dut)
    await tb.reset()
    info = await tb.driver.connect()
    spu = np.array([100.0, 100.0, 100.0, 50.0])
    q = np.array([[0, 0, 0, 0], [1.0, -0.5, 0.3, 0.2], [2.0, -1.0, 0.1, 0.4],
                  [1.5, -0.2, 0.6, 0.0]])  # [unit]
    h = np.array([0.02, 0.015, 0.02])  # [s]
    traj = bspline_trajectory(q, h)
    records = quantise(traj, spu, info.tick_hz)
    words = pack(records)
    for a in range(AXES):
        await tb.driver.configure_axis(a, AxisConfig(step_len=2, step_space=2, dir_setup=2,
                                                     dir_hold=2, max_rate_steps_s=200_000,
                                                     stop_decel_steps_s2=1e7))
    await tb.driver.set_enable(0xF)
    await tb.driver.play(words, len(words) // len(records), poll_s=0.002)
    await tb.driver.wait_idle(timeout_s=1.0, poll_s=0.002)
    pos = await tb.driver.positions()
    want = [round(x) for x in q[-1] * spu]
    assert pos == want, f"positions {pos}, planned {want}"
    steps = [len(t.rises) for t in tb.pins.traces]
    moved = [int(sum(t.dir_at_rise)) for t in tb.pins.traces]
    assert moved == want, f"pin step counts (signed) {moved}, planned {want}; raw {steps}"
    assert not await tb.driver.faults(), await tb.driver.faults()
    # Every waypoint, read on the pins at its tick: exactly the taught step count.
    run_tick = await tb.driver.read_wide("RUN_TICK")
    start = run_tick * (1 << TICK_LOG2)  # tick 0 begins the cycle after the load cycle
    log = tb.pins.step_log(CLK_HZ, TICK_LOG2, start)
    rep = analyse(log, traj, spu, ["x", "y", "z", "r"], np.full(4, 1e9), np.full(4, 1e9),
                  latency_cycles=STEP_LATENCY)
    errs = [a.waypoint_errors for a in rep.axes]
    assert rep.max_waypoint_error == 0, f"waypoint step errors per axis {errs}"
    assert rep.max_abs_error_steps < 1.0, (
        f"|executed - float| reaches {rep.max_abs_error_steps:.3f} steps")
