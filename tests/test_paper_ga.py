"""``paper-ga``: the paper's formulas against hand-computed values, and the faithful planner.

The formulas (eqs. 10–13, 15) are checked number by number; the planner is checked for
feasible results on random cases, the evaluation budget, determinism per seed, and for the
behaviour ``docs/ga.md`` reports on the paper's case (collapse onto copies of the best, rates at
their minimum).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sw.job import load_job
from sw.plan.ga_common import (
    crossover_probability,
    digit_mutation,
    mutation_probability,
    paper_fitness,
    survivors,
)
from sw.plan.paper_ga import PaperGAParams, high_positions, plan_paper_ga
from sw.plan.run import problems_for
from tests.ga_cases import random_problem

# The paper's case (Table 1 waypoints [deg], Table 2 limits), copied here on purpose.
# The paper's case as the project's job (x, y, z from the paper + a non-binding rotation r).
SEED_JOB = load_job(Path(__file__).resolve().parents[1] / "sim" / "jobs" / "seed.toml")
T_STAR_SYNC_S = 17.5984


# -- eq. 12 -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("f_cm", "expected"),
    [
        (0.03, 0.9),    # the weakest pair: Pc1
        (0.04, 0.75),   # 0.6 + 0.3 * (0.05 - 0.04) / (0.05 - 0.03)
        (0.05, 0.6),    # at the mean: Pc2
        (0.065, 0.45),  # 0.6 - 0.3 * (0.065 - 0.05) / (0.08 - 0.05)
        (0.08, 0.3),    # the best pair: Pc3
    ],
)
def test_eq12_crossover_probability(f_cm: float, expected: float) -> None:
    got = crossover_probability(np.array([f_cm]), 0.05, 0.03, 0.08, (0.9, 0.6, 0.3))[0]
    assert got == pytest.approx(expected, abs=1e-12), f"Pc({f_cm}) = {got}, expected {expected}"


def test_eq12_all_equal_population_reads_as_pc2() -> None:
    got = crossover_probability(np.array([0.05, 0.05]), 0.05, 0.05, 0.05, (0.9, 0.6, 0.3))
    assert np.allclose(got, 0.6), f"identical fitness gave Pc {got}, expected 0.6"


# -- eq. 13 -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("f", "expected"),
    [
        (0.03, 0.1),     # below the mean: Pm1
        (0.05, 0.1),     # at the mean: Pm1
        (0.065, 0.055),  # 0.1 - 0.09 * (0.065 - 0.05) / (0.08 - 0.05)
        (0.08, 0.01),    # the best: Pm2
    ],
)
def test_eq13_mutation_probability(f: float, expected: float) -> None:
    got = mutation_probability(np.array([f]), 0.05, 0.08, (0.1, 0.01))[0]
    assert got == pytest.approx(expected, abs=1e-12), f"Pm({f}) = {got}, expected {expected}"


# -- eqs. 10–11 ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("r", "expected"),
    [
        # f = [4, 3, 1, 2], mean 2.5: 4 and 3 survive by eq. 10; below the mean P = [1/3, 2/3].
        (0.5, [True, True, False, True]),
        (0.2, [True, True, True, True]),
        (0.9, [True, True, False, False]),
    ],
)
def test_eq10_11_selection(r: float, expected: list[bool]) -> None:
    got = survivors(np.array([4.0, 3.0, 1.0, 2.0]), np.full(4, r))
    assert got.tolist() == expected, f"r = {r}: survivors {got.tolist()}, expected {expected}"


def test_eq11_uses_only_the_below_average_sum() -> None:
    # Below the mean (4.0): 1 and 3, sum 4, so P = [0.25, 0.75]; r = 0.3 keeps only the 3.
    got = survivors(np.array([1.0, 3.0, 6.0, 6.0]), np.full(4, 0.3))
    assert got.tolist() == [False, True, True, True], got.tolist()


# -- eq. 15 -------------------------------------------------------------------------------------
def test_eq15_fitness() -> None:
    H = np.array([[1.0, 2.0], [1.0, 1.0]])
    R = np.ones((2, 1, 3))
    R[0] = 0.9     # feasible
    R[1, 0, 2] = 1.01  # jerk 1 % over
    f = paper_fitness(H, R, h_max=np.array([4.0, 6.0]))
    assert f[0] == pytest.approx(1 / 3) and f[1] == pytest.approx(1 / 10), f"f = {f}"


# -- digit mutation -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("position", "digit", "expected"),
    [(0, 3, 3.9076), (-1, 2, 1.2076), (-3, 9, 1.9096), (-4, 0, 1.9070)],
)
def test_digit_mutation(position: int, digit: int, expected: float) -> None:
    got = float(digit_mutation(np.array(1.9076), np.array(position), np.array(float(digit))))
    assert got == pytest.approx(expected, abs=1e-12), f"1.9076 s, 10^{position} := {digit}: {got}"


def test_high_order_positions_follow_the_box() -> None:
    assert high_positions(np.array([5.2, 7.9])) == (0, -1)
    assert high_positions(np.array([3.0, 12.0])) == (1, 0)


def test_params_rejected_with_the_value() -> None:
    with pytest.raises(ValueError, match=r"Pc1 > Pc2 > Pc3.*0\.5, 0\.6"):
        PaperGAParams(pc=(0.5, 0.6, 0.3))
    with pytest.raises(ValueError, match=r"Pm1 > Pm2.*0\.01, 0\.1"):
        PaperGAParams(pm=(0.01, 0.1))


# -- the planner --------------------------------------------------------------------------------
@pytest.mark.parametrize("case", range(6))
def test_random_cases_feasible_and_within_budget(case: int) -> None:
    budget = 1500 + 37 * case  # odd sizes: the last generation must be cut to fit
    problem = random_problem(case, budget=budget)
    out = plan_paper_ga(problem, seed=case, budget=budget)
    assert out.evaluations <= budget and problem.evaluations == out.evaluations, (
        f"budget {budget}: planner says {out.evaluations}, problem counted {problem.evaluations}"
    )
    assert out.notes["feasible"], f"case {case}: no feasible individual in {budget} evaluations"
    worst = float(random_problem(case).ratios(out.durations[None]).max())
    assert worst <= 1.0, f"case {case}: returned durations break a limit, ratio {worst}"
    assert len(out.history) == out.notes["generations"] + 1


def test_deterministic_per_seed() -> None:
    runs = [plan_paper_ga(random_problem(3), seed=s, budget=800) for s in (5, 5, 6)]
    assert np.array_equal(runs[0].durations, runs[1].durations), "same seed, different result"
    assert runs[0].history == runs[1].history
    assert not np.array_equal(runs[0].durations, runs[2].durations), "seed has no effect"


def test_bad_arguments_named() -> None:
    with pytest.raises(ValueError, match=r"Budget .* not 0"):
        plan_paper_ga(random_problem(0), seed=1, budget=0)
    with pytest.raises(ValueError, match=r"Seed .* not 'x'"):
        plan_paper_ga(random_problem(0), seed="x", budget=10)  # type: ignore[arg-type]


def test_paper_case_collapses_as_documented() -> None:
    """What docs/ga.md reports: copies of the best take over and the rates sit at their floor."""
    problem = problems_for(SEED_JOB, "sync", "bspline", 20_000)[0]
    out = plan_paper_ga(problem, seed=0, budget=20_000)
    n = out.notes
    assert n["feasible"] and out.evaluations <= 20_000
    total = float(out.durations.sum())
    assert total >= T_STAR_SYNC_S * (1 - 1e-4), f"{total} s beats the proven optimum"
    assert n["collapse_generation"] is not None and n["collapse_generation"] <= 50, n
    assert n["final_near_elite"] >= 0.5, f"only {n['final_near_elite']:.0%} copies of the best"
    assert n["final_pc_mean"] < 0.35 and n["final_pm_mean"] < 0.03, (
        f"final Pc {n['final_pc_mean']:.3f} (Pc3 = 0.3), Pm {n['final_pm_mean']:.4f} (Pm2 = 0.01)"
    )
    assert total > 1.02 * T_STAR_SYNC_S, f"faithful GA reached {total} s: the stall is gone?"
