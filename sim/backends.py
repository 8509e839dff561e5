"""Run a session on a named fabric and return its summary and step log, whatever the backend.

``model``: the bit-exact golden model behind ``ModelBus`` (fast, in-process).
``icarus`` / ``verilator``: the generated Verilog under cocotb, the host code driving it through
cocotbext-axi's ``AxiLiteMaster`` (see :mod:`sim.cosim.launch`).
"""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from sim.analysis import StepLog
from sim.fabric import FabricConfig
from sim.session import run_session
from sw.job import Job

__all__ = ["FABRICS", "run_on"]

FABRICS = ("model", "icarus", "verilator")


def _model_step_log(core: Any, fabric: FabricConfig, axes: int, run_tick: int) -> StepLog:
    edges, dirs = [], []
    for a in range(axes):
        e = np.asarray(core.step_edges(a), dtype=np.int64)
        changes = core.dir_edges(a)
        cyc = np.asarray([c for c, _ in changes], dtype=np.int64)
        lvl = np.asarray([v for _, v in changes], dtype=np.int8)
        # the dir level in force at each step edge (0 before any change)
        idx = np.searchsorted(cyc, e, side="right") - 1
        level = np.where(idx >= 0, lvl[np.maximum(idx, 0)] if lvl.size else 0, 0)
        edges.append(e)
        dirs.append(np.where(level == 1, 1, -1).astype(np.int8))
    return StepLog(fabric.clk_hz, fabric.tick_log2, run_tick * (1 << fabric.tick_log2),
                   edges, dirs, [0] * axes)


def run_on(fabric_name: str, job: Job, fabric: FabricConfig, out: Path, *, teach: bool,
           method: str, seed: int, poll_s: float, expected_s: float = 0.0,
           ) -> tuple[dict[str, Any], StepLog, float]:
    """Run the session; returns (summary, step log, wall seconds). ``expected_s`` is the
    simulated time the progress display counts toward."""
    if fabric_name not in FABRICS:
        raise ValueError(f"Fabric must be one of {', '.join(FABRICS)}, not {fabric_name!r}")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    axes = len(job.axes)
    if fabric_name == "model":
        from sim.model.bus import ModelBus
        from sim.model.core import CoreModel

        core = CoreModel(**fabric.core_params(), axes=axes)
        bus = ModelBus(core)
        result = asyncio.run(run_session(bus, job, fabric, out / "teach.sqlite", teach=teach,
                                         method=method, seed=seed, poll_s=poll_s))
        summary = result.summary()
        core.run_until(bus.cycle)
        summary["simulated_cycles"] = bus.cycle
        summary["bus_transactions"] = {"reads": bus.reads, "writes": bus.writes}
        log = _model_step_log(core, fabric, axes, summary["run_tick"])
        (out / "session.json").write_text(json.dumps(summary, indent=2) + "\n")
    else:
        from sim.cosim.launch import load_step_log, run_rtl

        summary = run_rtl(Path(job.source), fabric, out, sim=fabric_name, teach=teach,
                          method=method, seed=seed, poll_s=poll_s, expected_s=expected_s)
        log = load_step_log(out, fabric, axes, summary["run_tick"])
    return summary, log, time.perf_counter() - t0
