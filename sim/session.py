"""One job, end to end, on any fabric: teach by jogging → store → plan → stream → execute.

The same coroutine runs on the golden model (``sim.model.bus.ModelBus``) and, inside a cocotb
test, on the RTL (``sim.cocotb_bus.CocotbAxiLiteBus``); only the bus differs. Its result is
plain data (JSON-able summary plus the plan), analysed afterwards against the step log the
backend recorded.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.fabric import FabricConfig
from sw.bus import RegisterBus
from sw.driver import CoreInfo, MotionDriver
from sw.job import Job
from sw.playback import PlaybackPlan, PlaybackRun, approach, axis_configs, execute, prepare
from sw.teach.operator import JogProfile, TeachReport, teach_points
from sw.teach.store import TeachPoint, TeachStore

__all__ = ["SessionResult", "run_session"]


@dataclass
class SessionResult:
    info: CoreInfo
    teach: TeachReport | None
    plan: PlaybackPlan
    run: PlaybackRun
    store_path: str
    timings_s: dict[str, float] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {
            "core": {"axes": self.info.axes, "clk_hz": self.info.clk_hz,
                     "tick_log2": self.info.tick_log2,
                     "fifo_depth_records": self.info.fifo_depth_records},
            "taught_steps": self.plan.expected_steps.tolist(),
            "teach_max_offset_steps": None if self.teach is None else self.teach.max_offset_steps,
            "plan_total_s": self.plan.result.total_s,
            "plan_segment_s": list(map(float, self.plan.result.segment_s)),
            "records": len(self.plan.records),
            "final_steps": self.run.final_steps,
            "faults": list(self.run.faults),
            "warnings": list(self.run.warnings),
            "run_tick": self.run.run_tick,
            "fifo_min_level_records": self.run.min_fifo_level,
            "store": self.store_path,
            "host_phase_wall_s": self.timings_s,
        }


async def run_session(
    bus: RegisterBus,
    job: Job,
    fabric: FabricConfig,
    store_path: Path,
    *,
    teach: bool = True,
    method: str = "optimal",
    seed: int = 1,
    poll_s: float = 0.05,
    log: Callable[[str], None] = lambda s: None,
) -> SessionResult:
    """Teach (or take the job's points), store, plan synchronised, execute, read back."""
    driver = MotionDriver(bus)
    info = await driver.connect()
    spu = [float(a.steps_per_unit) for a in job.axes]
    targets = np.rint(job.program.waypoints * np.array(spu)).astype(np.int64)
    configs = axis_configs(job, fabric.timing(), fabric.clk_hz)
    for a, cfg in enumerate(configs):
        await driver.configure_axis(a, cfg)
    await driver.set_enable((1 << len(configs)) - 1)
    store_path.parent.mkdir(parents=True, exist_ok=True)
    if store_path.exists():
        store_path.unlink()
    store = TeachStore(store_path)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    report = None
    try:
        if teach:
            # Jog at the axis limit, or at what the step timing can emit if that is lower.
            cap = 0.8 * fabric.max_step_rate_hz
            profile = JogProfile(
                fast_steps_s=tuple(min(a.max_velocity * abs(a.steps_per_unit), cap)
                                   for a in job.axes),
                accel_steps_s2=tuple(a.max_acceleration * abs(a.steps_per_unit)
                                     for a in job.axes),
                poll_s=poll_s / 5,
            )
            report = await teach_points(
                driver, store, job.name, targets, job.program.kinds, job.axis_names, spu,
                profile, on_point=lambda i, p: log(f"taught P{i + 1} at {p} steps"))
        else:
            store.create_program(job.name, job.axis_names, spu, [
                TeachPoint.from_steps([int(x) for x in row], spu, k, f"P{i + 1}")
                for i, (row, k) in enumerate(zip(targets, job.program.kinds, strict=True))])
        timings["teach"] = time.perf_counter() - t0
        stored = store.load(job.name)  # checksums verified on read
        points = np.array([p.steps for p in stored.points], dtype=np.int64)
    finally:
        store.close()
    t1 = time.perf_counter()
    plan = prepare(job, points, info.tick_hz, method=method, seed=seed)
    timings["plan"] = time.perf_counter() - t1
    log(f"planned {method}: {plan.result.total_s:.4f} s, {len(plan.records)} records")
    t2 = time.perf_counter()
    move = approach(job, await driver.positions(), plan)
    if move is not None:
        log(f"approach to P1: {move.result.total_s:.3f} s")
        await execute(driver, move, configs, poll_s=poll_s)
    timings["approach"] = time.perf_counter() - t2
    t3 = time.perf_counter()
    run = await execute(driver, plan, configs, poll_s=poll_s)
    timings["execute"] = time.perf_counter() - t3
    return SessionResult(info, report, plan, run, str(store_path), timings)
