"""``ga``: the standard real-coded GA (the paper's method 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sw.job import load_job
from sw.plan.ga import GAParams, penalty_cost, plan_ga
from sw.plan.run import problems_for
from tests.ga_cases import random_problem

# The paper's case as the project's job (x, y, z from the paper + a non-binding rotation r).
SEED_JOB = load_job(Path(__file__).resolve().parents[1] / "sim" / "jobs" / "seed.toml")
T_STAR_SYNC_S = 17.5984


def test_penalty_ranks_infeasible_last_and_by_violation() -> None:
    H = np.array([[4.0, 6.0], [1.0, 1.0], [1.0, 1.0]])
    R = np.full((3, 2, 3), 0.5)
    R[1, 1, 0] = 1.5  # velocity 50 % over
    R[2, 0, 1] = 1.1  # acceleration 10 % over
    cost = penalty_cost(H, R, h_max=np.array([4.0, 6.0]))
    assert cost.tolist() == pytest.approx([10.0, 15.0, 11.0]), f"costs {cost}"


def test_params_rejected_with_the_value() -> None:
    with pytest.raises(ValueError, match=r"Elite count .* not 50"):
        GAParams(pop_size=50, n_elite=50)
    with pytest.raises(ValueError, match=r"Crossover probability .* not 1\.5"):
        GAParams(pc=1.5)


@pytest.mark.parametrize("case", range(6))
def test_random_cases_feasible_and_within_budget(case: int) -> None:
    budget = 1500 + 41 * case
    problem = random_problem(case, budget=budget)
    out = plan_ga(problem, seed=case, budget=budget)
    assert out.evaluations <= budget and problem.evaluations == out.evaluations, (
        f"budget {budget}: planner says {out.evaluations}, problem counted {problem.evaluations}"
    )
    assert out.notes["feasible"], f"case {case}: nothing feasible in {budget} evaluations"
    worst = float(random_problem(case).ratios(out.durations[None]).max())
    assert worst <= 1.0, f"case {case}: returned durations break a limit, ratio {worst}"
    best = np.array([b for b, _ in out.history])
    best = best[~np.isnan(best)]  # NaN until the first feasible individual
    assert np.all(np.diff(best) <= 0), f"elitism lost the best individual: {best}"


def test_deterministic_per_seed() -> None:
    runs = [plan_ga(random_problem(2), seed=s, budget=700) for s in (9, 9, 10)]
    assert np.array_equal(runs[0].durations, runs[1].durations), "same seed, different result"
    assert runs[0].history == runs[1].history
    assert not np.array_equal(runs[0].durations, runs[2].durations), "seed has no effect"


def test_tiny_budget_is_respected() -> None:
    problem = random_problem(1, budget=7)
    out = plan_ga(problem, seed=0, budget=7)
    assert out.evaluations == problem.evaluations <= 7, (out.evaluations, problem.evaluations)


def test_paper_case_improves_on_random_and_respects_the_optimum() -> None:
    problem = problems_for(SEED_JOB, "sync", "bspline", 20_000)[0]
    out = plan_ga(problem, seed=0, budget=20_000)
    total = float(out.durations.sum())
    first = out.history[0][0]
    assert out.notes["feasible"] and out.evaluations == 20_000
    assert T_STAR_SYNC_S * (1 - 1e-4) <= total <= 1.05 * T_STAR_SYNC_S, (
        f"ga total {total:.4f} s, T* {T_STAR_SYNC_S} s (best of the first generation {first:.3f})"
    )


def test_bad_search_box_is_named() -> None:
    class Broken:
        n_segments = 2

        def h_bounds(self) -> tuple[np.ndarray, np.ndarray]:
            return np.array([0.0, 1.0]), np.array([1.0, 2.0])

    with pytest.raises(ValueError, match=r"0 < low ≤ high .* low=array\(\[0\., 1\.\]\)"):
        plan_ga(Broken(), seed=0, budget=10)
