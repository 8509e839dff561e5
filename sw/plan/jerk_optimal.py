"""``jerk-optimal``: a jerk-limited, time-optimal trajectory through the taught points.

Beyond the spline: instead of one cubic B-spline whose segment times are optimised, the
trajectory is a chain of ruckig's time-optimal state-to-state motions, one per pair of
consecutive waypoints, each piecewise constant in jerk (so exactly a sequence of cubic pieces,
continuous in position, velocity and acceleration). What is optimised is the state (v, a) in
which the trajectory passes each ``via`` waypoint; ``stop`` waypoints (always the first and the
last) are passed at rest. With several axes, every segment is time-synchronised, so all axes
pass each waypoint at the same instant (one time base, as the fabric executes it). Per-axis
planning is this planner on a one-axis problem.

The search is in :mod:`sw.plan.jerk_search`, the motions and their exact cubic pieces in
:mod:`sw.plan.jerk_chain`; ``docs/jerk-optimal.md`` has the formulation and measured results.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sw.plan.jerk_chain import SegmentSolver, build_chain
from sw.plan.jerk_search import search_axis, search_sync
from sw.trajectory import PiecewiseCubic

__all__ = ["SYNC_ITERATIONS", "SYNC_STARTS", "JerkPlan", "plan_jerk_limited", "plan_jerk_optimal"]

SYNC_ITERATIONS = 700
"""Default DP rounds of the synchronised search, all starts and the polish together (about
520,000 ruckig solves, 2–4 s on the paper's case)."""

SYNC_STARTS = 4
"""Independent searches from rest before the best one is polished."""

TICK_ITERATIONS = 150
"""DP rounds re-tuning the states once every segment is rounded to whole ticks."""


@dataclass
class JerkPlan:
    """A planned jerk-limited trajectory.

    Attributes
    ----------
    trajectory : PiecewiseCubic
        Cubic pieces (jerk constant on each), C2, from rest to rest; ``knot_times`` are the
        common waypoint times [s].
    durations : ndarray, shape (n_waypoints - 1,)
        Segment (waypoint-to-waypoint) durations [s].
    vel, acc : ndarray, shape (n_waypoints, n_axes)
        Pass-through velocity [unit/s] and acceleration [unit/s²] at every waypoint.
    evaluations : int
        Ruckig state-to-state solves spent.
    history : list of (best_total_s, best_total_s)
        Best total after every search round (pairs, like the GA histories).
    notes : dict
        Search parameters and timings.
    """

    trajectory: PiecewiseCubic
    durations: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    evaluations: int
    history: list[tuple[float, float]] = field(default_factory=list)
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def total_s(self) -> float:
        """Total time [s]."""
        return self.trajectory.duration


def _validate(waypoints: Any, vmax: Any, amax: Any, jmax: Any, kinds: Sequence[str] | None,
              tick_hz: float | None) -> tuple[np.ndarray, tuple[np.ndarray, ...], np.ndarray]:
    q = np.asarray(waypoints, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    if q.ndim != 2 or q.shape[0] < 2 or q.shape[1] < 1:
        raise ValueError(f"Waypoints must have shape (n_waypoints ≥ 2, n_axes ≥ 1), "
                         f"not {np.shape(waypoints)!r}")
    if not np.all(np.isfinite(q)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(q))[0])
        raise ValueError(f"Waypoint {bad[0]} axis {bad[1]} must be finite, "
                         f"not {float(q[bad])!r}")
    limits = []
    for name, lim in (("max_velocity", vmax), ("max_acceleration", amax), ("max_jerk", jmax)):
        arr = np.broadcast_to(np.asarray(lim, dtype=float), (q.shape[1],)).copy()
        for i, x in enumerate(arr.tolist()):
            if not (math.isfinite(x) and x > 0):
                raise ValueError(f"Axis {i} {name} must be a positive finite number, not {x!r}")
        limits.append(arr)
    n = q.shape[0]
    if kinds is None:
        kinds = ["stop"] + ["via"] * (n - 2) + ["stop"]
    kinds = list(kinds)
    if len(kinds) != n:
        raise ValueError(f"Waypoint kinds must give one kind per waypoint ({n}), "
                         f"not {len(kinds)}")
    for i, k in enumerate(kinds):
        if k not in ("stop", "via"):
            raise ValueError(f"Waypoint {i} kind must be 'stop' or 'via', not {k!r}")
    if kinds[0] != "stop" or kinds[-1] != "stop":
        raise ValueError(f"The first and last waypoints must be 'stop' (a trajectory starts and "
                         f"ends at rest), not {kinds[0]!r} and {kinds[-1]!r}")
    if tick_hz is not None and not (isinstance(tick_hz, int | float) and math.isfinite(tick_hz)
                                    and tick_hz > 0):
        raise ValueError(f"Tick rate must be a positive number [Hz], not {tick_hz!r}")
    return q, tuple(limits), np.array([k == "stop" for k in kinds])


def plan_jerk_limited(
    waypoints: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
    jmax: np.ndarray,
    *,
    kinds: Sequence[str] | None = None,
    seed: int = 1,
    tick_hz: float | None = None,
    iterations: int = SYNC_ITERATIONS,
    progress: Any = None,
) -> JerkPlan:
    """Plan a synchronised jerk-limited near-time-optimal trajectory through ``waypoints``.

    Parameters
    ----------
    waypoints : ndarray, shape (n_waypoints, n_axes) or (n_waypoints,)
        Taught positions [axis unit].
    vmax, amax, jmax : ndarray, shape (n_axes,) (or scalars)
        Velocity [unit/s], acceleration [unit/s²] and jerk [unit/s³] limits, positive.
    kinds : sequence of {"stop", "via"}, optional
        Per waypoint: ``stop`` holds v = a = 0 there, ``via`` passes at whatever state is
        fastest. Default: the ends stop, the rest are ``via``. The ends must be ``stop``.
    seed : int
        Seeds the synchronised search's random directions (results are reproducible).
    tick_hz : float, optional
        Interpolation tick rate [Hz]: every segment then lasts a whole number of ticks, so
        every waypoint time is a whole number of ticks (still feasible: ruckig solves each
        segment for that exact duration).
    iterations : int
        DP rounds of the synchronised search (ignored for a single axis, whose search runs
        until its step is below 1e-7 of the limits).
    progress : object with ``update(done, total)``, optional
        Progress sink (``sw.progress.ProgressBar``).

    Returns
    -------
    JerkPlan

    Raises
    ------
    ValueError
        On malformed waypoints, limits, kinds or tick rate (the message names the field).
    """
    q, limits, stops = _validate(waypoints, vmax, amax, jmax, kinds, tick_hz)
    if not (isinstance(iterations, int) and iterations >= 0):
        raise ValueError(f"Iterations must be a non-negative integer, not {iterations!r}")
    update = progress.update if progress is not None else None
    t0 = time.perf_counter()
    solver = SegmentSolver(*limits)
    n_axes = q.shape[1]
    history: list[float] = []
    if n_axes == 1:
        vel, acc = search_axis(q, stops, limits, solver, progress=update)
        search = "grid DP + local-grid DP"
    else:
        rng = np.random.default_rng(seed)
        # A portfolio: independent searches from rest land in different basins (their results
        # spread by ~0.5 s on the paper's case), so several short ones and a polish of the
        # best beat one long search at the same cost.
        polish = iterations // 7
        each = (iterations - polish) // SYNC_STARTS
        best: tuple[np.ndarray, np.ndarray, list[float]] | None = None
        done = 0

        def tell(i: int, _total: int) -> None:
            if update is not None:
                update(done + i, iterations)

        for _ in range(SYNC_STARTS):
            run = search_sync(q, stops, limits, solver, rng, iterations=each, progress=tell)
            done += each
            history += run[2]
            if best is None or (run[2] and run[2][-1] < best[2][-1]) or not best[2]:
                best = run
        assert best is not None
        vel, acc, hist = search_sync(q, stops, limits, solver, rng,
                                     iterations=iterations - done, start=best[:2],
                                     step0=0.05, progress=tell)
        history += hist
        search = (f"random-direction DP: {SYNC_STARTS} starts x {each} rounds, "
                  f"then {iterations - done} polishing the best")
    evaluations = solver.solves
    refused = solver.degenerate
    notes: dict[str, Any] = {"search": search, "seed": seed,
                             "search_wall_s": time.perf_counter() - t0}
    if tick_hz is None:
        chain = build_chain(q, vel, acc, solver)
    else:
        # Rounding each segment up to whole ticks can land a non-binding axis in a duration
        # it cannot make from those states (ruckig then picks a much longer one), so the
        # states are re-tuned for the tick-aligned objective, starting from the free optimum.
        free_total = build_chain(q, vel, acc, solver).trajectory.duration
        ticker = SegmentSolver(*limits, tick_hz=float(tick_hz))
        rng = np.random.default_rng(seed + 1)
        vel, acc, tick_hist = search_sync(q, stops, limits, ticker, rng,
                                          iterations=TICK_ITERATIONS, start=(vel, acc),
                                          step0=0.01, kick=0.01)
        history += tick_hist
        chain = build_chain(q, vel, acc, ticker)
        evaluations += ticker.solves
        refused += ticker.degenerate
        notes.update(tick_hz=float(tick_hz), free_total_s=free_total)
    notes["degenerate_refused"] = refused
    notes["wall_s"] = time.perf_counter() - t0
    return JerkPlan(
        trajectory=chain.trajectory, durations=chain.durations, vel=vel, acc=acc,
        evaluations=evaluations, history=[(h, h) for h in history], notes=notes,
    )


def plan_jerk_optimal(
    problem: Any,
    *,
    kinds: Sequence[str] | None = None,
    seed: int = 1,
    budget: int | None = None,
    progress: Any = None,
    tick_hz: float | None = None,
    iterations: int = SYNC_ITERATIONS,
) -> JerkPlan:
    """Registry entry (``jerk-optimal``): plan a :class:`~sw.plan.problem.PlanProblem`.

    Uses the problem's ``waypoints``, ``vmax``, ``amax`` and ``jmax`` only (its spline model
    does not apply). A one-axis problem is planned alone (per-axis mode); several axes share
    one time base (sync mode). ``budget`` is accepted for the registry's uniform call but does
    not bound this planner, whose effort is its fixed, seeded search schedule
    (``iterations``); the solves spent are reported as ``evaluations``.
    """
    del budget  # see the docstring: the search schedule, not an evaluation budget, applies
    return plan_jerk_limited(problem.waypoints, problem.vmax, problem.amax, problem.jmax,
                             kinds=kinds, seed=seed, tick_hz=tick_hz, iterations=iterations,
                             progress=progress)
