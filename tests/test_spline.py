"""The trajectory models: waypoints hit, rest at the ends, C2, batched builder = scipy builder."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sw.check import continuity_jumps, waypoint_error
from sw.spline import (
    batch_coefficients,
    bspline_trajectory,
    build_trajectory,
    paper_literal_trajectory,
)
from tests.plan_case import WAYPOINTS_DEG

H_TABLE3 = np.array([2.370, 1.217, 1.494, 2.423, 1.758, 2.282, 2.951])


def _end_states(traj):
    """(v, a) at t = 0 and at the very end, from the first / last piece polynomials."""
    c = traj.coeffs
    w = traj.widths[-1]
    v0, a0 = c[2, 0], 2 * c[1, 0]
    v1 = 3 * c[0, -1] * w * w + 2 * c[1, -1] * w + c[2, -1]
    a1 = 6 * c[0, -1] * w + 2 * c[1, -1]
    return v0, a0, v1, a1


def test_bspline_hits_waypoints_rests_at_ends_and_is_c2() -> None:
    traj = bspline_trajectory(WAYPOINTS_DEG, H_TABLE3)
    assert np.allclose(traj.knot_times, np.concatenate([[0], np.cumsum(H_TABLE3)]))
    err = waypoint_error(traj, WAYPOINTS_DEG)
    assert err < 1e-9, f"waypoint miss {err}"
    for name, x in zip(("v0", "a0", "v_end", "a_end"), _end_states(traj), strict=True):
        assert np.max(np.abs(x)) < 1e-9, f"{name} = {x}"
    jumps = continuity_jumps(traj).max(axis=(0, 1))
    assert np.all(jumps < 1e-9), f"C0/C1/C2 jumps {jumps}"
    # the two extra knots sit at the middle of the first and the last segment
    assert traj.breaks[1] == pytest.approx(H_TABLE3[0] / 2)
    assert traj.breaks[-2] == pytest.approx(H_TABLE3.sum() - H_TABLE3[-1] / 2)
    assert traj.n_pieces == 9


def test_paper_literal_jumps_when_neighbouring_durations_differ() -> None:
    q = WAYPOINTS_DEG
    even = paper_literal_trajectory(q, np.full(7, 1.5))
    uneven = paper_literal_trajectory(q, H_TABLE3)
    assert waypoint_error(uneven, q) < 1e-9
    j_even = continuity_jumps(even).max(axis=(0, 1))
    j_uneven = continuity_jumps(uneven).max(axis=(0, 1))
    # equal h: a uniform B-spline is C2 in time too
    assert np.all(j_even < 1e-9), f"equal-h jumps {j_even}"
    assert j_uneven[0] < 1e-9, f"position jump {j_uneven[0]}"
    assert j_uneven[1] > 1.0 and j_uneven[2] > 1.0, f"v/a jumps {j_uneven[1:]} expected > 1"
    # hand check at the first join: v_left = θ'(1)/h0, v_right = θ'(0)/h1 with the same θ'
    traj = uneven
    w0 = traj.widths[0]
    v_left = 3 * traj.coeffs[0, 0] * w0**2 + 2 * traj.coeffs[1, 0] * w0 + traj.coeffs[2, 0]
    v_right = traj.coeffs[2, 1]
    assert np.allclose(v_left * H_TABLE3[0], v_right * H_TABLE3[1]), (v_left, v_right)


def test_single_segment_and_two_segments() -> None:
    for n in (2, 3):
        q = WAYPOINTS_DEG[:n]
        traj = bspline_trajectory(q, H_TABLE3[: n - 1])
        assert waypoint_error(traj, q) < 1e-9
        assert np.max(np.abs(np.array(_end_states(traj)))) < 1e-9
        assert np.all(continuity_jumps(traj) < 1e-9)


@pytest.mark.parametrize("bad", [[1.0, 0.0], [1.0, -1.0], [1.0, np.nan], [1.0, np.inf], [1.0]])
def test_bad_durations_rejected(bad: list[float]) -> None:
    with pytest.raises(ValueError, match="Durations"):
        bspline_trajectory(WAYPOINTS_DEG[:3], np.array(bad))


def test_unknown_model_rejected() -> None:
    with pytest.raises(ValueError, match="bspline, paper-literal, not 'cubic'"):
        build_trajectory(WAYPOINTS_DEG, H_TABLE3, "cubic")


@settings(max_examples=60, deadline=None)
@given(
    n_pts=st.integers(2, 10),
    n_axes=st.integers(1, 4),
    seed=st.integers(0, 2**32 - 1),
    model=st.sampled_from(["bspline", "paper-literal"]),
)
def test_batched_builder_matches_scipy(n_pts: int, n_axes: int, seed: int, model: str) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-200, 200, size=(n_pts, n_axes))
    H = rng.uniform(0.05, 5.0, size=(5, n_pts - 1))
    coeffs, widths = batch_coefficients(q, H, model)
    for row in range(H.shape[0]):
        ref = build_trajectory(q, H[row], model)
        scale = np.abs(ref.coeffs).max()
        err = np.abs(coeffs[:, row] - ref.coeffs).max() / scale
        assert err < 1e-9, f"row {row}: relative coefficient error {err}"
        assert np.allclose(widths[row], ref.widths, rtol=1e-12, atol=0)


def test_batched_builder_is_fast() -> None:
    from sw.check import limit_ratios, required_scale

    rng = np.random.default_rng(0)
    H = rng.uniform(0.5, 4.0, size=(100, 7))
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(10):
            c, w = batch_coefficients(WAYPOINTS_DEG, H)
            required_scale(limit_ratios((c, w), [90, 85, 90], [35, 30, 65], [50, 50, 45]))
        best = min(best, (time.perf_counter() - t0) / 1000)
    assert best < 50e-6, f"{best * 1e6:.1f} µs per individual (target ≤ 50 µs)"
