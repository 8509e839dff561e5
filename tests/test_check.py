"""The exact checker: hand-computed maxima, agreement with dense sampling, the scaling law."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sw.check import (
    check_trajectory,
    continuity_jumps,
    limit_ratios,
    max_abs,
    piece_maxima,
    required_scale,
    waypoint_error,
)
from sw.spline import build_trajectory
from sw.trajectory import PiecewiseCubic
from tests.plan_case import AMAX, JMAX, VMAX, WAYPOINTS_DEG


def test_hand_computed_piece_with_velocity_vertex() -> None:
    # p(s) = s^3 - 3 s^2 on [0, 2]: v = 3s^2 - 6s (ends 0, 0; vertex s=1: -3),
    # a = 6s - 6 (ends -6, +6), j = 6.
    coeffs = np.array([1.0, -3.0, 0.0, 0.0]).reshape(4, 1, 1)
    m = piece_maxima(coeffs, np.array([2.0]))[0, 0]
    assert m.tolist() == pytest.approx([3.0, 6.0, 6.0]), m


def test_hand_computed_piece_vertex_outside() -> None:
    # p(s) = s^3 on [0, 1]: v = 3 s^2 (vertex at 0, max 3 at the end), a max 6, j 6.
    coeffs = np.array([1.0, 0.0, 0.0, 0.0]).reshape(4, 1, 1)
    m = piece_maxima(coeffs, np.array([1.0]))[0, 0]
    assert m.tolist() == pytest.approx([3.0, 6.0, 6.0]), m
    # p(s) = -2 s^2 + 5 s on [0, 1] (no cubic term): v = -4 s + 5, a = -4, j = 0
    coeffs = np.array([0.0, -2.0, 5.0, 1.0]).reshape(4, 1, 1)
    m = piece_maxima(coeffs, np.array([1.0]))[0, 0]
    assert m.tolist() == pytest.approx([5.0, 4.0, 0.0]), m


def _sampled_max(traj: PiecewiseCubic, per_piece: int = 2001) -> np.ndarray:
    """Dense sampling of |v|, |a|, |j| (piece ends included), shape (n_axes, 3)."""
    out = np.zeros((traj.n_axes, 3))
    for i in range(traj.n_pieces):
        s = np.linspace(0.0, traj.widths[i], per_piece)[:, None]
        c = traj.coeffs[:, i]
        v = 3 * c[0] * s**2 + 2 * c[1] * s + c[2]
        a = 6 * c[0] * s + 2 * c[1]
        j = np.broadcast_to(6 * c[0], v.shape)
        out = np.maximum(out, np.stack([np.abs(x).max(axis=0) for x in (v, a, j)], axis=-1))
    return out


@settings(max_examples=60, deadline=None)
@given(
    n_pts=st.integers(2, 9),
    n_axes=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
    model=st.sampled_from(["bspline", "paper-literal"]),
)
def test_exact_agrees_with_dense_sampling(n_pts: int, n_axes: int, seed: int, model: str) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-150, 150, size=(n_pts, n_axes))
    h = rng.uniform(0.1, 4.0, size=n_pts - 1)
    traj = build_trajectory(q, h, model)
    exact = max_abs(traj.coeffs, traj.widths)
    sampled = _sampled_max(traj)
    scale = exact.max(axis=0) + 1e-12
    # never below sampling ...
    assert np.all(exact >= sampled - 1e-9 * scale), f"exact {exact} < sampled {sampled}"
    # ... and sampling converges to it (the vertex error is O(step^2))
    assert np.all(exact - sampled <= 1e-5 * scale), f"exact {exact} vs sampled {sampled}"
    # independent path: scipy's own derivatives on a dense grid
    t = np.linspace(0, traj.duration, 20001)[:-1]
    for d in (1, 2):
        scipy_max = np.nanmax(np.abs(traj.evaluate(t, d)), axis=0)
        assert np.all(exact[:, d - 1] >= scipy_max - 1e-9 * scale[d - 1]), (d, exact, scipy_max)


@settings(max_examples=30, deadline=None)
@given(c=st.floats(0.2, 5.0), seed=st.integers(0, 1000))
def test_scaling_law(c: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.5, 3.0, 7)
    traj = build_trajectory(WAYPOINTS_DEG, h)
    r = limit_ratios(traj, VMAX, AMAX, JMAX)
    rs = limit_ratios(traj.scaled(c), VMAX, AMAX, JMAX)
    expected = r / np.array([c, c**2, c**3])
    assert np.allclose(rs, expected, rtol=1e-9), (rs, expected)
    # c* makes the tightest ratio exactly 1 and none above
    cs = required_scale(r)
    rc = limit_ratios(traj.scaled(cs), VMAX, AMAX, JMAX)
    assert rc.max() <= 1 + 1e-9 and rc.max() >= 1 - 1e-9, rc
    # the same shape rebuilt from scaled durations gives the same ratios (model is scale-covariant)
    rb = limit_ratios(build_trajectory(WAYPOINTS_DEG, h * cs), VMAX, AMAX, JMAX)
    assert np.allclose(rb, rc, rtol=1e-9), (rb, rc)


def test_required_scale_formula() -> None:
    r = np.array([[[0.5, 4.0, 8.0]], [[3.0, 1.0, 1.0]]])  # (batch 2, 1 axis, 3)
    assert required_scale(r).tolist() == pytest.approx([2.0, 3.0])


def test_continuity_and_waypoint_checks_detect_faults() -> None:
    traj = build_trajectory(WAYPOINTS_DEG, np.full(7, 2.0))
    c = traj.coeffs.copy()
    c[2, 3, 1] += 0.5  # velocity jump at the start of piece 3, axis 1
    bad = PiecewiseCubic(traj.breaks, c, traj.knot_times)
    j = continuity_jumps(bad)
    assert j[2, 1, 1] > 0.49 and j[2, 1, 0] < 1e-9, j[2, 1]
    rep_jump = check_trajectory(bad, WAYPOINTS_DEG, VMAX * 100, AMAX * 100, JMAX * 100)
    assert not rep_jump.continuous and not rep_jump.feasible, rep_jump.max_jump
    assert rep_jump.max_jump[1] == pytest.approx(0.5 / (VMAX[1] * 100), rel=1e-6)
    moved = WAYPOINTS_DEG.copy()
    moved[4, 2] += 1e-6
    assert waypoint_error(traj, moved) == pytest.approx(1e-6, rel=1e-3)
    rep = check_trajectory(traj, moved, VMAX * 100, AMAX * 100, JMAX * 100)
    assert not rep.feasible and rep.ratios.max() < 1, rep


def test_check_report_on_a_feasible_trajectory() -> None:
    traj = build_trajectory(WAYPOINTS_DEG, np.full(7, 2.0))
    c = required_scale(limit_ratios(traj, VMAX, AMAX, JMAX))
    rep = check_trajectory(traj.scaled(float(c)), WAYPOINTS_DEG, VMAX, AMAX, JMAX)
    assert rep.feasible, rep
    assert max(rep.max_ratio.values()) == pytest.approx(1.0, abs=1e-9)
