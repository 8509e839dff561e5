"""The trajectory models: waypoints and segment durations → a cubic trajectory in all axes.

Two models, named by a string everywhere (job files, planners, CLI):

``"bspline"`` (default)
    A C2 cubic B-spline that passes through waypoint ``i`` at ``t_i = h_0 + … + h_(i-1)`` with
    v = a = 0 at both ends. The two end conditions on each side need two extra degrees of freedom:
    two extra knots, at the middle of the first and of the last segment (for a single segment at
    1/3 and 2/3 of it, because both "middles" would coincide and lose C2 there). Built by
    :func:`scipy.interpolate.make_interp_spline` with these explicit knots and converted with
    :meth:`scipy.interpolate.PPoly.from_spline`.
``"paper-literal"``
    The paper read literally: a *uniform* cubic B-spline in the parameter u, control points chosen
    so it interpolates the waypoints at the integer u (and has zero u-velocity at both ends), and
    segment i run at ``u = (t - t_i) / h_i``. The shape does not depend on h; velocity and
    acceleration jump at every join where neighbouring h differ. It exists to show those jumps.

:func:`batch_coefficients` builds the same models for a whole population of duration vectors
at once (one batched dense solve; all axes share the matrix); it agrees with the scipy builder to
~1e-12 relative and is what the planners' fitness functions call.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly, make_interp_spline

from sw.trajectory import PiecewiseCubic

__all__ = [
    "DEFAULT_MODEL",
    "MODELS",
    "batch_coefficients",
    "bspline_breaks",
    "bspline_trajectory",
    "build_trajectory",
    "paper_literal_trajectory",
]

DEFAULT_MODEL = "bspline"
MODELS = ("bspline", "paper-literal")


def _check_model(model: str) -> None:
    if model not in MODELS:
        raise ValueError(f"Trajectory model must be one of {', '.join(MODELS)}, not {model!r}")


def _as_inputs(waypoints: np.ndarray, durations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(waypoints, dtype=float)
    h = np.asarray(durations, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    if q.ndim != 2 or q.shape[0] < 2:
        raise ValueError(f"Waypoints must have shape (n_points >= 2, n_axes), not {q.shape!r}")
    if h.shape != (q.shape[0] - 1,):
        raise ValueError(f"Durations must have shape ({q.shape[0] - 1},), not {h.shape!r}")
    if not np.all(np.isfinite(h) & (h > 0)):
        raise ValueError(f"Durations must be finite and positive [s], not {h!r}")
    return q, h


def _extra_fractions(n_segments: int) -> tuple[float, float]:
    """Where the two extra knots sit, as fractions of the first and last segment."""
    return (1.0 / 3.0, 2.0 / 3.0) if n_segments == 1 else (0.5, 0.5)


def bspline_breaks(durations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Piece boundaries of the default model and where the waypoints sit among them.

    Parameters
    ----------
    durations : ndarray, shape (..., n_segments)
        Segment durations h [s].

    Returns
    -------
    breaks : ndarray, shape (..., n_segments + 3)
        Piece boundaries [s]: the waypoint times plus the two extra knots.
    waypoint_index : ndarray of int, shape (n_segments + 1,)
        ``breaks[..., waypoint_index[i]]`` is the time of waypoint i.
    """
    h = np.asarray(durations, dtype=float)
    n = h.shape[-1]
    t = np.concatenate([np.zeros((*h.shape[:-1], 1)), np.cumsum(h, axis=-1)], axis=-1)
    f_first, f_last = _extra_fractions(n)
    e1 = t[..., :1] + f_first * h[..., :1]
    e2 = t[..., -2:-1] + f_last * h[..., -1:]
    if n == 1:
        breaks = np.concatenate([t[..., :1], e1, e2, t[..., 1:]], axis=-1)
        idx = np.array([0, 3])
    else:
        breaks = np.concatenate([t[..., :1], e1, t[..., 1:-1], e2, t[..., -1:]], axis=-1)
        idx = np.concatenate([[0], np.arange(2, n + 1), [n + 2]])
    return breaks, idx


def bspline_trajectory(waypoints: np.ndarray, durations: np.ndarray) -> PiecewiseCubic:
    """The default model, built by scipy: C2 cubic B-spline, v = a = 0 at both ends.

    Parameters
    ----------
    waypoints : ndarray, shape (n_points, n_axes)
        Taught positions [axis unit].
    durations : ndarray, shape (n_points - 1,)
        Segment durations h [s].
    """
    q, h = _as_inputs(waypoints, durations)
    breaks, idx = bspline_breaks(h)
    knots = np.concatenate([[breaks[0]] * 3, breaks, [breaks[-1]] * 3])
    zero = np.zeros(q.shape[1])
    rest = [(1, zero), (2, zero)]
    spl = make_interp_spline(breaks[idx], q, k=3, t=knots, bc_type=(rest, rest), axis=0)
    # from_spline converts one component at a time (scipy's documented recipe for vector
    # splines) and keeps the zero-width intervals of the repeated end knots: drop those.
    polys = [PPoly.from_spline((spl.t, spl.c[:, a], 3)) for a in range(q.shape[1])]
    keep = np.diff(polys[0].x) > 0
    coeffs = np.stack([p.c[:, keep] for p in polys], axis=-1)
    return PiecewiseCubic(breaks, coeffs, breaks[idx])


# Uniform cubic B-spline basis, rows = powers u^3, u^2, u^1, u^0; columns = V(i-1) .. V(i+2).
_UNIFORM_BASIS = np.array(
    [[-1.0, 3.0, -3.0, 1.0], [3.0, -6.0, 3.0, 0.0], [-3.0, 0.0, 3.0, 0.0], [1.0, 4.0, 1.0, 0.0]]
) / 6.0


def _paper_control_points(q: np.ndarray) -> np.ndarray:
    """Control points V(-1) .. V(m+1), shape (n_points + 2, n_axes), of the literal reading.

    Interpolation ``(V(i-1) + 4 V(i) + V(i+1)) / 6 = P_i`` at every waypoint plus zero velocity
    at both ends (``V(-1) = V(1)``, ``V(m+1) = V(m-1)``).
    """
    n = q.shape[0]
    a = np.zeros((n + 2, n + 2))
    rhs = np.zeros((n + 2, q.shape[1]))
    for i in range(n):
        a[i, i : i + 3] = (1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0)
        rhs[i] = q[i]
    a[n, [0, 2]] = (1.0, -1.0)
    a[n + 1, [n - 1, n + 1]] = (1.0, -1.0)
    return np.linalg.solve(a, rhs)


def _paper_u_coefficients(q: np.ndarray) -> np.ndarray:
    """Per-segment polynomial coefficients in u, shape (4, n_segments, n_axes), highest first."""
    v = _paper_control_points(q)
    n_seg = q.shape[0] - 1
    windows = np.stack([v[i : i + 4] for i in range(n_seg)])  # (n_seg, 4, n_axes)
    return np.einsum("kj,sja->ksa", _UNIFORM_BASIS, windows)


def paper_literal_trajectory(waypoints: np.ndarray, durations: np.ndarray) -> PiecewiseCubic:
    """The paper's model read literally: uniform in u, segment i stretched by h_i (only C0 in t).

    Parameters
    ----------
    waypoints : ndarray, shape (n_points, n_axes)
        Taught positions [axis unit].
    durations : ndarray, shape (n_points - 1,)
        Segment durations h [s].
    """
    q, h = _as_inputs(waypoints, durations)
    cu = _paper_u_coefficients(q)
    powers = h[None, :, None] ** -np.arange(3, -1, -1, dtype=float)[:, None, None]
    breaks = np.concatenate([[0.0], np.cumsum(h)])
    return PiecewiseCubic(breaks, cu * powers, breaks)


def build_trajectory(
    waypoints: np.ndarray, durations: np.ndarray, model: str = DEFAULT_MODEL
) -> PiecewiseCubic:
    """The trajectory of ``model`` (one of :data:`MODELS`) through ``waypoints``, ``durations``."""
    _check_model(model)
    if model == "bspline":
        return bspline_trajectory(waypoints, durations)
    return paper_literal_trajectory(waypoints, durations)


def _batch_bspline(q: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched default model by cubic Hermite unknowns (one dense solve per row, shared by axes).

    Each piece is the cubic Hermite interpolant of the positions p and velocities v at its two
    breaks, so position and velocity are continuous by construction. With v = 0 at both ends
    the unknowns are the interior velocities and the positions at the two extra breaks; the
    equations are acceleration continuity at every interior break and a = 0 at both ends.
    With a_start = 6 dp/w² − (4 v0 + 2 v1)/w and a_end = −6 dp/w² + (2 v0 + 4 v1)/w per piece.
    """
    pop = H.shape[0]
    breaks, idx = bspline_breaks(H)
    w = np.diff(breaks, axis=1)  # (pop, n_pc)
    n_pc = w.shape[1]
    n_br = n_pc + 1
    extra = np.setdiff1d(np.arange(n_br), idx)  # the two breaks whose position is unknown
    iw = 1.0 / w
    iw2 = iw * iw
    # equation rows: acceleration continuity at interior breaks k, then a(0) = 0, a(T) = 0
    V = np.zeros((pop, n_pc + 1, n_br))  # coefficients of the break velocities
    G = np.zeros((pop, n_pc + 1, n_br))  # coefficients of the break positions
    r = np.arange(n_pc - 1)
    k = r + 1
    V[:, r, k - 1] = 2.0 * iw[:, k - 1]
    V[:, r, k] = 4.0 * (iw[:, k - 1] + iw[:, k])
    V[:, r, k + 1] = 2.0 * iw[:, k]
    G[:, r, k - 1] = 6.0 * iw2[:, k - 1]
    G[:, r, k] = 6.0 * (iw2[:, k] - iw2[:, k - 1])
    G[:, r, k + 1] = -6.0 * iw2[:, k]
    s, e = n_pc - 1, n_pc
    V[:, s, 0], V[:, s, 1] = -4.0 * iw[:, 0], -2.0 * iw[:, 0]
    G[:, s, 0], G[:, s, 1] = -6.0 * iw2[:, 0], 6.0 * iw2[:, 0]
    V[:, e, n_br - 2], V[:, e, n_br - 1] = 2.0 * iw[:, -1], 4.0 * iw[:, -1]
    G[:, e, n_br - 2], G[:, e, n_br - 1] = 6.0 * iw2[:, -1], -6.0 * iw2[:, -1]
    A = np.concatenate([V[:, :, 1:-1], G[:, :, extra]], axis=2)  # v_0 = v_end = 0 eliminated
    B = -(G[:, :, idx] @ q)
    x = np.linalg.solve(A, B)  # (pop, n_pc + 1, n_ax)
    vel = np.zeros((pop, n_br, q.shape[1]))
    vel[:, 1:-1] = x[:, : n_br - 2]
    pos = np.empty((pop, n_br, q.shape[1]))
    pos[:, idx] = q
    pos[:, extra] = x[:, n_br - 2 :]
    dp = pos[:, 1:] - pos[:, :-1]
    v0, v1 = vel[:, :-1], vel[:, 1:]
    wi = iw[:, :, None]
    coeffs = np.stack(
        [
            -2.0 * dp * wi**3 + (v0 + v1) * wi**2,
            3.0 * dp * wi**2 - (2.0 * v0 + v1) * wi,
            v0,
            pos[:, :-1],
        ]
    )
    return coeffs, w


def batch_coefficients(
    waypoints: np.ndarray, H: np.ndarray, model: str = DEFAULT_MODEL
) -> tuple[np.ndarray, np.ndarray]:
    """Cubic pieces of ``model`` for every row of ``H`` at once.

    Parameters
    ----------
    waypoints : ndarray, shape (n_points, n_axes)
        Taught positions [axis unit].
    H : ndarray, shape (pop, n_points - 1)
        Segment durations [s], one duration vector a row; every entry finite and positive.
    model : str
        One of :data:`MODELS`.

    Returns
    -------
    coeffs : ndarray, shape (4, pop, n_pieces, n_axes)
        PPoly-convention coefficients (highest power first, local time) [unit / s^(3-k)].
    widths : ndarray, shape (pop, n_pieces)
        Piece durations [s].
    """
    _check_model(model)
    q = np.asarray(waypoints, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    H = np.atleast_2d(np.asarray(H, dtype=float))
    if H.shape[1] != q.shape[0] - 1:
        raise ValueError(f"H must have shape (pop, {q.shape[0] - 1}), not {H.shape!r}")
    if model == "bspline":
        return _batch_bspline(q, H)
    cu = _paper_u_coefficients(q)  # (4, n_seg, n_ax)
    powers = H[None, :, :] ** -np.arange(3, -1, -1, dtype=float)[:, None, None]
    return cu[:, None] * powers[..., None], H.copy()
