"""The exact constraint check of any cubic trajectory: closed-form maxima, no sampling.

On a cubic piece ``p(s) = c0 s^3 + c1 s^2 + c2 s + c3`` (PPoly order, local time s in [0, w]):

- jerk ``6 c0`` is constant, so max |j| = 6 |c0|;
- acceleration ``6 c0 s + 2 c1`` is linear, so max |a| is at one of the two piece ends;
- velocity ``3 c0 s^2 + 2 c1 s + c2`` is a parabola, so max |v| is at a piece end or at its
  vertex ``s* = -c1 / (3 c0)`` when that lies inside the piece, where ``v = c2 - c1^2 / (3 c0)``.

Everything here works on :class:`~sw.trajectory.PiecewiseCubic` and on batched coefficient
arrays of shape ``(4, *batch, n_pieces, n_axes)`` alike. Ratios are max |·| / limit per axis in
the order (v, a, j); a shape is feasible when every ratio ≤ 1 (+ a tolerance), and running it
``c = max(r_v, sqrt(r_a), cbrt(r_j))`` times slower makes it exactly feasible (v ∝ 1/c,
a ∝ 1/c², j ∝ 1/c³).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sw.trajectory import PiecewiseCubic

__all__ = [
    "JUMP_TOL",
    "RATIO_TOL",
    "WAYPOINT_TOL",
    "CheckReport",
    "check_trajectory",
    "continuity_jumps",
    "limit_ratios",
    "max_abs",
    "piece_maxima",
    "required_scale",
    "waypoint_error",
]

RATIO_TOL = 1e-6
"""Relative slack allowed on a limit ratio (floating-point noise of the scaling itself)."""
WAYPOINT_TOL = 1e-9
"""Allowed waypoint miss [axis unit], and allowed position jump at a break."""
JUMP_TOL = 1e-6
"""Allowed velocity / acceleration jump at a break, relative to vmax / amax.

A velocity jump means unbounded acceleration and an acceleration jump unbounded jerk, so a
trajectory with either is infeasible whatever its per-piece maxima (the paper-literal model)."""


def piece_maxima(coeffs: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Max |v|, |a|, |j| on every piece, in closed form.

    Parameters
    ----------
    coeffs : ndarray, shape (4, *batch, n_pieces, n_axes)
        PPoly-convention coefficients [unit / s^(3-k)].
    widths : ndarray, shape (*batch, n_pieces)
        Piece durations [s].

    Returns
    -------
    ndarray, shape (*batch, n_pieces, n_axes, 3)
        Per piece and axis: max |velocity| [unit/s], |acceleration| [unit/s²], |jerk| [unit/s³].
    """
    c0, c1, c2 = coeffs[0], coeffs[1], coeffs[2]
    w = np.asarray(widths, dtype=float)[..., None]
    jerk = 6.0 * np.abs(c0)
    acc = np.maximum(np.abs(2.0 * c1), np.abs(6.0 * c0 * w + 2.0 * c1))
    v_end = 3.0 * c0 * w * w + 2.0 * c1 * w + c2
    vel = np.maximum(np.abs(c2), np.abs(v_end))
    with np.errstate(divide="ignore", invalid="ignore"):
        s_star = -c1 / (3.0 * c0)
        v_star = c2 - c1 * c1 / (3.0 * c0)
    inside = (c0 != 0) & (s_star > 0) & (s_star < w)
    vel = np.where(inside, np.maximum(vel, np.abs(np.where(inside, v_star, 0.0))), vel)
    return np.stack([vel, acc, jerk], axis=-1)


def max_abs(coeffs: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Max |v|, |a|, |j| over all pieces: shape (*batch, n_axes, 3); see :func:`piece_maxima`."""
    return piece_maxima(coeffs, widths).max(axis=-3)


def _limits(vmax: np.ndarray, amax: np.ndarray, jmax: np.ndarray) -> np.ndarray:
    return np.stack([np.asarray(vmax, float), np.asarray(amax, float), np.asarray(jmax, float)], -1)


def limit_ratios(
    traj: PiecewiseCubic | tuple[np.ndarray, np.ndarray],
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
) -> np.ndarray:
    """Per-axis ratios max|v|/vmax, max|a|/amax, max|j|/jmax.

    Parameters
    ----------
    traj : PiecewiseCubic or (coeffs, widths)
        A trajectory, or batched coefficients ``(4, *batch, n_pieces, n_axes)`` with widths
        ``(*batch, n_pieces)``.
    vmax, amax, jmax : ndarray, shape (n_axes,)
        Limits [unit/s], [unit/s²], [unit/s³].

    Returns
    -------
    ndarray, shape (*batch, n_axes, 3)
    """
    if isinstance(traj, PiecewiseCubic):
        coeffs, widths = traj.coeffs, traj.widths
    else:
        coeffs, widths = traj
    return max_abs(coeffs, widths) / _limits(vmax, amax, jmax)


def required_scale(ratios: np.ndarray) -> np.ndarray:
    """Minimal time scale c making a shape feasible: max over axes of (r_v, √r_a, ∛r_j).

    ``ratios`` has shape (*batch, n_axes, 3); the result has shape ``batch`` (a float for a
    single trajectory). c < 1 means the shape may run faster.
    """
    r = np.asarray(ratios, dtype=float)
    per = np.stack([r[..., 0], np.sqrt(r[..., 1]), np.cbrt(r[..., 2])], axis=-1)
    return per.max(axis=(-2, -1))


def waypoint_error(traj: PiecewiseCubic, waypoints: np.ndarray) -> float:
    """Largest |position − waypoint| at the knot times [axis unit]."""
    q = np.asarray(waypoints, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    if q.shape[0] != traj.knot_times.size:
        raise ValueError(
            f"Trajectory has {traj.knot_times.size} knot times but {q.shape[0]} waypoints"
        )
    # Evaluate from the left of each piece by its own polynomial so the last knot is defined.
    idx = np.clip(np.searchsorted(traj.breaks, traj.knot_times, side="right") - 1, 0,
                  traj.n_pieces - 1)
    s = traj.knot_times - traj.breaks[idx]
    c = traj.coeffs[:, idx]
    pos = ((c[0] * s[:, None] + c[1]) * s[:, None] + c[2]) * s[:, None] + c[3]
    return float(np.max(np.abs(pos - q)))


def continuity_jumps(traj: PiecewiseCubic) -> np.ndarray:
    """Jumps of position, velocity and acceleration at every interior break.

    Returns
    -------
    ndarray, shape (n_pieces - 1, n_axes, 3)
        |left limit − right limit| of (position [unit], velocity [unit/s], acceleration [unit/s²]).
    """
    c = traj.coeffs
    w = traj.widths[:-1, None]
    c0, c1, c2, c3 = c[0, :-1], c[1, :-1], c[2, :-1], c[3, :-1]
    left = np.stack(
        [((c0 * w + c1) * w + c2) * w + c3, (3 * c0 * w + 2 * c1) * w + c2, 6 * c0 * w + 2 * c1],
        axis=-1,
    )
    right = np.stack([c[3, 1:], c[2, 1:], 2 * c[1, 1:]], axis=-1)
    return np.abs(left - right)


@dataclass(frozen=True)
class CheckReport:
    """What the exact check found for one trajectory.

    Attributes
    ----------
    ratios : ndarray, shape (n_axes, 3)
        max|v|/vmax, max|a|/amax, max|j|/jmax per axis.
    waypoint_error : float
        Largest waypoint miss [axis unit].
    max_jump : ndarray, shape (3,)
        Largest jump of position [unit], velocity / vmax and acceleration / amax at any
        interior break, over all axes.
    """

    ratios: np.ndarray
    waypoint_error: float
    max_jump: np.ndarray

    @property
    def continuous(self) -> bool:
        """C2 at every break: position within WAYPOINT_TOL, v and a within JUMP_TOL."""
        j = self.max_jump
        return bool(j[0] <= WAYPOINT_TOL and j[1] <= JUMP_TOL and j[2] <= JUMP_TOL)

    @property
    def max_ratio(self) -> dict[str, float]:
        """Worst ratio over all axes for v, a and j."""
        worst = self.ratios.max(axis=0)
        return {"v": float(worst[0]), "a": float(worst[1]), "j": float(worst[2])}

    @property
    def feasible(self) -> bool:
        """Limits held (:data:`RATIO_TOL`), waypoints hit (:data:`WAYPOINT_TOL`), C2 continuous."""
        return bool(
            np.all(self.ratios <= 1.0 + RATIO_TOL)
            and self.waypoint_error <= WAYPOINT_TOL
            and self.continuous
        )


def check_trajectory(
    traj: PiecewiseCubic,
    waypoints: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
) -> CheckReport:
    """Exact check of ``traj`` against the limits and the waypoints (see :class:`CheckReport`)."""
    jumps = continuity_jumps(traj)  # (n_breaks, n_axes, 3)
    if jumps.size:
        scale = np.stack([np.ones_like(np.asarray(vmax, float)), np.asarray(vmax, float),
                          np.asarray(amax, float)], axis=-1)
        max_jump = (jumps / scale).max(axis=(0, 1))
    else:
        max_jump = np.zeros(3)
    return CheckReport(
        ratios=limit_ratios(traj, vmax, amax, jmax),
        waypoint_error=waypoint_error(traj, waypoints),
        max_jump=max_jump,
    )
