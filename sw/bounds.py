"""Lower bounds on the total time of any trajectory through the waypoints within the limits.

Every planner's result is reported beside these; a result below one is a bug (in the model, the
checker or the planner), so :func:`assert_not_below` raises.

Bounds, per axis (for ``sync`` the total must satisfy every axis, so the bound is their max):

distance
    ``Σ |Δq| / vmax``: no axis can travel faster than its velocity limit.
reversal (velocity + acceleration)
    Split the waypoint sequence at direction reversals. A C1 trajectory that must reach a local
    maximum waypoint and then come back down attains a maximum of its own in between, where
    v = 0; chaining these extrema (and the rest states at both ends) gives stretches that start
    and end at rest and cover at least the waypoint-to-waypoint distance. Each such stretch
    takes at least the time of a v/a-limited rest-to-rest move of that distance. The end
    accelerations at those interior extrema are free, so the jerk limit is not used here.
stop (jerk)
    Between two waypoints where v = a = 0 is demanded (``stop`` waypoints, always the first and
    the last), the time is at least that of a jerk-limited rest-to-rest move of the net
    distance, and at least the reversal bound of the stretch.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

__all__ = [
    "BoundViolation",
    "assert_not_below",
    "distance_bound",
    "lower_bound",
    "rest_to_rest_va",
    "rest_to_rest_vaj",
    "reversal_bound",
    "reversal_stretches",
    "stop_bound",
]

_REL_SLACK = 1e-9


class BoundViolation(AssertionError):
    """A reported total lies below a proven lower bound: a bug, never a result."""


def rest_to_rest_va(distance: float, vmax: float, amax: float) -> float:
    """Minimum time [s] of a rest-to-rest move of ``distance`` [unit], |v| ≤ vmax, |a| ≤ amax."""
    d = abs(float(distance))
    if d == 0.0:
        return 0.0
    if d >= vmax * vmax / amax:  # cruise phase reached
        return d / vmax + vmax / amax
    return 2.0 * float(np.sqrt(d / amax))


def rest_to_rest_vaj(distance: float, vmax: float, amax: float, jmax: float) -> float:
    """Minimum time [s] of a rest-to-rest (v = a = 0 at both ends) move under v, a and j limits.

    The classic symmetric double-S profile: jerk phases of ``amax / jmax``, constant acceleration
    when the velocity change needs it, cruise at ``vmax`` when the distance allows.
    """
    d = abs(float(distance))
    if d == 0.0:
        return 0.0
    v, a, j = float(vmax), float(amax), float(jmax)

    def accel_time(vp: float) -> float:
        """Time to go from rest to ``vp`` (and the same to come back)."""
        return a / j + vp / a if vp * j >= a * a else 2.0 * float(np.sqrt(vp / j))

    ta = accel_time(v)
    if d >= v * ta:  # reaches vmax: accelerate, cruise, decelerate
        return ta + d / v
    # Peak velocity below vmax; with amax reached, d = vp (a/j + vp/a).
    vp = 0.5 * a * (-a / j + float(np.sqrt((a / j) ** 2 + 4.0 * d / a)))
    if vp * j >= a * a:
        return 2.0 * accel_time(vp)
    return 4.0 * float(np.cbrt(d / (2.0 * j)))


def _as_points(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q[:, None] if q.ndim == 1 else q


def reversal_stretches(q_axis: np.ndarray) -> list[float]:
    """Distances [unit] of the monotone stretches of one axis, split at direction reversals."""
    q = np.asarray(q_axis, dtype=float)
    d = np.diff(q)
    d = d[d != 0.0]
    if d.size == 0:
        return []
    out: list[float] = []
    acc = 0.0
    sign = np.sign(d[0])
    for step in d:
        if np.sign(step) != sign:
            out.append(abs(acc))
            acc, sign = 0.0, np.sign(step)
        acc += step
    out.append(abs(acc))
    return out


def distance_bound(q: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Per-axis ``Σ|Δq| / vmax`` [s], shape (n_axes,)."""
    q = _as_points(q)
    return np.abs(np.diff(q, axis=0)).sum(axis=0) / np.asarray(vmax, dtype=float)


def reversal_bound(q: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> np.ndarray:
    """Per-axis stop-at-every-reversal v/a bound [s], shape (n_axes,)."""
    q = _as_points(q)
    vmax = np.broadcast_to(np.asarray(vmax, float), (q.shape[1],))
    amax = np.broadcast_to(np.asarray(amax, float), (q.shape[1],))
    return np.array(
        [
            sum(rest_to_rest_va(d, vmax[a], amax[a]) for d in reversal_stretches(q[:, a]))
            for a in range(q.shape[1])
        ]
    )


def stop_bound(
    q: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
    kinds: Sequence[str] | None = None,
) -> np.ndarray:
    """Per-axis jerk-aware bound [s] over stretches between ``stop`` waypoints, shape (n_axes,).

    ``kinds`` gives ``"stop"`` or ``"via"`` per waypoint (default: only the ends stop). Each
    stretch contributes max(jerk-limited rest-to-rest time of its net distance, its reversal
    bound, its distance bound).
    """
    q = _as_points(q)
    n = q.shape[0]
    stops = [0, n - 1] if kinds is None else [i for i, k in enumerate(kinds) if k == "stop"]
    stops = sorted({0, n - 1, *stops})
    vmax, amax, jmax = (np.broadcast_to(np.asarray(x, float), (q.shape[1],))
                        for x in (vmax, amax, jmax))
    total = np.zeros(q.shape[1])
    for s0, s1 in itertools.pairwise(stops):
        part = q[s0 : s1 + 1]
        for a in range(q.shape[1]):
            jerk = rest_to_rest_vaj(part[-1, a] - part[0, a], vmax[a], amax[a], jmax[a])
            total[a] += max(
                jerk,
                reversal_bound(part[:, a], vmax[a], amax[a])[0],
                distance_bound(part[:, a], vmax[a])[0],
            )
    return total


def lower_bound(
    q: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
    kinds: Sequence[str] | None = None,
) -> dict[str, np.ndarray]:
    """All per-axis bounds [s]: ``{"distance", "reversal", "stop", "best"}``, each (n_axes,).

    ``best`` is their elementwise max. For a synchronised plan the bound is ``best.max()``.
    """
    b = {
        "distance": distance_bound(q, vmax),
        "reversal": reversal_bound(q, vmax, amax),
        "stop": stop_bound(q, vmax, amax, jmax, kinds),
    }
    b["best"] = np.maximum.reduce([b["distance"], b["reversal"], b["stop"]])
    return b


def assert_not_below(total_s: float, bound_s: float, what: str = "plan") -> None:
    """Raise :class:`BoundViolation` when ``total_s`` lies below ``bound_s`` (beyond rounding)."""
    if total_s < bound_s * (1.0 - _REL_SLACK):
        raise BoundViolation(
            f"{what}: total {total_s:.6f} s lies below the lower bound {bound_s:.6f} s; "
            "the model, the checker or the planner is wrong"
        )
