"""``packmotion paper``: the paper's Table 3 times evaluated under a trajectory model.

For each row (axis, method): the sum of the row against the total the paper states, the
per-axis ratios to the limits when that axis runs those segment times alone (as the paper
plans), whether that is feasible, the worst average segment speed |Δq_i| / h_i against vmax
(which no trajectory through the points can beat), and the proven lower bound.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sim.commands import DEFAULT_JOB, CommandError
from sw.bounds import lower_bound
from sw.check import check_trajectory
from sw.job import Job, load_job
from sw.spline import MODELS, build_trajectory

__all__ = ["add_parser", "evaluate_paper", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``paper``."""
    p = subparsers.add_parser("paper", help="evaluate the paper's Table 3 times under the model",
                              description=__doc__)
    p.add_argument("job", nargs="?", type=Path, default=DEFAULT_JOB,
                   help="job file with a [paper] section (default: the paper's case)")
    p.add_argument("--model", choices=list(MODELS), help="trajectory model (default: the job's)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=run)
    return p


def evaluate_paper(job: Job, model: str) -> list[dict]:
    """One dict per paper row: sums, ratios, feasibility, average speeds, bound."""
    names = job.axis_names
    rows = []
    for row in job.paper:
        a = names.index(row.axis)
        q = job.program.waypoints[:, [a]]
        h = np.array(row.segment_s)
        lim = (job.vmax[[a]], job.amax[[a]], job.jmax[[a]])
        rep = check_trajectory(build_trajectory(q, h, model), q, *lim)
        avg = np.abs(np.diff(q[:, 0])) / h
        worst = int(np.argmax(avg))
        bound = float(lower_bound(q, *lim, job.program.kinds)["best"][0])
        rows.append({
            "axis": row.axis, "method": row.method,
            "segment_s": list(row.segment_s),
            "row_sum_s": float(h.sum()), "stated_total_s": row.stated_total_s,
            "sum_matches_stated": bool(abs(h.sum() - row.stated_total_s) < 5e-4),
            "max_ratio": {"v": float(rep.ratios[0, 0]), "a": float(rep.ratios[0, 1]),
                          "j": float(rep.ratios[0, 2])},
            "feasible": rep.feasible,
            "worst_avg_speed": float(avg[worst]), "worst_avg_segment": worst + 1,
            "vmax": float(job.vmax[a]),
            "lower_bound_s": bound,
            "stated_below_bound": bool(row.stated_total_s < bound),
        })
    return rows


def run(args: argparse.Namespace) -> int:
    """Print the table (or JSON); exit status 0."""
    job = load_job(args.job)
    if not job.paper:
        raise CommandError(f"{job.source}: the job has no [paper] section to evaluate")
    model = args.model or job.planner.model
    rows = evaluate_paper(job, model)
    if args.json:
        print(json.dumps({"job": job.source, "model": model, "rows": rows}))
        return 0
    print(f"paper's Table 3 under the {model} model ({job.source}), each axis alone")
    print(f"{'axis':<4} {'m':>1} {'row sum':>8} {'stated':>8} {'ok':>3} {'v':>7} {'a':>7} "
          f"{'j':>7} {'feas':>4} {'worst avg speed':>20} {'bound':>8}")
    for r in rows:
        m = r["max_ratio"]
        speed = f"{r['worst_avg_speed']:.1f}/{r['vmax']:.0f} (seg {r['worst_avg_segment']})"
        print(f"{r['axis']:<4} {r['method']:>1} {r['row_sum_s']:8.4f} {r['stated_total_s']:8.4f} "
              f"{'yes' if r['sum_matches_stated'] else 'NO':>3} {m['v']:7.3f} {m['a']:7.3f} "
              f"{m['j']:7.3f} {'yes' if r['feasible'] else 'NO':>4} {speed:>20} "
              f"{r['lower_bound_s']:8.4f}")
    return 0
