"""One pallet layer co-simulated on the golden model: every box's cycle planned, streamed,
executed and checked on the position counters, with the gripper driven between moves."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass, field

import numpy as np

from sim.fabric import FabricConfig
from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sw.driver import MotionDriver
from sw.job import Job
from sw.pallet import PalletPattern
from sw.pallet_job import cycle_moves
from sw.playback import approach, axis_configs, execute, prepare

__all__ = ["LayerRun", "cosimulate_layer"]


@dataclass
class LayerRun:
    boxes: int
    method: str
    cycle_s: list[float] = field(default_factory=list)  # planned motion + gripper, per box
    moves: int = 0
    moves_exact: int = 0  # moves whose every axis ended exactly on its target step
    faults: list[str] = field(default_factory=list)
    simulated_s: float = 0.0
    wall_s: float = 0.0

    @property
    def boxes_per_hour(self) -> float:
        return 3600.0 * len(self.cycle_s) / sum(self.cycle_s) if self.cycle_s else 0.0


async def _layer(bus: ModelBus, job: Job, fabric: FabricConfig, pattern: PalletPattern,
                 layer: int, method: str, gripper_s: float) -> LayerRun:
    driver = MotionDriver(bus)
    info = await driver.connect()
    configs = axis_configs(job, fabric.timing(), fabric.clk_hz)
    spu = np.array([a.steps_per_unit for a in job.axes])
    per_layer = pattern.rows * pattern.columns
    boxes = range(layer * per_layer, (layer + 1) * per_layer)
    run = LayerRun(boxes=per_layer, method=method)
    for box in boxes:
        cycle = 2 * gripper_s
        for k, (q, kinds) in enumerate(cycle_moves(pattern, box)):
            steps = np.rint(q * spu).astype(np.int64)
            plan = prepare(job, steps, info.tick_hz, method=method, kinds=kinds)
            move = approach(job, await driver.positions(), plan)
            if move is not None:  # only before the very first move (from power-on)
                await execute(driver, move, configs)
            res = await execute(driver, plan, configs)
            run.moves += 1
            run.moves_exact += int(res.final_steps == [int(x) for x in steps[-1]])
            run.faults += list(res.faults)
            cycle += plan.result.total_s
            if k == 0:  # at the pick point: close the gripper; at the place point: open it
                await driver.set_gripper(True)
                await bus.sleep(gripper_s)
            elif k == 1:
                await driver.set_gripper(False)
                await bus.sleep(gripper_s)
        run.cycle_s.append(cycle)
    run.simulated_s = bus.time_s
    return run


def cosimulate_layer(job: Job, fabric: FabricConfig, pattern: PalletPattern, *, layer: int = 0,
                     method: str = "optimal", gripper_s: float = 0.2) -> LayerRun:
    """Run layer ``layer`` of ``pattern`` on a fresh golden model of ``fabric``."""
    t0 = time.perf_counter()
    bus = ModelBus(CoreModel(**fabric.core_params(), axes=len(job.axes)))
    run = asyncio.run(_layer(bus, job, fabric, pattern, layer, method, gripper_s))
    run.wall_s = time.perf_counter() - t0
    return run
