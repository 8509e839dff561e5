"""baseline and optimal: the paper's-case targets, feasibility on random cases, budgets, ticks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sw.bounds import lower_bound
from sw.check import check_trajectory
from sw.plan import PLANNERS, UnknownMethod, available, get_planner
from sw.plan.problem import BudgetExhausted, PlanProblem
from sw.plan.run import align_to_ticks, feasible_durations, plan_problem
from tests.plan_case import AMAX, JMAX, T_STAR_AXIS, T_STAR_SYNC, VMAX, WAYPOINTS_DEG


def _paper_problem() -> PlanProblem:
    return PlanProblem(WAYPOINTS_DEG, VMAX, AMAX, JMAX, axis_names=["x", "y", "z"])


@pytest.mark.parametrize("axis", [None, 0, 1, 2], ids=["sync", "x", "y", "z"])
def test_optimal_reaches_the_known_optimum(axis: int | None) -> None:
    problem = _paper_problem() if axis is None else _paper_problem().axis(axis)
    target = T_STAR_SYNC if axis is None else T_STAR_AXIS[axis]
    res = plan_problem(problem, "optimal", seed=1, show_progress=False)
    assert res.total_s <= 1.0005 * target, f"total {res.total_s:.5f} s > 1.0005 x {target}"
    assert res.total_s >= 0.9995 * target, f"total {res.total_s:.5f} s below T* {target}"
    assert res.feasible, res.ratios
    assert res.ratios.max() <= 1 + 1e-6 and res.waypoint_error <= 1e-9
    assert res.total_s >= res.lower_bound_s
    assert res.evaluations <= 20_000  # its speed is measured by `python -m bench plan`


def test_baseline_is_feasible_and_slower_than_optimal() -> None:
    problem = _paper_problem()
    base = plan_problem(problem, "baseline", show_progress=False)
    opt = plan_problem(_paper_problem(), "optimal", show_progress=False)
    assert base.feasible and base.evaluations == 1
    assert base.total_s > opt.total_s, (base.total_s, opt.total_s)
    # distance-proportional: h_i / max_axes(|dq_i|/vmax) is the same for every segment
    d = (np.abs(np.diff(WAYPOINTS_DEG, axis=0)) / VMAX).max(axis=1)
    ratio = base.segment_s / d
    assert np.allclose(ratio, ratio[0], rtol=1e-9), ratio


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_pts=st.integers(2, 7), n_axes=st.integers(1, 3))
def test_planners_feasible_on_random_cases(seed: int, n_pts: int, n_axes: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-100, 100, size=(n_pts, n_axes))
    v, a, j = (rng.uniform(10, 100, n_axes) for _ in range(3))
    results = {}
    for method in ("baseline", "optimal"):
        problem = PlanProblem(q, v, a, j)
        r = plan_problem(problem, method, seed=seed % 1000, budget=3000, show_progress=False)
        rep = check_trajectory(r.trajectory, q, v, a, j)
        assert rep.feasible, (method, rep.ratios, rep.waypoint_error)
        assert r.total_s >= lower_bound(q, v, a, j)["best"].max() * (1 - 1e-9)
        assert r.evaluations <= 3000
        results[method] = r.total_s
    assert results["optimal"] <= results["baseline"] * (1 + 1e-9), results


def test_budget_is_never_exceeded() -> None:
    problem = _paper_problem()
    problem.budget = 10
    problem.ratios(np.ones((10, 7)))
    with pytest.raises(BudgetExhausted, match="budget of 10"):
        problem.ratios(np.ones((1, 7)))
    assert problem.evaluations == 10
    r = plan_problem(_paper_problem(), "optimal", budget=200, show_progress=False)
    assert r.evaluations <= 200 and r.feasible, (r.evaluations, r.feasible)


def test_ratios_of_invalid_rows_are_inf() -> None:
    problem = _paper_problem()
    H = np.array([[1.0] * 7, [1.0] * 6 + [-1.0], [1.0] * 6 + [np.nan]])
    r = problem.ratios(H)
    assert np.all(np.isfinite(r[0])) and np.all(np.isinf(r[1:])), r
    assert problem.evaluations == 3


def test_h_bounds_contain_the_optimum() -> None:
    problem = _paper_problem()
    res = plan_problem(problem, "optimal", show_progress=False)
    lo, hi = problem.h_bounds()
    assert np.all(lo <= res.segment_s) and np.all(res.segment_s <= hi), (lo, res.segment_s, hi)


@pytest.mark.parametrize("tick_hz", [1000.0, 37.0])
def test_tick_alignment(tick_hz: float) -> None:
    problem = _paper_problem()
    res = plan_problem(problem, "optimal", show_progress=False)
    h = align_to_ticks(problem, res.segment_s, tick_hz)
    ticks = h * tick_hz
    assert np.allclose(ticks, np.round(ticks), atol=1e-9), ticks
    assert np.all(h >= res.segment_s - 1e-12)
    rep = check_trajectory(problem.trajectory(h), WAYPOINTS_DEG, VMAX, AMAX, JMAX)
    assert rep.feasible, rep.ratios
    assert h.sum() <= res.total_s + 7 / tick_hz * 1.5 + 0.01 * res.total_s, (h.sum(), res.total_s)


def test_tick_alignment_accepts_a_job() -> None:
    from pathlib import Path

    from sw.job import load_job

    job = load_job(Path(__file__).resolve().parent.parent / "sim/jobs/seed.toml")
    h = align_to_ticks(job, np.ones(7), 100.0)
    assert np.allclose(h * 100, np.round(h * 100), atol=1e-9) and np.all(h >= 1.0), h
    with pytest.raises(ValueError, match="Tick rate must be a positive number"):
        align_to_ticks(job, np.ones(7), 0.0)


def test_feasible_durations_scales_any_shape() -> None:
    problem = _paper_problem()
    h = feasible_durations(problem, np.ones(7))
    rep = check_trajectory(problem.trajectory(h), WAYPOINTS_DEG, VMAX, AMAX, JMAX)
    assert rep.feasible and rep.ratios.max() >= 1 - 1e-9, rep.ratios


def test_paper_literal_plans_are_flagged_discontinuous() -> None:
    problem = PlanProblem(WAYPOINTS_DEG, VMAX, AMAX, JMAX, model="paper-literal")
    r = plan_problem(problem, "optimal", show_progress=False)
    assert r.ratios.max() <= 1 + 1e-6  # per-piece limits hold ...
    assert not r.continuous and not r.feasible, r.notes  # ... but v and a jump at the joins
    b = plan_problem(_paper_problem(), "optimal", show_progress=False)
    assert b.continuous and b.feasible


def test_registry() -> None:
    assert set(PLANNERS) == {"baseline", "ga", "paper-ga", "ga+", "optimal", "jerk-optimal"}
    assert available("baseline") and available("optimal")
    with pytest.raises(UnknownMethod, match="not 'annealing'"):
        get_planner("annealing")


def test_progress_bar_silent_for_short_runs_then_draws() -> None:
    import io

    from sw.progress import ProgressBar

    quiet = io.StringIO()
    bar = ProgressBar("short", stream=quiet, delay_s=60.0)
    bar.update(5, 10)
    bar.close()
    assert quiet.getvalue() == ""
    loud = io.StringIO()
    bar = ProgressBar("long", stream=loud, delay_s=0.0)
    bar.update(5, 10)
    bar.close()
    text = loud.getvalue()
    assert text.startswith("\rlong [") and "50%" in text and text.endswith("\n"), repr(text)


@pytest.mark.slow
def test_bench_plan_one_seed(tmp_path) -> None:
    import json

    from bench.plan import run
    from sw.plan import DURATION_METHODS

    data = run(tmp_path, seeds=(1,), methods=DURATION_METHODS)
    saved = json.loads((tmp_path / "plan.json").read_text())
    rows = {(r["method"], r["case"]): r for r in saved["rows"]}
    assert rows[("optimal", "sync")]["mean_s"] <= 1.0005 * T_STAR_SYNC
    assert all(r["feasible"] == r["runs"] for r in saved["rows"]), saved["rows"]
    assert all(r["mean_s"] >= r["lower_bound_s"] for r in saved["rows"])
    assert data["rows"] == saved["rows"]


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tick_hz=st.sampled_from([50.0, 1000.0, 12_500.0]))
def test_tick_alignment_random(seed: int, tick_hz: float) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-50, 50, size=(5, 2))
    problem = PlanProblem(q, [40.0, 60.0], [30.0, 20.0], [50.0, 80.0])
    h = feasible_durations(problem, rng.uniform(0.2, 2.0, 4))
    aligned = align_to_ticks(problem, h, tick_hz)
    k = aligned * tick_hz
    assert np.allclose(k, np.round(k), atol=1e-6) and np.all(np.round(k) >= 1), k
    rep = check_trajectory(problem.trajectory(aligned), q, problem.vmax, problem.amax,
                           problem.jmax)
    assert rep.feasible, (rep.ratios, aligned)
