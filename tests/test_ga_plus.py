"""``ga+``: our GA. Feasible, within budget, deterministic, and at the optimum on the paper's case.

The paper's case is the project's job ``sim/jobs/seed.toml`` (x, y, z from the paper plus a
non-binding rotation r). Its optima (found by two independent global methods, SEED notes) are
copied here on purpose: sync 17.5984 s; per axis x, y, z 9.7527 / 10.1113 / 15.5465 s.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from sw.job import load_job
from sw.plan.ga_plus import GAPlusParams, _LocalSearch, plan_ga_plus, unique_best_first
from sw.plan.problem import PlanProblem
from sw.plan.run import problems_for
from tests.ga_cases import random_problem

SEED_JOB = load_job(Path(__file__).resolve().parents[1] / "sim" / "jobs" / "seed.toml")
T_STAR_S = {"sync": 17.5984, "x": 9.7527, "y": 10.1113, "z": 15.5465}


def paper_problem(mode: str, budget: int | None = None) -> PlanProblem:
    """``sync``: all axes of the seed job; an axis name: that axis alone (per-axis mode)."""
    if mode == "sync":
        return problems_for(SEED_JOB, "sync", "bspline", budget)[0]
    return problems_for(SEED_JOB, "per-axis", "bspline", budget)[SEED_JOB.axis_names.index(mode)]


def test_unique_best_first_drops_copies() -> None:
    U = np.array([[0.0, 0.0], [0.0, 0.0005], [1.0, 1.0], [0.5, 0.0], [0.0, 0.0]])
    cost = np.array([3.0, 2.0, 5.0, 4.0, 1.0])
    kept = unique_best_first(U, cost, k=4, tol=1e-3)
    # Row 4 (cost 1) is best; rows 0 and 1 are its copies; then 3 (cost 4), then 2 (cost 5).
    assert kept.tolist() == [4, 3, 2], kept.tolist()


def test_local_search_converges_on_an_ill_conditioned_bowl() -> None:
    """The elite refinement must learn a narrow valley (what isotropic mutation cannot)."""
    rng = np.random.default_rng(0)
    scales = np.array([1.0, 10.0, 100.0, 1000.0])
    es = _LocalSearch(np.full(4, 1.0), sigma0=0.5, lam=10)
    for _ in range(250):
        X = es.sample(rng)
        es.update(np.sum((scales * X) ** 2, axis=1))
    value = float(np.sum((scales * es.mean) ** 2))
    assert value < 1e-8, f"CMA mean {es.mean} still at f = {value} after 2500 samples"


def test_params_rejected_with_the_value() -> None:
    with pytest.raises(ValueError, match=r"pc_range .* not \(0\.3, 0\.5\)"):
        GAPlusParams(pc_range=(0.3, 0.5))
    with pytest.raises(ValueError, match=r"n_local must be 0 .* not 1"):
        GAPlusParams(n_local=1)


def _vs_optimal(case: int) -> None:
    """ga+ against the independent deterministic planner (multistart SLSQP) on a random case."""
    from sw.plan.optimal import plan_optimal
    from sw.plan.run import feasible_durations

    reference = feasible_durations(random_problem(case),
                                   plan_optimal(random_problem(case), seed=0,
                                                budget=20_000).durations).sum()
    out = plan_ga_plus(random_problem(case, budget=20_000), seed=case, budget=20_000)
    total = float(out.durations.sum())
    assert reference * (1 - 1e-3) <= total <= reference * 1.005, (
        f"case {case}: ga+ {total:.5f} s, optimal {reference:.5f} s, "
        f"ratio {total / reference:.5f}"
    )


@pytest.mark.parametrize("case", [0, 5])
def test_random_cases_match_the_optimal_planner(case: int) -> None:
    _vs_optimal(case)


@pytest.mark.slow
@pytest.mark.parametrize("case", range(10, 30))
def test_random_cases_match_the_optimal_planner_long(case: int) -> None:
    _vs_optimal(case)


@pytest.mark.parametrize("case", range(6))
def test_random_cases_feasible_and_within_budget(case: int) -> None:
    budget = 1500 + 53 * case
    problem = random_problem(case, budget=budget)
    out = plan_ga_plus(problem, seed=case, budget=budget)
    assert out.evaluations <= budget and problem.evaluations == out.evaluations, (
        f"budget {budget}: planner says {out.evaluations}, problem counted {problem.evaluations}"
    )
    check = random_problem(case)
    worst = float(check.ratios(out.durations[None]).max())
    assert 0.999 < worst <= 1.0, f"case {case}: not scaled to the binding limit, ratio {worst}"
    best = np.array([b for b, _ in out.history])
    assert np.all(np.diff(best) <= 0), f"best total went up: {best}"
    assert float(out.durations.sum()) == pytest.approx(best[-1], rel=1e-9)


def test_deterministic_per_seed() -> None:
    runs = [plan_ga_plus(random_problem(4), seed=s, budget=900) for s in (1, 1, 2)]
    assert np.array_equal(runs[0].durations, runs[1].durations), "same seed, different result"
    assert runs[0].history == runs[1].history
    assert not np.array_equal(runs[0].durations, runs[2].durations), "seed has no effect"


def test_tiny_budget_is_respected() -> None:
    problem = random_problem(1, budget=5)
    out = plan_ga_plus(problem, seed=0, budget=5)
    assert out.evaluations == problem.evaluations <= 5, (out.evaluations, problem.evaluations)


def _run(mode: str, seed: int) -> tuple[float, float, int]:
    problem = paper_problem(mode, budget=20_000)
    t0 = time.perf_counter()
    out = plan_ga_plus(problem, seed=seed, budget=20_000)
    wall = time.perf_counter() - t0
    worst = float(paper_problem(mode).ratios(out.durations[None]).max())
    assert worst <= 1.0, f"{mode} seed {seed}: ratio {worst} > 1"
    assert out.evaluations <= 20_000 and problem.evaluations == out.evaluations
    return float(out.durations.sum()), wall, out.evaluations


def test_seed_job_is_the_papers_case() -> None:
    assert SEED_JOB.axis_names[:3] == ["x", "y", "z"], SEED_JOB.axis_names
    assert paper_problem("sync").n_segments == 7


def test_paper_case_sync_reaches_the_optimum() -> None:
    total, _, _ = _run("sync", seed=0)
    ratio = total / T_STAR_S["sync"]
    assert 1 - 1e-4 <= ratio <= 1.005, f"sync total {total:.4f} s = {ratio:.5f} × T*"


@pytest.mark.slow
@pytest.mark.parametrize("mode", list(T_STAR_S))
def test_paper_case_five_seeds(mode: str) -> None:
    """The issue's target: 5 seeds, 20,000 evaluations: mean ≤ 1.01 T*, best ≤ 1.005 T*, ≤ 2 s."""
    runs = [_run(mode, seed) for seed in range(5)]
    totals = np.array([r[0] for r in runs])
    walls = np.array([r[1] for r in runs])
    t_star = T_STAR_S[mode]
    summary = (f"{mode}: totals {np.round(totals, 4).tolist()} s, T* {t_star} s, "
               f"walls {np.round(walls, 2).tolist()} s")
    assert totals.min() >= t_star * (1 - 1e-4), f"below the proven optimum: {summary}"
    assert totals.mean() <= 1.01 * t_star, summary
    assert totals.min() <= 1.005 * t_star, summary
    assert walls.max() <= 2.0, summary
