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
jerk (velocity + acceleration + jerk, reversal to reversal)
    The reversal construction again, but each stretch is bounded by the minimum time of a
    *jerk-limited* motion from v = 0 to v = 0 with the accelerations at both ends free (and
    a = 0 where the end is a ``stop`` waypoint): :func:`reversal_to_reversal_vaj`. This is the
    tightest bound here and the one the issue's "14.043 s" is: on the paper's case it gives
    9.0015 / 8.9496 / 14.0429 s. J's per-axis optima meet it to 2e-6 s on x and y; on z
    (14.0635 s) the coupling of the end accelerations between stretches costs 0.02 s.

    Why a *rest-to-rest* (v = a = 0) move per reversal stretch is **not** a bound: at a reversal
    the velocity is 0 but the acceleration need not be (the optimum turns z round at 195° with
    a = −65 °/s²). Those sums (9.68 / 10.08 / 17.67 s) exceed the jerk-optimal results.

    Validity, for any C2 trajectory x(t) with |v| ≤ vmax, |a| ≤ amax, |j| ≤ jmax through the
    waypoints (treated separately between consecutive ``stop`` waypoints, which are at rest):

    1. Let r_1 < … < r_{m-1} be the reversal waypoints (local extrema of the sequence) and
       τ_0 = t_0. Greedily pick τ_k as a time where x attains its extremum (max at a local-max
       waypoint) over [τ_{k-1}, t_{r_k + 1}]. That interval contains t_{r_k}, so
       |x(τ_k) − x(τ_{k-1})| ≥ |q_{r_k} − q_{r_{k-1}}|; both ends of the interval are strictly
       on the other side of q_{r_k}, so τ_k is interior, hence v(τ_k) = 0 and τ_{k-1} < τ_k.
       τ_m is the final (rest) time.
    2. On [τ_{k-1}, τ_k] the motion goes from v = 0 to v = 0 (a in [−amax, amax], or 0 at a
       stop) over a distance D_k ≥ d_k. The set of distances reachable in a given time from a
       convex, sign-symmetric set of start states to such an end set is a symmetric interval
       (linear dynamics, convex limits), so the minimum time is non-decreasing in the distance:
       the stretch takes at least ``reversal_to_reversal_vaj(d_k)``.
    3. The end accelerations of neighbouring stretches are coupled in reality; minimising each
       independently only loosens the bound.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "BoundViolation",
    "assert_not_below",
    "distance_bound",
    "jerk_reversal_bound",
    "lower_bound",
    "rest_to_rest_va",
    "rest_to_rest_vaj",
    "reversal_bound",
    "reversal_stretches",
    "reversal_to_reversal_vaj",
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


def _half_profile(vp: float, amax: float, jmax: float, at_rest: bool) -> tuple[float, float]:
    """Fastest rise from v = 0 to a velocity peak ``vp`` (a = 0 there): (time [s], distance).

    ``at_rest``: the rise starts with a = 0 (a jerk ramp to amax first). Otherwise it starts at
    whatever acceleration is best: at amax, or at ``sqrt(2 jmax vp)`` when the peak is too low
    to reach amax, then rounds off to a = 0 at the peak in ``a / jmax``. The fall after the peak
    is the time mirror of a rise, so one function serves both sides.
    """
    a, j = amax, jmax
    if at_rest:
        t = a / j + vp / a if vp * j >= a * a else 2.0 * math.sqrt(vp / j)
        return t, 0.5 * vp * t  # velocity is point-symmetric about (t/2, vp/2)
    if vp * 2.0 * j >= a * a:
        t1 = vp / a - a / (2.0 * j)  # at amax before rounding off
        return vp / a + a / (2.0 * j), 0.5 * a * t1 * t1 + a * a * t1 / j + a**3 / (3.0 * j * j)
    a0 = math.sqrt(2.0 * j * vp)
    return a0 / j, a0**3 / (3.0 * j * j)


def reversal_to_reversal_vaj(
    distance: float,
    vmax: float,
    amax: float,
    jmax: float,
    start_at_rest: bool = False,
    end_at_rest: bool = False,
) -> float:
    """Minimum time [s] of a v/a/j-limited move of ``distance`` from v = 0 to v = 0.

    The accelerations at both ends are free (within ±amax), as at a direction reversal, unless
    ``start_at_rest`` / ``end_at_rest`` demand a = 0 there (a ``stop`` waypoint). With both at
    rest this equals :func:`rest_to_rest_vaj`.

    The profile is bang-bang: the fastest rise to a velocity peak, a cruise at vmax when the
    distance allows, the fastest fall. The peak below vmax is found by bisection on the
    (monotone) distance, to 1e-15 relative. ``tests/test_bounds.py`` checks the result against
    ruckig's time-optimal motions minimised over the end accelerations.
    """
    d = abs(float(distance))
    if d == 0.0:
        return 0.0
    v, a, j = float(vmax), float(amax), float(jmax)
    t0, d0 = _half_profile(v, a, j, start_at_rest)
    t1, d1 = _half_profile(v, a, j, end_at_rest)
    if d0 + d1 <= d:  # cruise at vmax for the rest
        return t0 + t1 + (d - d0 - d1) / v
    lo, hi = 0.0, v
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        covered = (_half_profile(mid, a, j, start_at_rest)[1]
                   + _half_profile(mid, a, j, end_at_rest)[1])
        if covered < d:
            lo = mid
        else:
            hi = mid
    # ``lo`` covers slightly less than d, so its time is a bound from below (never above).
    return _half_profile(lo, a, j, start_at_rest)[0] + _half_profile(lo, a, j, end_at_rest)[0]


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


def _stop_pieces(n: int, kinds: Sequence[str] | None) -> list[tuple[int, int]]:
    stops = [0, n - 1] if kinds is None else [i for i, k in enumerate(kinds) if k == "stop"]
    return list(itertools.pairwise(sorted({0, n - 1, *stops})))


def jerk_reversal_bound(
    q: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
    kinds: Sequence[str] | None = None,
) -> np.ndarray:
    """Per-axis jerk-limited reversal-to-reversal bound [s], shape (n_axes,).

    Between consecutive ``stop`` waypoints (default: only the ends stop), the waypoints are
    split at direction reversals; each stretch contributes :func:`reversal_to_reversal_vaj` of
    its distance, at rest (a = 0) where it starts or ends at a stop, with free acceleration at
    a reversal. The module docstring proves it is a bound for any C2 trajectory.
    ``kinds`` must only be given for trajectories that do hold v = a = 0 at those waypoints.
    """
    q = _as_points(q)
    lim = [np.broadcast_to(np.asarray(x, float), (q.shape[1],)) for x in (vmax, amax, jmax)]
    total = np.zeros(q.shape[1])
    for s0, s1 in _stop_pieces(q.shape[0], kinds):
        for ax in range(q.shape[1]):
            parts = reversal_stretches(q[s0 : s1 + 1, ax])
            for k, d in enumerate(parts):
                total[ax] += reversal_to_reversal_vaj(
                    d, lim[0][ax], lim[1][ax], lim[2][ax],
                    start_at_rest=k == 0, end_at_rest=k == len(parts) - 1,
                )
    return total


def lower_bound(
    q: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
    kinds: Sequence[str] | None = None,
) -> dict[str, np.ndarray]:
    """All per-axis bounds [s]: ``{"distance", "reversal", "stop", "jerk", "best"}``, each
    (n_axes,).

    ``best`` is their elementwise max (in practice ``jerk``, which dominates the others). For a
    synchronised plan the bound is ``best.max()``. Only pass ``kinds`` for trajectories that
    honour the interior ``stop`` waypoints (the jerk-optimal planner; splines pass through).
    """
    b = {
        "distance": distance_bound(q, vmax),
        "reversal": reversal_bound(q, vmax, amax),
        "stop": stop_bound(q, vmax, amax, jmax, kinds),
        "jerk": jerk_reversal_bound(q, vmax, amax, jmax, kinds),
    }
    b["best"] = np.maximum.reduce([b["distance"], b["reversal"], b["stop"], b["jerk"]])
    return b


def assert_not_below(total_s: float, bound_s: float, what: str = "plan") -> None:
    """Raise :class:`BoundViolation` when ``total_s`` lies below ``bound_s`` (beyond rounding)."""
    if total_s < bound_s * (1.0 - _REL_SLACK):
        raise BoundViolation(
            f"{what}: total {total_s:.6f} s lies below the lower bound {bound_s:.6f} s; "
            "the model, the checker or the planner is wrong"
        )
