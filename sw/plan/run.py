"""Planning orchestration: job → problems (sync / per-axis) → planner → exact check → bounds.

Every duration planner returns a *shape* (segment durations that need not be feasible yet). This
module scales it by the exact minimal factor (:func:`sw.check.required_scale`), rebuilds the
trajectory with the scipy reference builder, checks it exactly (ratios, waypoints, continuity),
computes the lower bounds and fails loudly if a total lies below one. The checking here is not
counted against the planner's budget.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import numpy as np

from sw.bounds import assert_not_below, lower_bound
from sw.check import RATIO_TOL, check_trajectory, required_scale
from sw.job import MODES, Job
from sw.plan import get_planner
from sw.plan.problem import DEFAULT_BUDGET, PlannerOutput, PlanProblem
from sw.plan.result import PlanResult
from sw.progress import ProgressBar
from sw.trajectory import PiecewiseCubic

__all__ = [
    "align_to_ticks",
    "feasible_durations",
    "plan_job",
    "plan_problem",
    "problems_for",
    "result_bounds",
]


def problems_for(job: Job, mode: str, model: str, budget: int | None) -> list[PlanProblem]:
    """One problem over all axes (``sync``) or one per moving axis (``per-axis``).

    In per-axis mode an axis that never moves has nothing to plan (its minimum time is 0) and
    gets no problem.
    """
    if mode not in MODES:
        raise ValueError(f"Mode must be one of {', '.join(MODES)}, not {mode!r}")
    full = PlanProblem.from_job(job, model, budget)
    if mode == "sync":
        return [full]
    moving = np.ptp(full.waypoints, axis=0) > 0
    return [full.axis(i) for i in range(full.n_axes) if moving[i]]


def _check(problem: PlanProblem, h: np.ndarray) -> tuple[PiecewiseCubic, np.ndarray]:
    traj = problem.trajectory(h)
    rep = check_trajectory(traj, problem.waypoints, problem.vmax, problem.amax, problem.jmax)
    return traj, rep.ratios


def feasible_durations(problem: PlanProblem, shape: np.ndarray) -> np.ndarray:
    """``shape`` scaled by the exact minimal factor so every ratio is ≤ 1 (+ rounding).

    Scaling is exact in theory (v ∝ 1/c …); rebuilding can add ~1e-15 relative noise, so the
    factor is nudged up until the rebuilt trajectory checks within :data:`RATIO_TOL`.
    """
    h = np.asarray(shape, dtype=float)
    _, ratios = _check(problem, h)
    h = h * float(required_scale(ratios))
    for _ in range(20):
        _, ratios = _check(problem, h)
        if np.all(ratios <= 1.0 + RATIO_TOL):
            return h
        h = h * float(required_scale(ratios)) * (1.0 + 1e-12)
    raise RuntimeError(f"Could not scale durations {h!r} to feasibility; ratios {ratios!r}")


def align_to_ticks(
    problem: PlanProblem | Job, durations: np.ndarray, tick_hz: float
) -> np.ndarray:
    """Round every h_i up to a whole number of ticks, keeping the trajectory feasible.

    Rounding up can still break a limit (the shape changes), so when it does the original
    durations are scaled by the needed factor and rounded up again, until feasible. Waypoint
    times are then exact multiples of ``1 / tick_hz``.

    Parameters
    ----------
    problem : PlanProblem or Job
        The problem the durations belong to; a job means its synchronised problem (all axes,
        its model).
    durations : ndarray, shape (n_segments,)
        Segment durations [s].
    tick_hz : float
        Interpolation tick rate [Hz], positive.

    Returns
    -------
    ndarray, shape (n_segments,)
        Durations [s], each ``k_i / tick_hz`` with integer ``k_i ≥ 1``.
    """
    if not (isinstance(tick_hz, int | float) and math.isfinite(tick_hz) and tick_hz > 0):
        raise ValueError(f"Tick rate must be a positive number [Hz], not {tick_hz!r}")
    if isinstance(problem, Job):
        problem = problems_for(problem, "sync", problem.planner.model, None)[0]
    h0 = np.asarray(durations, dtype=float)
    scale = 1.0
    for _ in range(60):
        ticks = np.maximum(np.ceil(h0 * scale * tick_hz - 1e-9), 1.0)
        h = ticks / tick_hz
        _, ratios = _check(problem, h)
        if np.all(ratios <= 1.0 + RATIO_TOL):
            return h
        scale *= max(float(required_scale(ratios)), 1.0 + 1e-9)
    raise RuntimeError(f"Could not align durations {h0!r} to {tick_hz} Hz ticks feasibly")


def result_bounds(
    problem: PlanProblem, kinds: Sequence[str] | None = None, continuous: bool = True
) -> tuple[dict[str, float], float]:
    """The lower bounds [s] reported beside a result, and the one it must not fall below.

    Parameters
    ----------
    problem : PlanProblem
        Waypoints and limits; with several axes each bound is the max over them.
    kinds : sequence of str, optional
        ``stop`` / ``via`` per waypoint, only for planners that hold v = a = 0 at the interior
        stops (jerk-optimal). A spline passes through them, so for splines the bounds assume
        rest at the ends only; using the stops there could put a bound above a valid spline.
    continuous : bool
        Whether the trajectory is C2. The reversal and jerk bounds need v and a continuous; a
        discontinuous (paper-literal) trajectory is held only to the distance bound.

    Returns
    -------
    bounds : dict
        ``{"distance", "reversal", "stop", "jerk"}`` [s], max over the axes.
    best : float
        The largest applicable bound [s].
    """
    b = lower_bound(problem.waypoints, problem.vmax, problem.amax, problem.jmax, kinds)
    bounds = {k: float(np.max(v)) for k, v in b.items() if k != "best"}
    best = float(np.max(b["best"])) if continuous else bounds["distance"]
    return bounds, best


def plan_problem(
    problem: PlanProblem,
    method: str,
    *,
    seed: int = 1,
    budget: int = DEFAULT_BUDGET,
    mode: str = "sync",
    kinds: Sequence[str] | None = None,
    show_progress: bool = True,
    tick_hz: float | None = None,
) -> PlanResult:
    """Run one planner on one problem, then scale, check and bound its result.

    Raises
    ------
    sw.bounds.BoundViolation
        If the checked total lies below a proven lower bound.
    """
    planner = get_planner(method)
    bar = ProgressBar(f"{method} {mode} {','.join(problem.axis_names)}") if show_progress else None
    problem.budget = budget
    problem.evaluations = 0
    t0 = time.perf_counter()
    try:
        if method == "jerk-optimal":
            extra = {} if tick_hz is None else {"tick_hz": tick_hz}
            out = planner(problem, kinds=kinds, seed=seed, budget=budget, progress=bar, **extra)
        else:
            out = planner(problem, seed=seed, budget=budget, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    notes: dict = {}
    history: list[tuple[float, float]] = []
    evaluations = problem.evaluations
    model = problem.model
    if isinstance(out, PlannerOutput):
        h = feasible_durations(problem, out.durations)
        if tick_hz is not None:
            h = align_to_ticks(problem, h, tick_hz)
        traj = problem.trajectory(h)
        history, notes, evaluations = out.history, out.notes, max(out.evaluations, evaluations)
    else:  # a planner that builds its own trajectory (jerk-optimal)
        traj = out if isinstance(out, PiecewiseCubic) else out.trajectory
        h = np.diff(traj.knot_times)
        model = "piecewise-jerk"
        history = list(getattr(out, "history", []) or [])
        notes = dict(getattr(out, "notes", {}) or {})
        evaluations = int(getattr(out, "evaluations", evaluations) or 0)
    rep = check_trajectory(traj, problem.waypoints, problem.vmax, problem.amax, problem.jmax)
    wall = time.perf_counter() - t0
    bounds, best = result_bounds(problem, kinds if method == "jerk-optimal" else None,
                                 rep.continuous)
    total = float(np.sum(h))
    assert_not_below(total, best, f"{method} {mode} {','.join(problem.axis_names)}")
    return PlanResult(
        method=method, mode=mode, model=model, axes=list(problem.axis_names),
        segment_s=h, total_s=total, ratios=rep.ratios, feasible=rep.feasible,
        continuous=rep.continuous,
        waypoint_error=rep.waypoint_error, lower_bound_s=best, bounds_s=bounds,
        evaluations=int(evaluations), wall_s=wall, trajectory=traj, history=list(history),
        notes=notes,
    )


def plan_job(
    job: Job,
    method: str | None = None,
    mode: str | None = None,
    *,
    seed: int | None = None,
    budget: int | None = None,
    model: str | None = None,
    show_progress: bool = True,
    tick_hz: float | None = None,
) -> list[PlanResult]:
    """Plan ``job`` with its planner options, each overridable; one result per problem.

    ``sync`` gives one result covering every axis; ``per-axis`` one per axis, each with the
    full budget (each axis is planned alone, as in the paper).
    """
    opts = job.planner
    method = method or opts.method
    mode = mode or opts.mode
    seed = opts.seed if seed is None else seed
    budget = opts.budget if budget is None else budget
    model = model or opts.model
    return [
        plan_problem(p, method, seed=seed, budget=budget, mode=mode, kinds=job.program.kinds,
                     show_progress=show_progress, tick_hz=tick_hz)
        for p in problems_for(job, mode, model, budget)
    ]
