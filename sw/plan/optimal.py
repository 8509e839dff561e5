"""``optimal``: a deterministic minimum-time planner (multistart SLSQP, then an exact polish).

Formulation: minimise ``Σ h_i`` subject to every cubic piece's closed-form max |v|, |a|, |j|
staying within the limits (one smooth-almost-everywhere constraint per piece, axis and
quantity, so SLSQP sees which piece binds) and ``h_i ≥ max_axes |Δq_i| / vmax`` (no feasible
segment is shorter). Gradients are forward differences evaluated as one batched call of
:meth:`PlanProblem.piece_ratios` per iterate.

Every start is screened with a short SLSQP run, the best is refined with a long one, and the
result is then polished with Nelder–Mead on the exact scaled objective
``feasible_total(h) = c(h) · Σh``, which is scale invariant and always feasible after scaling, so
the polish can only improve a feasible total. Starts: the distance-proportional baseline shape,
the centre of the search box, and ``n_random`` random points of the box (seeded).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from sw.plan.baseline import baseline_shape
from sw.plan.problem import BudgetExhausted, PlannerOutput, PlanProblem, Progress

__all__ = ["plan_optimal"]

N_RANDOM_STARTS = 2
"""Random starts beside the two deterministic ones."""
SCREEN_ITER = 30
"""SLSQP iterations for screening each start (the best start is then refined)."""
_FD_STEP = 1e-7  # relative forward-difference step; ratios are smooth on that scale


def _slsqp(problem: PlanProblem, x0: np.ndarray, low: np.ndarray, maxiter: int) -> np.ndarray:
    """One SLSQP run from ``x0``; returns its (possibly slightly infeasible) end point."""
    # Values are needed at every line-search point, Jacobians only at iterates: evaluate them
    # separately (one row vs. one row per segment) and keep the last of each.
    last_g: dict[bytes, np.ndarray] = {}
    last_j: dict[bytes, np.ndarray] = {}

    def ratios(rows: np.ndarray) -> np.ndarray:
        r = problem.piece_ratios(rows).reshape(rows.shape[0], -1)
        return np.where(np.isfinite(r), r, 1e6)

    def values(x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if key not in last_g:
            last_g.clear()
            last_g[key] = 1.0 - ratios(x[None])[0]
        return last_g[key]

    def jacobian(x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if key not in last_j:
            g0 = values(x)
            steps = _FD_STEP * np.maximum(np.abs(x), 1e-3)
            g1 = 1.0 - ratios(x + np.diag(steps))
            last_j.clear()
            last_j[key] = ((g1 - g0) / steps[:, None]).T  # (n_constraints, n_seg)
        return last_j[key]

    res = minimize(
        lambda x: float(np.sum(x)),
        x0,
        jac=lambda x: np.ones_like(x),
        method="SLSQP",
        bounds=[(lo, None) for lo in low],
        constraints=[
            {"type": "ineq", "fun": values, "jac": jacobian}
        ],
        options={"maxiter": maxiter, "ftol": 1e-12},
    )
    return np.maximum(np.asarray(res.x, dtype=float), low)


def plan_optimal(
    problem: PlanProblem,
    *,
    seed: int = 0,
    budget: int = 20_000,
    progress: Progress | None = None,
    n_random: int = N_RANDOM_STARTS,
    maxiter: int = 100,
) -> PlannerOutput:
    """Deterministic minimum-time durations for ``problem`` (see the module docstring).

    Parameters
    ----------
    problem : PlanProblem
    seed : int
        Seeds the random starts (the result is deterministic for a given seed).
    budget : int
        Maximum individuals evaluated; the planner stops early and returns its best so far.
    progress : Progress, optional
        Updated after every start.
    n_random : int
        Random starts beside the baseline shape and the box centre.
    maxiter : int
        SLSQP iterations when refining the best screened start.

    Returns
    -------
    PlannerOutput
        ``durations`` the best shape (the orchestration scales it to exact feasibility);
        ``history`` holds
        (best total so far, total of that start) per start and for the polish.
    """
    rng = np.random.default_rng(seed)
    box_low, high = problem.h_bounds()
    starts = [baseline_shape(problem), 0.5 * (box_low + high)]
    starts += list(rng.uniform(box_low, high, size=(n_random, problem.n_segments)))
    # SLSQP's bound is the proven one only (no feasible segment is faster than its fastest
    # axis allows), not the search box's floor, so a tiny optimal segment stays reachable.
    vel = (np.abs(np.diff(problem.waypoints, axis=0)) / problem.vmax).max(axis=1)
    low = np.maximum(vel, 1e-9 * float(box_low.max()))
    history: list[tuple[float, float]] = []
    best_h: np.ndarray | None = None
    best_t = np.inf
    total = len(starts) + 2
    used_at_start = problem.evaluations
    try:
        # screen every start with a short SLSQP run, then refine the best one
        for k, x0 in enumerate(starts):
            x0 = x0 * problem.scale(x0[None])[0]
            x = _slsqp(problem, np.maximum(x0, low), low, SCREEN_ITER)
            t = float(problem.feasible_total(x[None])[0])
            if t < best_t:
                best_t, best_h = t, x
            history.append((best_t, t))
            if progress is not None:
                progress.update(k + 1, total)
        assert best_h is not None
        x = _slsqp(problem, best_h, low, maxiter)
        t = float(problem.feasible_total(x[None])[0])
        if t < best_t:
            best_t, best_h = t, x
        history.append((best_t, t))

        def objective(x: np.ndarray) -> float:
            return float(problem.feasible_total(np.abs(x)[None])[0])

        res = minimize(
            objective, best_h, method="Nelder-Mead",
            options={"maxfev": 300, "xatol": 1e-10, "fatol": 1e-10, "adaptive": True},
        )
        if res.fun < best_t:
            best_t, best_h = float(res.fun), np.abs(res.x)
        history.append((best_t, float(res.fun)))
    except BudgetExhausted:
        if best_h is None:
            best_h = starts[0]
    if progress is not None:
        progress.update(total, total)
    assert best_h is not None
    return PlannerOutput(
        durations=best_h,
        history=history,
        evaluations=problem.evaluations - used_at_start,
        notes={"starts": len(starts), "slsqp_maxiter": maxiter, "polish": "Nelder-Mead"},
    )
