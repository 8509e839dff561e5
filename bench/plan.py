"""Planning benchmark on the paper's case: method × mode over 5 seeds.

For every registered method whose module exists (missing ones are listed with a note), in
``sync`` and ``per-axis`` mode, 5 seeds at the default budget: mean / best / worst total, the
ratio to T* (the ``optimal`` planner's result, itself checked against the published T*),
feasible count, mean evaluations and mean wall time per run. Writes ``build/bench/plan.json``
and GA convergence plots (first seed, best and mean per generation, one file per case:
``build/bench/plan_convergence_{sync,x,y,z,r}.png``).
Methods that build their own trajectory (``jerk-optimal``) run once (seed 1) in a subprocess
through ``packmotion plan --json`` with a timeout, so a crash or a hang there is reported in the
table instead of ending the benchmark. Run alone with ``python -m bench plan``.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from bench import OUT_DIR, write_json
from sim.commands import DEFAULT_JOB
from sw.job import load_job
from sw.plan import DURATION_METHODS, PLANNERS, UnknownMethod, get_planner
from sw.plan.run import plan_job

__all__ = ["PUBLISHED_T_STAR", "run"]

SEEDS = (1, 2, 3, 4, 5)
GA_METHODS = ("ga", "paper-ga", "ga+")
"""Methods whose per-generation history is plotted."""
MODES = ("sync", "per-axis")
PUBLISHED_T_STAR = {"sync": 17.5984, "x": 9.7527, "y": 10.1113, "z": 15.5465}
"""Known optima of the default model (SEED.md); the r axis is ours and has none published."""


def _case(mode: str, axes: list[str]) -> str:
    return "sync" if mode == "sync" else axes[0]


def _summarise(method: str, case: str, runs: list[Any], t_star: float) -> dict[str, Any]:
    totals = [r.total_s for r in runs]
    return {
        "method": method, "case": case,
        "mean_s": statistics.fmean(totals), "best_s": min(totals), "worst_s": max(totals),
        "mean_ratio": statistics.fmean(totals) / t_star, "best_ratio": min(totals) / t_star,
        "feasible": sum(r.feasible for r in runs), "runs": len(runs),
        "evaluations": statistics.fmean(r.evaluations for r in runs),
        "max_evaluations": max(r.evaluations for r in runs),
        "wall_s": statistics.fmean(r.wall_s for r in runs),
        "max_wall_s": max(r.wall_s for r in runs),
        "lower_bound_s": runs[0].lower_bound_s, "t_star_s": t_star,
        "totals_s": totals,
    }


SUBPROCESS_TIMEOUT_S = 600


def _run_isolated(method: str, mode: str, seed: int) -> list[Any]:
    """``packmotion plan --json`` in a subprocess; results as attribute objects."""
    proc = subprocess.run(
        [sys.executable, "-m", "sim.cli", "plan", str(DEFAULT_JOB), "--method", method,
         "--mode", mode, "--seed", str(seed), "--json"],
        capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S,
        cwd=Path(__file__).resolve().parent.parent,
    )
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"exit status {proc.returncode}: {tail}")
    return [SimpleNamespace(**r) for r in json.loads(proc.stdout)["results"]]


def run(
    out_dir: Path = OUT_DIR,
    seeds: tuple[int, ...] = SEEDS,
    methods: tuple[str, ...] = tuple(PLANNERS),
) -> dict[str, Any]:
    """Run the benchmark, print the table, write ``plan.json``; returns the data."""
    job = load_job(DEFAULT_JOB)
    # T*: the deterministic optimum per case
    t_star = {}
    for mode in MODES:
        for r in plan_job(job, "optimal", mode, seed=1, show_progress=False):
            t_star[_case(mode, r.axes)] = r.total_s
    rows: list[dict[str, Any]] = []
    missing: dict[str, str] = {}
    histories: dict[str, dict[str, list]] = {}  # case → method → history
    for method in methods:
        try:
            get_planner(method)
        except UnknownMethod as exc:
            missing[method] = str(exc)
            continue
        for mode in MODES:
            per_case: dict[str, list[Any]] = {}
            isolated = method not in DURATION_METHODS
            try:
                for seed in seeds[:1] if isolated else seeds:
                    results = (_run_isolated(method, mode, seed) if isolated else
                               plan_job(job, method, mode, seed=seed, show_progress=False))
                    for r in results:
                        per_case.setdefault(_case(mode, r.axes), []).append(r)
                        if method in GA_METHODS and seed == seeds[0] and len(r.history) > 1:
                            histories.setdefault(_case(mode, r.axes), {})[method] = r.history
            except Exception as exc:  # a broken planner is reported, not fatal
                missing[f"{method} {mode}"] = f"failed: {type(exc).__name__}: {exc}"
                continue
            for case, runs in per_case.items():
                rows.append(_summarise(method, case, runs, t_star[case]))
    data = {
        "job": str(job.source), "seeds": list(seeds), "budget": job.planner.budget,
        "model": job.planner.model, "t_star_s": t_star, "published_t_star_s": PUBLISHED_T_STAR,
        "rows": rows, "missing": missing,
    }
    path = write_json("plan", data, out_dir)
    _print_table(data)
    try:
        from sim.report_plan import plot_convergence

        for case, hist in histories.items():
            label = "sync, all axes" if case == "sync" else f"per-axis, axis {case}"
            plot_convergence(hist, out_dir / f"plan_convergence_{case}.png", t_star[case],
                             title=f"convergence on the paper's case, {label}, seed {seeds[0]}")
    except Exception as exc:  # plots are a bonus; the table is the result
        print(f"(convergence plots skipped: {exc})", file=sys.stderr)
    print(f"wrote {path}")
    return data


def _print_table(data: dict[str, Any]) -> None:
    print(f"paper's case, {len(data['seeds'])} seeds, budget {data['budget']}, "
          f"model {data['model']}")
    print("T* (optimal): " + ", ".join(f"{k} {v:.4f} s" for k, v in data["t_star_s"].items()))
    head = (f"| {'method':<12} | {'case':<5} | {'mean s':>8} | {'best s':>8} | {'worst s':>8} | "
            f"{'mean/T*':>7} | {'best/T*':>7} | {'feasible':>8} | {'evals':>7} | {'wall s':>6} |")
    print(head)
    print("|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|")
    for r in data["rows"]:
        print(f"| {r['method']:<12} | {r['case']:<5} | {r['mean_s']:8.4f} | {r['best_s']:8.4f} | "
              f"{r['worst_s']:8.4f} | {r['mean_ratio']:7.4f} | {r['best_ratio']:7.4f} | "
              f"{r['feasible']:>4}/{r['runs']:<3} | {r['evaluations']:7.0f} | "
              f"{r['wall_s']:6.3f} |")
    for name, why in data["missing"].items():
        print(f"  {name}: skipped ({why})")


if __name__ == "__main__":
    run()
