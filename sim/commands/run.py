"""``packmotion run``: teach the job's points by jogging, store, plan, stream, execute, verify.

On ``--fabric model`` the host drives the bit-exact golden model; on ``icarus`` / ``verilator``
the very same host code drives the generated Verilog through cocotbext-axi's AXI4-Lite master.
The pins' step log is then checked against the plan: the step count at every taught point, and
|executed − float| along the whole trajectory.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.analysis import ExecutionReport, StepLog, analyse
from sim.backends import FABRICS, run_on
from sim.commands import DEFAULT_JOB, CommandError
from sim.fabric import COSIM, FabricConfig
from sw.formats import min_tick_log2
from sw.job import Job, load_job
from sw.plan import PLANNERS
from sw.playback import PlaybackPlan, prepare

__all__ = ["STEP_LATENCY_CYCLES", "add_parser", "execute_job", "run"]

STEP_LATENCY_CYCLES = 1
"""Cycles from a change of the commanded integer position to the step edge on the pin (the
step generator's registered output); the executed position is read this long after each tick."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("run", help="teach, plan, stream and execute a job on a fabric",
                              description=__doc__)
    p.add_argument("job", nargs="?", type=Path, default=DEFAULT_JOB,
                   help="job file (TOML; default: the paper's case)")
    p.add_argument("--fabric", choices=FABRICS, default="model",
                   help="golden model (default), or the RTL on Icarus / Verilator")
    p.add_argument("--method", choices=list(PLANNERS), default="optimal",
                   help="planner for playback (default optimal)")
    p.add_argument("--seed", type=int, default=1, help="planner seed")
    p.add_argument("--no-teach", action="store_true",
                   help="store the job's points directly instead of teaching them by jogging")
    p.add_argument("--clk-hz", type=int, default=COSIM.clk_hz,
                   help=f"co-simulation clock [Hz] (default {COSIM.clk_hz})")
    p.add_argument("--tick-log2", type=int, default=COSIM.tick_log2,
                   help=f"tick = 2**N cycles (default {COSIM.tick_log2})")
    p.add_argument("--fifo-depth", type=int, default=COSIM.fifo_depth,
                   help=f"segment FIFO depth [records] (default {COSIM.fifo_depth})")
    p.add_argument("--poll-s", type=float, default=0.05,
                   help="host polling / refill period [s] (default 0.05)")
    p.add_argument("--out", type=Path, default=Path("build/run"), help="output directory")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    p.set_defaults(func=run)
    return p


def fabric_from(args: argparse.Namespace) -> FabricConfig:
    if not 1_000 <= args.clk_hz <= 200_000_000:
        raise CommandError(f"--clk-hz must be in 1000..200000000 Hz, not {args.clk_hz}")
    lo = min_tick_log2(4)
    if not lo <= args.tick_log2 <= 16:
        raise CommandError(f"--tick-log2 must be in {lo}..16, not {args.tick_log2}")
    depth = args.fifo_depth
    if depth < 2 or depth > 4096 or depth & (depth - 1):
        raise CommandError(f"--fifo-depth must be a power of two in 2..4096, not {depth}")
    if not 0 < args.poll_s <= 10:
        raise CommandError(f"--poll-s must be in (0, 10] s, not {args.poll_s}")
    return replace(COSIM, clk_hz=args.clk_hz, tick_log2=args.tick_log2, fifo_depth=depth)


def execute_job(job: Job, fabric_name: str, fabric: FabricConfig, out: Path, *, teach: bool,
                method: str, seed: int, poll_s: float
                ) -> tuple[dict[str, Any], PlaybackPlan, ExecutionReport, StepLog]:
    """Run on the fabric, re-derive the (deterministic) plan from the taught points, analyse.

    Returns the summary (also written to ``out/summary.json``), the plan, the analysis and the
    pins' step log."""
    estimate = prepare(job, np.rint(job.program.waypoints * np.array(
        [a.steps_per_unit for a in job.axes])).astype(np.int64), fabric.tick_hz)
    expected_s = estimate.result.total_s * (2.2 if teach else 1.4)
    summary, log, wall = run_on(fabric_name, job, fabric, out, teach=teach, method=method,
                                seed=seed, poll_s=poll_s, expected_s=expected_s)
    plan = prepare(job, np.array(summary["taught_steps"]), fabric.tick_hz, method=method,
                   seed=seed)
    rep = analyse(log, plan.result.trajectory, plan.steps_per_unit, job.axis_names, job.vmax,
                  job.amax, latency_cycles=STEP_LATENCY_CYCLES)
    summary.update({
        "job": job.name, "fabric": fabric_name, "fabric_config": fabric.to_json(),
        "method": method, "wall_s": round(wall, 3),
        "axes": [{
            "name": a.name,
            "expected_steps_at_waypoints": a.expected_at_waypoints,
            "observed_steps_at_waypoints": a.observed_at_waypoints,
            "max_abs_error_steps": round(a.max_abs_error_steps, 4),
            "steps_emitted": a.steps_emitted,
            "peak_velocity_ratio": round(a.peak_velocity_ratio, 4),
            "peak_accel_ratio": round(a.peak_accel_ratio, 4),
            "velocity_quantisation_ratio": round(a.quantisation_v, 4),
            "accel_quantisation_ratio": round(a.quantisation_a, 4),
        } for a in rep.axes],
        "max_waypoint_error_steps": rep.max_waypoint_error,
        "max_abs_error_steps": round(rep.max_abs_error_steps, 4),
        "velocity_window_s": rep.window_s,
    })
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary, plan, rep, log


def print_table(summary: dict[str, Any]) -> None:
    print(f"{summary['job']} on {summary['fabric']}: planned {summary['plan_total_s']:.4f} s "
          f"({summary['records']} records), {summary['simulated_cycles']} cycles simulated in "
          f"{summary['wall_s']:.1f} s wall")
    print(f"{'axis':<5} {'waypoints ok':>12} {'max|err| steps':>15} {'v/vmax':>7} {'a/amax':>7}"
          f" {'steps':>8}")
    for a in summary["axes"]:
        ok = sum(o == e for o, e in zip(a["observed_steps_at_waypoints"],
                                        a["expected_steps_at_waypoints"], strict=True))
        n = len(a["expected_steps_at_waypoints"])
        print(f"{a['name']:<5} {f'{ok}/{n}':>12} {a['max_abs_error_steps']:>15.3f} "
              f"{a['peak_velocity_ratio']:>7.3f} {a['peak_accel_ratio']:>7.3f} "
              f"{a['steps_emitted']:>8}")
    faults = ", ".join(summary["faults"]) or "none"
    warnings = ", ".join(summary["warnings"]) or "none"
    print(f"faults: {faults}; warnings: {warnings}; waypoint error "
          f"{summary['max_waypoint_error_steps']} steps; "
          f"max |executed - float| {summary['max_abs_error_steps']:.3f} steps")


def verdict(summary: dict[str, Any]) -> int:
    """0 if every waypoint was hit exactly, |err| < 1 step and no fault; else 1."""
    good = (summary["max_waypoint_error_steps"] == 0 and summary["max_abs_error_steps"] < 1.0
            and not summary["faults"])
    return 0 if good else 1


def run(args: argparse.Namespace) -> int:
    job = load_job(args.job)
    fabric = fabric_from(args)
    summary, _, _, _ = execute_job(job, args.fabric, fabric, args.out, teach=not args.no_teach,
                                method=args.method, seed=args.seed, poll_s=args.poll_s)
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        print()
    else:
        print_table(summary)
    return verdict(summary)
