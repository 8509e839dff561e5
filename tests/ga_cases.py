"""Shared cases of the GA planner tests: random planning problems."""

from __future__ import annotations

import numpy as np

from sw.plan.problem import PlanProblem

__all__ = ["random_problem"]


def random_problem(seed: int, budget: int | None = None) -> PlanProblem:
    """Random waypoints (3..8 points, 1..4 axes) and random positive limits."""
    rng = np.random.default_rng(seed)
    n_pts, n_axes = int(rng.integers(3, 9)), int(rng.integers(1, 5))
    q = np.cumsum(rng.uniform(-50.0, 50.0, (n_pts, n_axes)), axis=0)
    return PlanProblem(q, rng.uniform(20, 150, n_axes), rng.uniform(10, 100, n_axes),
                       rng.uniform(10, 100, n_axes), budget=budget)
