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
    lower_bound,
    rest_to_rest_va,
    rest_to_rest_vaj,
    reversal_bound,
    reversal_stretches,
    stop_bound,
)
from sw.check import limit_ratios, required_scale
from sw.spline import build_trajectory
from tests.plan_case import AMAX, JMAX, REVERSAL_BOUNDS, VMAX, WAYPOINTS_DEG


def test_rest_to_rest_va_hand_values() -> None:
    assert rest_to_rest_va(100.0, 10.0, 1.0) == pytest.approx(20.0)  # exactly reaches vmax
    assert rest_to_rest_va(25.0, 10.0, 1.0) == pytest.approx(10.0)  # triangle: 2 sqrt(d/a)
    assert rest_to_rest_va(300.0, 10.0, 1.0) == pytest.approx(40.0)  # 30 + 10
    assert rest_to_rest_va(-25.0, 10.0, 1.0) == pytest.approx(10.0)
    assert rest_to_rest_va(0.0, 10.0, 1.0) == 0.0


def _ruckig_time(d: float, v: float, a: float, j: float) -> float:
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [d]
    inp.current_velocity = inp.current_acceleration = [0.0]
    inp.target_velocity = inp.target_acceleration = [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = Trajectory(1)
    assert Ruckig(1).calculate(inp, traj) == Result.Working
    return traj.duration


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
