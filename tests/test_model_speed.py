"""Speed of the golden model on the paper's job (teaching included), and the exactness of the
ramp batching that buys it (:mod:`sim.model.datapath_quiet`).

The job test runs it as ``packmotion run --fabric model`` does and requires every waypoint hit
on every axis (its speed is measured by ``python -m bench core``, not asserted here: speed
targets live in benchmarks). The batching tests drive jogs and stops whose ramps,
timing waits and stop reactions cross many batch boundaries, once with batching and once with
the chunk-per-visited-cycle reference (``CoreModel.batch_quiet = False``, the path the cocotb
tests check edge for edge against the RTL), and require the same pins, faults and registers.
"""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

import pytest

from sim.commands.run import execute_job
from sim.fabric import COSIM
from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sw.driver import MotionDriver
from sw.job import load_job
from tests.model_session import AXES, CLK_HZ, FAST, TICK_LOG2

SEED_JOB = Path(__file__).resolve().parent.parent / "sim" / "jobs" / "seed.toml"


def test_paper_job_with_teaching_on_the_model(tmp_path: Path) -> None:
    """Teach 8 points by jogging, plan, stream and play back on the model: every axis reaches
    all 8 waypoints exactly on the pins."""
    job = load_job(SEED_JOB)
    summary, _plan, _rep, _log = execute_job(job, "model", COSIM, tmp_path, teach=True,
                                             method="optimal", seed=1, poll_s=0.05)
    for a in summary["axes"]:
        exp, obs = a["expected_steps_at_waypoints"], a["observed_steps_at_waypoints"]
        hit = sum(o == e for o, e in zip(obs, exp, strict=True))
        assert len(exp) == 8 and hit == 8, (
            f"axis {a['name']}: {hit}/{len(exp)} waypoints, expected {exp}, observed {obs}")
    assert summary["faults"] == [], summary["faults"]
    offset = summary["teach_max_offset_steps"]
    assert offset is not None and offset <= 50, f"taught points {offset} steps off target"


def _jog_scenario(batch: bool, stop_on_wait: bool) -> tuple[CoreModel, dict]:
    """Jogs on three axes (one reversing), a step timing made too slow mid-jog (timing
    waits), optionally stop-enabled, then a controlled stop; all register reads logged."""
    core = CoreModel(CLK_HZ, TICK_LOG2, AXES, 16)
    core.batch_quiet = batch
    bus = ModelBus(core, log=True)
    drv = MotionDriver(bus)
    out: dict = {}

    async def main() -> None:
        await drv.connect()
        fast = dataclasses.replace(FAST, max_rate_steps_s=CLK_HZ / 2)
        for a in range(AXES):
            await drv.configure_axis(a, fast)
        await drv.set_enable(0xF)
        if stop_on_wait:  # the reset value leaves timing_wait a warning
            await drv.write("FAULT_STOP_ENABLE", estop=1, limit=1, alarm=1, watchdog=1,
                            wiring=1, underrun=1, overflow=1, bad_value=1, timing_wait=1)
        await drv.jog(0, 30_000.0, 4e5)
        await drv.jog(1, -12_000.0, 2e5)
        await drv.jog(2, 8_000.0, 1e5, 3e6)  # S-curve
        samples = []
        for i in range(40):
            await bus.sleep(0.0013)
            samples.append(await drv.positions())
            if i == 10:
                await drv.jog(1, 15_000.0, 2e5)  # reverse through zero: dir setup/hold
            if i == 20:
                # 30 + 30 cycles per step at 1 MHz: slower than axis 0's 30 k steps/s
                await drv.write("AXIS0_STEP_LEN", cycles=30)
                await drv.write("AXIS0_STEP_SPACE", cycles=30)
            if i in (24, 27) and not stop_on_wait:
                # clear the sticky warning so the next wait must end a chunk again
                await drv.clear_faults(["timing_wait"])
            if i == 30:
                await drv.jog_stop(2)
        await drv.stop()
        await drv.wait_idle(1.0, kick=False)
        out["faults"] = await drv.faults()
        out["positions"] = await drv.positions()
        out["samples"] = samples

    asyncio.run(main())
    out["log"] = bus.log
    return core, out


@pytest.mark.parametrize("stop_on_wait", [False, True])
def test_ramp_batching_changes_no_edge(stop_on_wait: bool) -> None:
    ref_core, ref = _jog_scenario(False, stop_on_wait)
    core, got = _jog_scenario(True, stop_on_wait)
    assert "timing_wait" in ref["faults"], f"scenario raised no timing wait: {ref['faults']}"
    for a in range(AXES):
        want, have = ref_core.step_edges(a), core.step_edges(a)
        first = next((i for i, (x, y) in enumerate(zip(have, want, strict=False)) if x != y),
                     None)
        assert have == want, (
            f"axis {a}: {len(have)} step edges batched vs {len(want)} reference; first "
            f"difference at index {first}")
        assert core.dir_edges(a) == ref_core.dir_edges(a), f"axis {a} dir edges differ"
    assert len(ref_core.step_edges(0)) > 100, "axis 0 barely moved"
    assert got["faults"] == ref["faults"], (got["faults"], ref["faults"])
    assert got["positions"] == ref["positions"], (got["positions"], ref["positions"])
    assert got["samples"] == ref["samples"]
    assert got["log"] == ref["log"], "register reads differ"
    assert core.enable_changes == ref_core.enable_changes
    assert core.irq_changes == ref_core.irq_changes
    assert core.chunks < ref_core.chunks / 3, (
        f"batching left {core.chunks} chunks of the reference's {ref_core.chunks}")
