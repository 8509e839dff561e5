"""``baseline``: the paper's method 1, a distance-proportional shape scaled to the tightest limit.

Each segment gets a duration proportional to the time its slowest axis would need at its
velocity limit (``max_axes |Δq_i| / vmax``); the whole vector is then scaled by the minimal
factor that makes every axis respect v, a and j (one evaluation). No search.
"""

from __future__ import annotations

import numpy as np

from sw.plan.problem import PlannerOutput, PlanProblem, Progress

__all__ = ["baseline_shape", "plan_baseline"]


def baseline_shape(problem: PlanProblem) -> np.ndarray:
    """Distance-proportional durations [s], shape (n_segments,), not yet scaled.

    Segments where no axis moves get 1 % of the longest one, so every duration is positive.
    """
    dq = np.abs(np.diff(problem.waypoints, axis=0)) / problem.vmax
    h = dq.max(axis=1)
    top = float(h.max()) if h.max() > 0 else 1.0
    return np.maximum(h, 0.01 * top)


def plan_baseline(
    problem: PlanProblem, *, seed: int = 0, budget: int = 20_000, progress: Progress | None = None
) -> PlannerOutput:
    """The baseline shape scaled to be exactly feasible (``seed`` and ``budget`` are unused)."""
    del seed, budget  # deterministic, one evaluation
    used = problem.evaluations
    h = baseline_shape(problem)
    c = float(problem.scale(h[None])[0])
    if progress is not None:
        progress.update(1, 1)
    t = c * float(h.sum())
    return PlannerOutput(
        durations=h * c,
        history=[(t, t)],
        evaluations=problem.evaluations - used,
        notes={"scale": c},
    )
