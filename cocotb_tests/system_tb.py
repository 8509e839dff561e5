"""System testbench: the ARM-side code against the whole MotionCore RTL in a simulated cell.

The host side is the project's own code unchanged (teach operator, teach store, planner,
playback, DriverCell over MotionDriver over cocotbext-axi); the cell is
:class:`sim.environment.CellEnvironment` (material sensor, limit switches, gripper) and a
:class:`sim.pins.StepMonitor` on every axis. Fabric: :data:`sim.fabric.COSIM`.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import cocotb
import numpy as np
from cocotb.triggers import ClockCycles, RisingEdge
from cocotb.utils import get_sim_time

from sim.analysis import analyse
from sim.cocotb_bus import CocotbAxiLiteBus
from sim.commands import DEFAULT_JOB
from sim.commands.run import STEP_LATENCY_CYCLES
from sim.environment import CellEnvironment, SwitchWindow
from sim.fabric import COSIM
from sim.pins import StepMonitor
from sim.session import run_session
from sw.cell import DriverCell, PointMovePlanner
from sw.driver import MotionDriver
from sw.job import load_job
from sw.playback import axis_configs

JOB = load_job(DEFAULT_JOB)
AXES = len(JOB.axes)
SPU = np.array([a.steps_per_unit for a in JOB.axes])
Z = JOB.axis_names.index("z")
OUT = Path(os.environ.get("PM_SYSTEM_OUT", "build/system"))


class TB:
    def __init__(self, dut: Any, switches: dict[int, SwitchWindow] | None = None) -> None:
        self.dut = dut
        self.bus = CocotbAxiLiteBus(dut, dut.clk, dut.rst)
        self.driver = MotionDriver(self.bus)
        self.env = CellEnvironment(dut, AXES, switches or {})
        self.pins: StepMonitor | None = None

    async def reset(self) -> None:
        dut = self.dut
        dut.rst.value = 1
        dut.estop_n.value = 1
        dut.alarm.value = (1 << AXES) - 1
        for name in ("awvalid", "wvalid", "arvalid", "bready", "rready"):
            getattr(dut, f"s_axil_{name}").value = 0
        self.env.start()
        await ClockCycles(dut.clk, 4)
        dut.rst.value = 0
        await RisingEdge(dut.clk)
        self.pins = StepMonitor(dut, AXES, COSIM.period_ns, origin_ns=get_sim_time("ns"))
        self.pins.start()

    async def configure(self) -> None:
        await self.driver.connect()
        for a, cfg in enumerate(axis_configs(JOB, COSIM.timing(), COSIM.clk_hz)):
            await self.driver.configure_axis(a, cfg)
        await self.driver.configure_inputs(debounce_cycles=4)
        await self.driver.set_enable((1 << AXES) - 1)


@cocotb.test()
async def shortened_paper_job_end_to_end(dut: Any) -> None:
    """Teach the paper's first 3 points by jogging, store, plan, stream, execute: every taught
    point reached on the pins exactly, |executed - float| < 1 step, no fault. (The whole job
    runs on the RTL in ``make demo``.)"""
    tb = TB(dut)
    await tb.reset()
    n = 3
    job = dataclasses.replace(JOB, program=dataclasses.replace(
        JOB.program, waypoints=JOB.program.waypoints[:n],
        kinds=(*JOB.program.kinds[: n - 1], "stop")))
    res = await run_session(tb.bus, job, COSIM, OUT / "short.sqlite", teach=True,
                            poll_s=0.05)
    assert not res.run.faults, res.run.faults
    assert res.teach is not None and res.teach.max_offset_steps <= 50, res.teach.taught
    log = tb.pins.step_log(COSIM.clk_hz, COSIM.tick_log2, res.run.run_tick << COSIM.tick_log2)
    rep = analyse(log, res.plan.result.trajectory, SPU, job.axis_names, job.vmax, job.amax,
                  latency_cycles=STEP_LATENCY_CYCLES)
    errs = {a.name: a.waypoint_errors for a in rep.axes}
    assert rep.max_waypoint_error == 0, f"waypoint errors [steps] {errs}"
    assert rep.max_abs_error_steps < 1.0, f"max |executed - float| {rep.max_abs_error_steps}"
    assert res.run.final_steps == tb.env.positions, (res.run.final_steps, tb.env.positions)
    assert not tb.env.trips


@cocotb.test()
async def work_cycle_with_sensor_and_gripper(dut: Any) -> None:
    """The paper's work cycle: an item arrives (material sensor), z lowers, the gripper closes,
    z lifts, x/y/z/r move to the place point, z lowers, the gripper opens, return."""
    tb = TB(dut)
    await tb.reset()
    await tb.configure()
    pick = np.array([10.0, 15.0, 5.0, 0.0])
    points = {"above_pick": pick + np.array([0, 0, 10, 0]), "pick": pick,
              "above_place": np.array([25.0, 5.0, 15.0, 45.0]),
              "place": np.array([25.0, 5.0, 5.0, 45.0])}
    planner = PointMovePlanner(points, JOB.vmax, JOB.amax, JOB.jmax, SPU, COSIM.tick_hz)
    cell = DriverCell(tb.driver, planner, poll_s=0.005, gripper_settle_s=0.02, z_axis=Z)
    cocotb.start_soon(tb.env.item_arrives(after_s=0.05))
    await cell.move_to("above_pick")
    t_wait = get_sim_time("sec")
    await cell.wait_material()
    assert get_sim_time("sec") >= t_wait, "material seen before it arrived"
    for step in ("pick", "close", "above_pick", "above_place", "place", "open", "above_pick"):
        if step == "close":
            await cell.set_gripper(True)
        elif step == "open":
            await cell.set_gripper(False)
        else:
            await cell.move_to(step)
            want = [round(float(x)) for x in points[step] * SPU]
            got = await tb.driver.positions()
            assert got == want == tb.env.positions, (step, got, want, tb.env.positions)
    levels = [lvl for _, lvl in tb.env.gripper_log]
    assert levels == [1, 0], f"gripper pin changes {tb.env.gripper_log}"
    assert not await tb.driver.stopping_faults()


@cocotb.test()
async def z_overtravel_trips_its_limit_switch(dut: Any) -> None:
    """Jog z down past its lower limit switch: the fault names z and the min side, no step
    toward the switch after the interlock latency, the operator clears it and jogs away."""
    lo = -400
    tb = TB(dut, {Z: SwitchWindow(lo_steps=lo)})
    await tb.reset()
    await tb.configure()
    await tb.driver.jog(Z, -4000.0, 40_000.0)
    for _ in range(200):
        await tb.bus.sleep(0.01)
        if tb.env.trips:
            break
    assert tb.env.trips and tb.env.trips[0][1:] == (Z, "min"), tb.env.trips
    trip_cycle = round(tb.env.trips[0][0] * COSIM.clk_hz)
    await tb.bus.sleep(0.05)
    faults = await tb.driver.faults()
    cause = await tb.driver.fault_cause()
    assert "limit" in faults, faults
    assert (cause["axis"], cause["side"]) == (Z, 0), cause
    # 2 (synchroniser) + 4 (debounce) cycles to the conditioned input, 1 to the pin
    bound = trip_cycle + 2 + 4 + 2
    late = [c for c, d in zip(tb.pins.traces[Z].rises, tb.pins.traces[Z].dir_at_rise,
                              strict=True) if d < 0 and c > bound]
    assert not late, f"steps toward the switch after cycle {bound}: {late[:5]}"
    stopped = await tb.driver.position(Z)
    assert stopped <= lo, stopped
    await tb.driver.clear_faults()
    await tb.driver.jog(Z, +2000.0, 40_000.0)
    await tb.bus.sleep(0.3)
    await tb.driver.jog_stop(Z)
    await tb.driver.wait_idle(timeout_s=2.0, poll_s=0.01)
    assert await tb.driver.position(Z) > lo, "z did not move away from the switch"
    assert (int(dut.limit_min.value) >> Z) & 1, "switch still open after moving away"
