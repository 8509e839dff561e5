"""Launch a co-simulated session on the RTL (Icarus or Verilator) and load what it recorded."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hdl.top import MotionCore
from sim.analysis import StepLog
from sim.fabric import FabricConfig
from sim.runner import run_cocotb

__all__ = ["load_step_log", "run_rtl"]


def run_rtl(job_path: Path, fabric: FabricConfig, out: Path, *, sim: str, teach: bool,
            method: str, seed: int, poll_s: float, expected_s: float) -> dict[str, Any]:
    """Build the core at ``fabric``'s parameters, run the session; returns ``session.json``."""
    out.mkdir(parents=True, exist_ok=True)
    spec = {"job": str(Path(job_path).resolve()), "fabric": fabric.to_json(),
            "out": str(out.resolve()), "teach": teach, "method": method, "seed": seed,
            "poll_s": poll_s, "expected_s": expected_s}
    spec_path = out / "run_spec.json"
    spec_path.write_text(json.dumps(spec, indent=2) + "\n")
    core = MotionCore(**fabric.core_params())
    run_cocotb(f"run_{sim}", core, "sim.cosim.run_tb", toplevel="motion_core",
               hdl_clock_ns=fabric.period_ns, sim=sim,
               extra_env={"PM_RUN_SPEC": str(spec_path.resolve())})
    return json.loads((out / "session.json").read_text())


def load_step_log(out: Path, fabric: FabricConfig, axes: int, run_tick: int) -> StepLog:
    """The pins' record of a run; trajectory tick 0 begins the cycle after the load tick."""
    data = np.load(out / "steps.npz")
    return StepLog(
        fabric.clk_hz, fabric.tick_log2, run_tick * (1 << fabric.tick_log2),
        [data[f"rises{a}"] for a in range(axes)], [data[f"dirs{a}"] for a in range(axes)],
        [0] * axes,
    )
