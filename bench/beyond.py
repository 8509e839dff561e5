"""Beyond the spline (issue 6): the paper's stated times, spline ``optimal``, ``jerk-optimal``
and every lower bound, on the paper's case, per axis and synchronised.

Cases: ``x``, ``y``, ``z`` (each joint alone, as the paper plans them), ``sync`` (joints 1–3 on
one time base: the issue's numbers) and ``sync+r`` (the seed job's four axes, as ``packmotion
plan`` runs it). Per case: the paper's stated method-3 total (``sim/jobs/seed.toml`` via
:mod:`sw.job`; the paper has no synchronised result), spline ``optimal``, ``jerk-optimal``
(seed 1), the bounds of :func:`sw.bounds.lower_bound` (distance, reversal, stop, jerk), the
feasibility by the exact checker, and each planner's wall time.

Each case runs in its own subprocess (``python -m bench.beyond --worker CASE``) with a timeout,
so a crash inside ruckig is reported in the table instead of ending the benchmark. Writes
``build/bench/beyond.json``; run alone with ``python -m bench beyond``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench import OUT_DIR, write_json
from sim.commands import DEFAULT_JOB

__all__ = ["CASES", "markdown_table", "run", "run_case"]

CASES = ("x", "y", "z", "sync", "sync+r")
"""Per-axis cases are single job axes; ``sync`` is x, y, z together; ``sync+r`` all four."""
METHODS = ("optimal", "jerk-optimal")
BOUNDS = ("distance", "reversal", "stop", "jerk")
CASE_TIMEOUT_S = 300
_REPO = Path(__file__).resolve().parent.parent


def _case_axes(case: str, names: list[str]) -> list[str]:
    if case == "sync":
        return ["x", "y", "z"]
    if case == "sync+r":
        return list(names)
    if case in names:
        return [case]
    raise ValueError(f"Case must be one of {', '.join(CASES)}, not {case!r}")


def run_case(case: str, seed: int = 1) -> dict[str, Any]:
    """Plan one case with both methods in this process; a JSON-ready row.

    The result rows carry ``total_s``, ``feasible``, ``wall_s``, ``evaluations`` per method,
    the bounds [s] (max over the case's axes; the same for both methods here, since the seed
    job has no interior stop) and the paper's stated method-3 total for a single axis.
    """
    from sw.job import load_job
    from sw.plan.problem import PlanProblem
    from sw.plan.run import plan_problem

    job = load_job(DEFAULT_JOB)
    names = list(job.axis_names)
    axes = _case_axes(case, names)
    cols = [names.index(a) for a in axes]
    problem_args = (job.program.waypoints[:, cols], job.vmax[cols], job.amax[cols],
                    job.jmax[cols], job.planner.model, job.planner.budget, axes)
    row: dict[str, Any] = {"case": case, "axes": axes}
    stated = {p.axis: p.stated_total_s for p in job.paper if p.method == 3}
    row["paper_method3_stated_s"] = stated.get(axes[0]) if len(axes) == 1 else None
    for method in METHODS:
        problem = PlanProblem(*problem_args)
        mode = "sync" if len(axes) > 1 else "per-axis"
        t0 = time.perf_counter()
        res = plan_problem(problem, method, seed=seed, budget=job.planner.budget, mode=mode,
                           kinds=job.program.kinds, show_progress=False)
        row[method] = {
            "total_s": res.total_s, "feasible": bool(res.feasible),
            "max_ratio": max(res.max_ratio.values()), "evaluations": int(res.evaluations),
            "wall_s": time.perf_counter() - t0,
        }
        row["bounds_s"] = dict(res.bounds_s)
        row["lower_bound_s"] = res.lower_bound_s
    return row


def _run_isolated(case: str, seed: int) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, "-m", "bench.beyond", "--worker", case, "--seed", str(seed)],
        capture_output=True, text=True, timeout=CASE_TIMEOUT_S, cwd=_REPO,
    )
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"exit status {proc.returncode}: {tail}")
    return json.loads(proc.stdout)


def run(out_dir: Path = OUT_DIR, cases: tuple[str, ...] = CASES, seed: int = 1,
        isolated: bool = True) -> dict[str, Any]:
    """Run the comparison, print the Markdown table, write ``beyond.json``; returns the data."""
    rows: list[dict[str, Any]] = []
    failed: dict[str, str] = {}
    t0 = time.perf_counter()
    for case in cases:
        try:
            rows.append(_run_isolated(case, seed) if isolated else run_case(case, seed))
        except Exception as exc:  # one broken case is reported, the others still run
            failed[case] = f"{type(exc).__name__}: {exc}"
    data = {"job": str(DEFAULT_JOB), "seed": seed, "rows": rows, "failed": failed,
            "wall_s": time.perf_counter() - t0}
    path = write_json("beyond", data, out_dir)
    print(markdown_table(data))
    for case, why in failed.items():
        print(f"  {case}: FAILED ({why})")
    print(f"wrote {path}")
    if failed:
        raise RuntimeError(f"cases failed: {', '.join(failed)}")
    return data


def markdown_table(data: dict[str, Any]) -> str:
    """The comparison as a Markdown table (for the README)."""
    head = ["case", "paper m3 stated", "spline optimal", "jerk-optimal", "jerk/spline",
            *(f"{b} bound" for b in BOUNDS), "jerk-opt − bound", "feasible",
            "wall opt / jerk"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for r in data["rows"]:
        o, j = r["optimal"], r["jerk-optimal"]
        stated = r["paper_method3_stated_s"]
        cells = [
            r["case"] if len(r["axes"]) == 1 else f"{r['case']} ({','.join(r['axes'])})",
            "–" if stated is None else f"{stated:.4f}",
            f"{o['total_s']:.4f}", f"**{j['total_s']:.4f}**",
            f"{j['total_s'] / o['total_s']:.3f}",
            *(f"{r['bounds_s'][b]:.4f}" for b in BOUNDS),
            f"{j['total_s'] - r['lower_bound_s']:.6f}",
            f"{'yes' if o['feasible'] else 'NO'} / {'yes' if j['feasible'] else 'NO'}",
            f"{o['wall_s']:.2f} / {j['wall_s']:.2f} s",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Totals in s; seed " + str(data["seed"]) + ". Paper m3 stated: the paper's "
                 "method-3 total (Table 3), below the bounds, so infeasible. The jerk bound is "
                 "the tightest (sw/bounds.py); no result may fall below any bound.")
    return "\n".join(lines)


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.beyond", description=__doc__)
    parser.add_argument("--worker", choices=CASES, help="plan one case, print its row as JSON")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    if args.worker:
        row = run_case(args.worker, args.seed)
        print(json.dumps(row, default=lambda x: x.item() if isinstance(x, np.generic) else x))
        return 0
    run(seed=args.seed)
    return 0


if __name__ == "__main__":
    sys.exit(_main())
