"""``packmotion plan``: minimum-time segment durations for a job, checked exactly, with bounds."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from sim.commands import DEFAULT_JOB, CommandError
from sw.job import MODES, load_job
from sw.plan import PLANNERS
from sw.plan.run import plan_job
from sw.spline import MODELS

__all__ = ["COMPARED", "add_parser", "run"]

COMPARED = ("optimal", "jerk-optimal")
"""The two methods ``--compare-jerk-optimal`` plans and plots side by side: best spline, best
jerk-limited trajectory."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, not {text!r}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, not {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, not {text!r}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer ≥ 0, not {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer ≥ 0, not {text!r}")
    return value


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``plan``."""
    p = subparsers.add_parser("plan", help="plan minimum-time segment durations for a job",
                              description=__doc__)
    p.add_argument("job", nargs="?", type=Path, default=DEFAULT_JOB,
                   help="job file (TOML; default: the paper's case)")
    p.add_argument("--method", choices=list(PLANNERS), help="planner (default: the job's)")
    p.add_argument("--mode", choices=list(MODES), help="sync or per-axis (default: the job's)")
    p.add_argument("--model", choices=list(MODELS), help="trajectory model (default: the job's)")
    p.add_argument("--seed", type=_seed, help="random seed (default: the job's)")
    p.add_argument("--budget", type=_positive_int, help="fitness evaluations (default: the job's)")
    p.add_argument("--tick-hz", type=_positive_float, metavar="HZ",
                   help="round every segment up to whole ticks of this rate, still feasible")
    p.add_argument("--out", type=Path, help="write PNG plots into this directory")
    p.add_argument("--compare-jerk-optimal", action="store_true",
                   help="also plan the other of spline 'optimal' / 'jerk-optimal' (same mode and "
                        "seed), print both and, with --out, plot them side by side "
                        "(compare_<mode>[_<axis>].png)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Plan, print a table (or JSON), optionally plot; exit status 0."""
    job = load_job(args.job)
    opts = job.planner
    method = args.method or opts.method
    mode = args.mode or opts.mode
    model = args.model or opts.model
    if method == "jerk-optimal" and model != "bspline":
        raise CommandError("--model does not apply to jerk-optimal (it builds its own pieces)")
    compare = args.compare_jerk_optimal
    if compare and method not in COMPARED:
        raise CommandError(f"--compare-jerk-optimal compares {' and '.join(COMPARED)}; "
                           f"--method must be one of them, not {method!r}")
    if compare and model != "bspline":
        raise CommandError(f"--compare-jerk-optimal needs the bspline model, not {model!r}")
    progress = not args.json or sys.stderr.isatty()
    results = plan_job(job, method, mode, seed=args.seed, budget=args.budget, model=model,
                       show_progress=progress, tick_hz=args.tick_hz)
    others = []
    if compare:
        other = COMPARED[1 - COMPARED.index(method)]
        others = plan_job(job, other, mode, seed=args.seed, budget=args.budget, model=model,
                          show_progress=progress, tick_hz=args.tick_hz)
    if args.out is not None:
        lim = np.stack([job.vmax, job.amax, job.jmax], axis=-1)
        from sim.report_plan import write_comparison, write_plan_report

        units = [a.unit for a in job.axes]
        write_plan_report(results, job.program.waypoints, lim, job.axis_names, units, args.out)
        if compare:
            spline, jerk = (results, others) if method == "optimal" else (others, results)
            write_comparison(spline, jerk, job.program.waypoints, lim, job.axis_names, units,
                             args.out)
    if args.json:
        doc = {
            "job": job.source, "method": method, "mode": mode, "model": model,
            "tick_hz": args.tick_hz,
            "results": [r.to_json() for r in results],
        }
        if compare:
            doc["compare"] = {"method": others[0].method if others else None,
                              "results": [r.to_json() for r in others]}
        print(json.dumps(doc))
        return 0
    print(f"job {job.name} ({job.source}): method {method}, mode {mode}, model {model}")
    _table(results)
    if compare:
        print(f"compared with: method {others[0].method if others else '-'}")
        _table(others)
    if args.out is not None:
        print(f"plots written to {args.out}")
    return 0


def _table(results: list) -> None:
    """The plan table: one line per result, then its segments and every lower bound."""
    print(f"{'axes':<10} {'total_s':>10} {'bound_s':>9} {'feasible':>8} {'C2':>3} {'v':>7} "
          f"{'a':>7} {'j':>7} {'evals':>7} {'wall_s':>7}")
    for r in results:
        m = r.max_ratio
        print(f"{','.join(r.axes):<10} {r.total_s:10.4f} {r.lower_bound_s:9.4f} "
              f"{'yes' if r.feasible else 'NO':>8} {'yes' if r.continuous else 'NO':>3} "
              f"{m['v']:7.4f} {m['a']:7.4f} {m['j']:7.4f} "
              f"{r.evaluations:7d} {r.wall_s:7.3f}")
        print(f"{'':<10} segments [s]: " + " ".join(f"{h:.4f}" for h in r.segment_s))
        print(f"{'':<10} bounds [s]: " + "  ".join(f"{k} {v:.4f}" for k, v in r.bounds_s.items()))
