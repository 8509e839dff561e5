"""``packmotion demo``: the paper's case end to end, with a report.

1. ``packmotion run`` on the RTL (Icarus by default): teach the 8 points by jogging, store them,
   plan the synchronised optimum, stream it over AXI4-Lite, execute, check the pins.
2. The planners against the paper's Table 3 (synchronised and per axis).
3. One pallet layer, every box cycle executed on the golden model.
4. A waveform (FST) of a short move on the RTL.
Writes ``report.md``, a self-contained ``report.html``, PNG plots, ``waves.fst`` and
``summary.json`` into ``--out`` and prints a short table.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np

from sim.backends import FABRICS
from sim.commands import DEFAULT_JOB
from sim.commands.paper import evaluate_paper
from sim.commands.run import execute_job, fabric_from, print_table, verdict
from sim.fabric import COSIM
from sim.pallet_cosim import cosimulate_layer
from sim.report_run import plot_comparison, plot_execution, write_report
from sw.job import load_job
from sw.pallet_job import pallet_for_job
from sw.plan.run import plan_job

__all__ = ["add_parser", "run"]

SYNC_METHODS = ("baseline", "ga", "paper-ga", "ga+", "optimal", "jerk-optimal")
AXIS_METHODS = ("optimal", "jerk-optimal")


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("demo", help="the paper's case end to end, with a report",
                              description=__doc__)
    p.add_argument("job", nargs="?", type=Path, default=DEFAULT_JOB)
    p.add_argument("--fabric", choices=FABRICS, default="icarus")
    p.add_argument("--method", default="optimal")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--no-teach", action="store_true")
    p.add_argument("--clk-hz", type=int, default=COSIM.clk_hz)
    p.add_argument("--tick-log2", type=int, default=COSIM.tick_log2)
    p.add_argument("--fifo-depth", type=int, default=COSIM.fifo_depth)
    p.add_argument("--poll-s", type=float, default=0.05)
    p.add_argument("--out", type=Path, default=Path("build/demo"))
    p.set_defaults(func=run)
    return p


def _planners(job: Any) -> list[dict[str, Any]]:
    rows = []
    for method in SYNC_METHODS:
        (r,) = plan_job(job, method, "sync", seed=1, show_progress=False)
        rows.append({"case": "sync (all axes)", "label": method, "total_s": r.total_s,
                     "feasible": r.feasible, "wall_s": r.wall_s})
    for method in AXIS_METHODS:
        for r in plan_job(job, method, "per-axis", seed=1, show_progress=False):
            rows.append({"case": f"{r.axes[0]} alone", "label": method, "total_s": r.total_s,
                         "feasible": r.feasible, "wall_s": r.wall_s})
    for p in evaluate_paper(job, job.planner.model):
        rows.append({"case": f"{p['axis']} alone", "label": f"paper method {p['method']}",
                     "total_s": p["stated_total_s"], "feasible": p["feasible"],
                     "wall_s": None})
    return rows


def _waveform(out: Path) -> Path | None:
    """A short 4-axis move on the RTL with WAVES=1 (the full run would be hundreds of MB)."""
    from hdl.top import MotionCore
    from sim.runner import run_cocotb

    old = os.environ.get("WAVES")
    os.environ["WAVES"] = "1"
    try:
        build = run_cocotb("demo_waves", MotionCore(clk_hz=1_000_000, tick_log2=6,
                                                    fifo_depth=32),
                           "cocotb_tests.core_tb", testcase="short_move_reaches_every_waypoint",
                           hdl_clock_ns=1000, sim="icarus",
                           extra_env={"PM_CLK_HZ": "1000000", "PM_TICK_LOG2": "6",
                                      "PM_FIFO_DEPTH": "32"})
    finally:
        if old is None:
            os.environ.pop("WAVES", None)
        else:
            os.environ["WAVES"] = old
    found = sorted(build.glob("*.fst"))
    if not found:
        return None
    dest = out / "waves.fst"
    shutil.copyfile(found[0], dest)
    return dest


def _table(rows: list[dict[str, Any]]) -> str:
    lines = ["| case | planner | total [s] | within limits |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | {r['label']} | {r['total_s']:.4f} | "
                     f"{'yes' if r['feasible'] else 'NO'} |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    job = load_job(args.job)
    fabric = fabric_from(args)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    summary, plan, rep, _ = execute_job(job, args.fabric, fabric, out / "run",
                                     teach=not args.no_teach, method=args.method,
                                     seed=args.seed, poll_s=args.poll_s)
    spu = plan.steps_per_unit
    images = plot_execution(rep, job.axis_names, spu, job.vmax, job.amax,
                            plan.result.trajectory.knot_times, out)
    rows = _planners(job)
    comparison = plot_comparison(rows, out)
    layer = cosimulate_layer(job, fabric, pallet_for_job(job))
    wave = _waveform(out)
    wall = time.perf_counter() - t0
    run_text = "\n".join([
        f"Job `{job.name}` on **{args.fabric}**, co-simulation clock {fabric.clk_hz} Hz, "
        f"tick {fabric.tick_hz:g} Hz, FIFO {fabric.fifo_depth} records. "
        f"Planned {summary['plan_total_s']:.4f} s ({summary['records']} records), "
        f"{summary['simulated_cycles']} cycles simulated, {summary['wall_s']:.1f} s wall.",
        "",
        "| axis | waypoints exact | max abs(executed - float) [steps] | peak v / vmax |"
        " peak a / amax | (estimator quantisation v, a) | steps |",
        "|---|---|---|---|---|---|---|",
        *[f"| {a['name']} | {sum(o == e for o, e in zip(a['observed_steps_at_waypoints'], a['expected_steps_at_waypoints'], strict=True))}"  # noqa: E501
          f"/{len(a['expected_steps_at_waypoints'])} | {a['max_abs_error_steps']:.3f} | "
          f"{a['peak_velocity_ratio']:.3f} | {a['peak_accel_ratio']:.3f} | "
          f"±{a['velocity_quantisation_ratio']:.3f}, ±{a['accel_quantisation_ratio']:.3f} | "
          f"{a['steps_emitted']} |" for a in summary["axes"]],
        "",
        f"Faults: {', '.join(summary['faults']) or 'none'}; warnings: "
        f"{', '.join(summary['warnings']) or 'none'}. Taught points (counter readings after "
        f"jogging) lie within {summary['teach_max_offset_steps']} steps of the job's targets; "
        "the plan goes through the taught points.",
    ])
    pallet_text = (
        f"Layer 0 of the default pattern ({layer.boxes} boxes, {layer.moves} moves) executed on "
        f"the golden model with `{layer.method}`: {layer.moves_exact}/{layer.moves} moves ended "
        f"exactly on their target steps, faults: {', '.join(layer.faults) or 'none'}; "
        f"{layer.boxes_per_hour:.1f} boxes/h ({np.mean(layer.cycle_s):.2f} s per box incl. "
        f"gripper), {layer.simulated_s:.0f} s simulated in {layer.wall_s:.1f} s wall.")
    wave_text = (f"`{wave.name}`: a short 4-axis move on the RTL (1 MHz build), AXI4-Lite "
                 "traffic, step/dir pins. Open with GTKWave." if wave else "not written")
    sections = [
        ("Execution on the RTL", run_text, images),
        ("Planners against the paper's Table 3", _table(rows), [comparison]),
        ("Palletising", pallet_text, []),
        ("Waveform", wave_text, []),
    ]
    write_report(out, "packmotion demo: the paper's case", sections)
    full = {"run": summary, "planners": rows,
            "pallet_layer": {"boxes": layer.boxes, "moves": layer.moves,
                             "moves_exact": layer.moves_exact, "faults": layer.faults,
                             "boxes_per_hour": layer.boxes_per_hour,
                             "cycle_s": layer.cycle_s, "wall_s": layer.wall_s},
            "waveform": str(wave) if wave else None, "demo_wall_s": round(wall, 1)}
    (out / "summary.json").write_text(json.dumps(full, indent=2) + "\n")
    print_table(summary)
    best = {r["label"]: r["total_s"] for r in rows if r["case"] == "sync (all axes)"}
    print("sync totals: " + ", ".join(f"{k} {v:.3f} s" for k, v in best.items()))
    print(pallet_text)
    print(f"report: {out / 'report.html'} ({wall:.0f} s)")
    return verdict(summary) or int(layer.moves_exact != layer.moves)

