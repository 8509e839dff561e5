"""Lower bounds: hand values, ruckig as an independent reference, validity on random plans."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sw.bounds import (
    BoundViolation,
    assert_not_below,
    distance_bound,
    jerk_reversal_bound,
    lower_bound,
    rest_to_rest_va,
    rest_to_rest_vaj,
    reversal_bound,
    reversal_stretches,
    reversal_to_reversal_vaj,
    stop_bound,
)
from sw.check import limit_ratios, required_scale
from sw.spline import build_trajectory
from tests.plan_case import (
    AMAX,
    JMAX,
    REVERSAL_BOUNDS,
    T_STAR_AXIS,
    T_STAR_SYNC,
    VMAX,
    WAYPOINTS_DEG,
)


def test_rest_to_rest_va_hand_values() -> None:
    assert rest_to_rest_va(100.0, 10.0, 1.0) == pytest.approx(20.0)  # exactly reaches vmax
    assert rest_to_rest_va(25.0, 10.0, 1.0) == pytest.approx(10.0)  # triangle: 2 sqrt(d/a)
    assert rest_to_rest_va(300.0, 10.0, 1.0) == pytest.approx(40.0)  # 30 + 10
    assert rest_to_rest_va(-25.0, 10.0, 1.0) == pytest.approx(10.0)
    assert rest_to_rest_va(0.0, 10.0, 1.0) == 0.0


def _ruckig_time(d: float, v: float, a: float, j: float, a0: float = 0.0,
                 a1: float = 0.0) -> float:
    """Ruckig's time-optimal duration [s] from (0, v=0, a0) to (d, v=0, a1); inf if none."""
    from ruckig import InputParameter, Result, Ruckig, RuckigError, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [d]
    inp.current_velocity, inp.current_acceleration = [0.0], [a0]
    inp.target_velocity, inp.target_acceleration = [0.0], [a1]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = Trajectory(1)
    try:
        result = Ruckig(1).calculate(inp, traj)
    except RuckigError:
        return float("inf")
    if a0 == 0.0 and a1 == 0.0:
        assert result == Result.Working, (d, v, a, j, result)
    return traj.duration if result == Result.Working else float("inf")


@settings(max_examples=80, deadline=None)
@given(
    d=st.floats(0.01, 500.0),
    v=st.floats(1.0, 200.0),
    a=st.floats(1.0, 200.0),
    j=st.floats(1.0, 500.0),
)
def test_rest_to_rest_vaj_matches_ruckig(d: float, v: float, a: float, j: float) -> None:
    ours = rest_to_rest_vaj(d, v, a, j)
    ref = _ruckig_time(d, v, a, j)
    assert ours == pytest.approx(ref, rel=1e-6, abs=1e-9), (d, v, a, j, ours, ref)
    assert ours >= rest_to_rest_va(d, v, a) - 1e-12


def test_reversal_stretches() -> None:
    assert reversal_stretches(np.array([0.0, 10.0, 5.0, 5.0, 20.0])) == [10.0, 5.0, 15.0]
    assert reversal_stretches(np.array([1.0, 1.0])) == []
    assert reversal_stretches(np.array([0.0, 1.0, 3.0])) == [3.0]


def test_paper_case_bounds_match_seed() -> None:
    rev = reversal_bound(WAYPOINTS_DEG, VMAX, AMAX)
    assert rev == pytest.approx(REVERSAL_BOUNDS, abs=0.01), rev
    dist = distance_bound(WAYPOINTS_DEG, VMAX)
    # joint 1 travels 45+15+55+20+10+110+40 = 295 deg at 90 deg/s
    assert dist[0] == pytest.approx(295 / 90), dist
    b = lower_bound(WAYPOINTS_DEG, VMAX, AMAX, JMAX)
    assert np.all(b["best"] >= rev) and np.all(b["best"] >= dist)


def test_stop_bound_uses_jerk_between_stops() -> None:
    q = np.array([[0.0], [100.0]])
    got = stop_bound(q, [10.0], [2.0], [1.0])
    assert got[0] == pytest.approx(_ruckig_time(100.0, 10.0, 2.0, 1.0), rel=1e-9)
    # with a stop in the middle, each half is a rest-to-rest move of its own
    q3 = np.array([[0.0], [50.0], [100.0]])
    both = stop_bound(q3, [10.0], [2.0], [1.0], ["stop", "stop", "stop"])
    assert both[0] == pytest.approx(2 * _ruckig_time(50.0, 10.0, 2.0, 1.0), rel=1e-9)


def test_assert_not_below_raises() -> None:
    assert_not_below(10.0, 10.0)
    with pytest.raises(BoundViolation, match=r"9\.000000 s lies below the lower bound 10\.000000"):
        assert_not_below(9.0, 10.0)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_pts=st.integers(2, 9))
def test_any_feasible_spline_respects_the_bounds(seed: int, n_pts: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-100, 100, size=(n_pts, 2))
    v, a, j = rng.uniform(10, 100, 2), rng.uniform(10, 100, 2), rng.uniform(10, 100, 2)
    h = rng.uniform(0.1, 3.0, n_pts - 1)
    traj = build_trajectory(q, h)
    c = float(required_scale(limit_ratios(traj, v, a, j)))
    total = c * h.sum()
    b = lower_bound(q, v, a, j)["best"]
    assert total >= b.max() * (1 - 1e-9), (total, b)


# ---- the jerk-limited reversal-to-reversal bound (issue 6) ----------------------------------

# The issue's numbers for the paper's case: per-joint limits "about 9.00 / 8.95 / 14.06 s",
# targets 9.0015 / 8.9496 / 14.064 s, and "never below 14.043 s" for sync.
ISSUE_SYNC_FLOOR_S = 14.043
ISSUE_PER_AXIS_S = (9.0015, 8.9496, 14.064)
# J's measured jerk-optimal results (report_J.md / docs/jerk-optimal.md), feasible by the
# exact checker: per axis, and synchronised (x, y, z) with seeds 1..6.
JERK_OPTIMAL_AXIS_S = (9.001476, 8.949595, 14.063531)
JERK_OPTIMAL_SYNC_S = (14.9148, 14.8437, 14.8424, 14.9248, 14.7638, 14.8689)


def test_reversal_to_reversal_hand_values() -> None:
    # Free ends, cruise reached (v=10, a=1, j=1): each side rises at a = 1 from v = 0 to 9.5
    # (9.5 s, 45.125) and rounds off to 10 in 1 s (9.5 + 0.5 - 1/6); 200 - 2 x 54.9583 is
    # cruised at 10.
    side_d = 45.125 + 9.5 + 0.5 - 1.0 / 6.0
    want = 2 * 10.5 + (200.0 - 2 * side_d) / 10.0
    assert reversal_to_reversal_vaj(200.0, 10.0, 1.0, 1.0) == pytest.approx(want, rel=1e-12)
    # Short and free: a single jerk ramp from +a0 to -a0, d = 2 a0^3 / (3 j^2), T = 2 a0 / j.
    a0 = 0.5
    d = 2 * a0**3 / 3
    assert reversal_to_reversal_vaj(d, 10.0, 1.0, 1.0) == pytest.approx(2 * a0, rel=1e-9)
    assert reversal_to_reversal_vaj(0.0, 1.0, 1.0, 1.0) == 0.0
    assert reversal_to_reversal_vaj(-d, 10.0, 1.0, 1.0) == pytest.approx(2 * a0, rel=1e-9)


def _ruckig_min_free(d: float, v: float, a: float, j: float, rest0: bool, rest1: bool) -> float:
    """Ruckig's time-optimal duration minimised over the free end accelerations: a 41 x 41
    grid, then Nelder-Mead from its 8 best points (from the best one alone it can stall in a
    valley: d=0.5, v=171, a=20, j=1.109375 stopped 0.3 % above the minimum)."""
    from scipy.optimize import minimize

    cap = min(a, float(np.sqrt(2 * j * v)))  # larger |a| at v = 0 cannot be entered

    def time_for(z: np.ndarray) -> float:
        a0 = 0.0 if rest0 else float(np.clip(z[0], -cap, cap))
        a1 = 0.0 if rest1 else float(np.clip(z[1], -cap, cap))
        return _ruckig_time(d, v, a, j, a0, a1)

    g0 = [0.0] if rest0 else np.linspace(-cap, cap, 41)
    g1 = [0.0] if rest1 else np.linspace(-cap, cap, 41)
    grid = sorted((time_for(np.array([x, y])), x, y) for x in g0 for y in g1)
    best = grid[0][0]
    for _, x0, x1 in grid[:8]:
        res = minimize(time_for, [x0, x1], method="Nelder-Mead",
                       options={"xatol": 1e-9 * cap, "fatol": 1e-12})
        best = min(best, float(res.fun))
    return best


@settings(max_examples=30, deadline=None)
@given(
    d=st.floats(0.01, 500.0),
    v=st.floats(1.0, 200.0),
    a=st.floats(1.0, 200.0),
    j=st.floats(1.0, 500.0),
    rest0=st.booleans(),
    rest1=st.booleans(),
)
def test_reversal_to_reversal_is_ruckigs_minimum(d: float, v: float, a: float, j: float,
                                                 rest0: bool, rest1: bool) -> None:
    ours = reversal_to_reversal_vaj(d, v, a, j, rest0, rest1)
    ref = _ruckig_min_free(d, v, a, j, rest0, rest1)
    # A bound: never above any motion ruckig finds; and exactly ruckig's minimum over the end
    # accelerations (measured: equal to 4e-16 relative over 150 random cases).
    assert ours <= ref * (1 + 1e-9), (d, v, a, j, rest0, rest1, ours, ref)
    assert ours >= ref * (1 - 1e-6), (d, v, a, j, rest0, rest1, ours, ref)
    if rest0 and rest1:
        assert ours == pytest.approx(rest_to_rest_vaj(d, v, a, j), rel=1e-9)


def test_jerk_bound_paper_case_reproduces_the_issue() -> None:
    b = lower_bound(WAYPOINTS_DEG, VMAX, AMAX, JMAX)
    jerk = b["jerk"]
    assert jerk[2] == pytest.approx(ISSUE_SYNC_FLOOR_S, abs=5e-4), jerk
    assert jerk[:2] == pytest.approx(ISSUE_PER_AXIS_S[:2], abs=1e-4), jerk
    assert np.all(b["best"] == jerk), b
    # It dominates the foundation bounds here: 8.16 / 8.07 / 11.18 s.
    assert np.all(jerk > np.asarray(REVERSAL_BOUNDS) + 0.8), jerk
    # Never above a feasible result: J's jerk-optimal results (per axis and sync), the issue's
    # targets and the spline optima T*.
    assert np.all(jerk <= np.asarray(JERK_OPTIMAL_AXIS_S)), jerk
    assert jerk.max() <= min(JERK_OPTIMAL_SYNC_S), jerk
    assert np.all(jerk <= np.asarray(ISSUE_PER_AXIS_S)), jerk
    assert np.all(jerk <= np.asarray(T_STAR_AXIS)) and jerk.max() <= T_STAR_SYNC, jerk


def test_rest_at_every_reversal_is_not_a_bound() -> None:
    """The naive "rest-to-rest per stretch" sum exceeds feasible results, so it is not used."""
    naive = [sum(rest_to_rest_vaj(d, VMAX[a], AMAX[a], JMAX[a])
                 for d in reversal_stretches(WAYPOINTS_DEG[:, a])) for a in range(3)]
    assert naive[2] > JERK_OPTIMAL_AXIS_S[2] + 3.0, naive  # 17.67 s against 14.0635 s
    # With every reversal declared a stop, it is exactly the jerk bound.
    kinds = ["stop" if i in (0, 2, 5, 6, 7) else "via" for i in range(8)]
    z = jerk_reversal_bound(WAYPOINTS_DEG[:, 2], VMAX[2], AMAX[2], JMAX[2], kinds)
    assert z[0] == pytest.approx(naive[2], rel=1e-9), (z, naive)


def test_jerk_bound_stops_split_the_stretches() -> None:
    q = np.array([0.0, 50.0, 100.0])
    via = jerk_reversal_bound(q, 10.0, 2.0, 1.0)
    stop = jerk_reversal_bound(q, 10.0, 2.0, 1.0, ["stop", "stop", "stop"])
    assert via[0] == pytest.approx(_ruckig_time(100.0, 10.0, 2.0, 1.0), rel=1e-9), via
    assert stop[0] == pytest.approx(2 * _ruckig_time(50.0, 10.0, 2.0, 1.0), rel=1e-9), stop


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_pts=st.integers(2, 7), with_stop=st.booleans())
def test_any_ruckig_chain_respects_the_jerk_bound(seed: int, n_pts: int,
                                                 with_stop: bool) -> None:
    """Chains of time-optimal motions through random via states: every one is ≥ the bound."""
    from sw.plan.jerk_chain import SegmentSolver, project_state

    rng = np.random.default_rng(seed)
    q = np.round(rng.uniform(-100, 100, size=(n_pts, 2)), 1)
    v, a, j = rng.uniform(10, 100, 2), rng.uniform(10, 100, 2), rng.uniform(10, 100, 2)
    kinds = ["stop"] + ["via"] * (n_pts - 2) + ["stop"]
    if with_stop and n_pts > 2:
        kinds[int(rng.integers(1, n_pts - 1))] = "stop"
    vel = rng.uniform(-1, 1, (n_pts, 2)) * v
    acc = rng.uniform(-1, 1, (n_pts, 2)) * a
    vel, acc = project_state(vel, acc, v, a, j)
    rest = np.array([k == "stop" for k in kinds])
    vel[rest], acc[rest] = 0.0, 0.0
    solver = SegmentSolver(v, a, j)
    total = 0.0
    for k in range(n_pts - 1):
        if np.allclose(q[k], q[k + 1]):
            return  # ruckig's degenerate case; nothing to learn here
        total += solver.solve(q[k].tolist(), vel[k].tolist(), acc[k].tolist(),
                              q[k + 1].tolist(), vel[k + 1].tolist(), acc[k + 1].tolist())
    bound = lower_bound(q, v, a, j, kinds)["best"].max()
    assert total >= bound * (1 - 1e-9), (total, bound, q.tolist(), kinds)


@pytest.mark.parametrize("seed", [3, 7, 11])
def test_jerk_optimal_on_random_cases_respects_every_bound(seed: int) -> None:
    from sw.plan.jerk_optimal import plan_jerk_limited

    rng = np.random.default_rng(seed)
    q = np.round(rng.uniform(-100, 100, size=5), 1)
    v, a, j = (float(x) for x in rng.uniform(20, 100, 3))
    kinds = ["stop", "via", "stop" if seed == 7 else "via", "via", "stop"]
    plan = plan_jerk_limited(q, [v], [a], [j], kinds=kinds, seed=1)
    b = lower_bound(q, [v], [a], [j], kinds)
    for name, val in b.items():
        assert plan.total_s >= float(val.max()) * (1 - 1e-9), (name, plan.total_s, b, q)
    # The bound is close: within 10 % of the best found on these cases.
    assert plan.total_s <= 1.1 * float(b["best"].max()), (plan.total_s, b, q)


@pytest.mark.parametrize("seed", [2, 5, 8])
def test_spline_optimal_on_random_cases_respects_every_bound(seed: int) -> None:
    from sw.plan.problem import PlanProblem
    from sw.plan.run import plan_problem

    rng = np.random.default_rng(seed)
    q = np.round(rng.uniform(-100, 100, size=(6, 2)), 1)
    v, a, j = rng.uniform(20, 100, 2), rng.uniform(20, 100, 2), rng.uniform(20, 100, 2)
    res = plan_problem(PlanProblem(q, v, a, j), "optimal", show_progress=False)
    assert res.feasible, res.max_ratio
    for name, bound in res.bounds_s.items():
        assert res.total_s >= bound * (1 - 1e-9), (name, res.total_s, res.bounds_s, q.tolist())
    # reported beside the result, and it is the largest of them (all assume a C2 spline)
    assert res.lower_bound_s == pytest.approx(max(res.bounds_s.values()), rel=1e-12)
