"""The result of one planning run, as reported by ``packmotion plan`` and the benchmark."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sw.trajectory import PiecewiseCubic

__all__ = ["PlanResult"]


@dataclass
class PlanResult:
    """One planned (and exactly checked) trajectory: all axes in ``sync``, one axis in per-axis.

    Attributes
    ----------
    method, mode, model : str
        Planner name, ``sync`` / ``per-axis``, trajectory model.
    axes : list of str
        Axes this result covers.
    segment_s : ndarray, shape (n_segments,)
        Final segment durations [s] (after the exact feasibility scaling).
    total_s : float
        Σ segment_s [s].
    ratios : ndarray, shape (n_axes, 3)
        max|v|/vmax, max|a|/amax, max|j|/jmax per axis, by the exact checker.
    feasible : bool
        All ratios ≤ 1 + 1e-6, all waypoints hit within 1e-9, no v / a jump at any break.
    continuous : bool
        No position / velocity / acceleration jump at any break (false for paper-literal).
    waypoint_error : float
        Largest waypoint miss [axis unit].
    lower_bound_s : float
        The best proven lower bound on the total [s] (max over the axes covered) that applies
        to this result: the jerk bound for C2 trajectories, the distance bound for
        discontinuous ones (:func:`sw.plan.run.result_bounds`). The total is never below it.
    bounds_s : dict
        Each bound [s], max over the axes covered (:func:`sw.bounds.lower_bound`): ``distance``
        (Σ|Δq|/vmax), ``reversal`` (v/a, rest-to-rest between reversals), ``stop`` (jerk-limited
        rest-to-rest between stop waypoints) and ``jerk`` (jerk-limited, reversal to reversal
        with free accelerations there: the tightest; 14.043 s for the paper's case in sync).
    evaluations : int
        Fitness evaluations the planner spent.
    wall_s : float
        Wall time of the planner plus checking [s].
    history : list of (best_total_s, mean_total_s)
        Convergence per generation / iteration.
    notes : dict
        Planner specific extras.
    trajectory : PiecewiseCubic
        The checked trajectory.
    """

    method: str
    mode: str
    model: str
    axes: list[str]
    segment_s: np.ndarray
    total_s: float
    ratios: np.ndarray
    feasible: bool
    continuous: bool
    waypoint_error: float
    lower_bound_s: float
    bounds_s: dict[str, float]
    evaluations: int
    wall_s: float
    trajectory: PiecewiseCubic
    history: list[tuple[float, float]] = field(default_factory=list)
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def max_ratio(self) -> dict[str, float]:
        """Worst ratio over the axes for v, a and j."""
        worst = np.asarray(self.ratios).max(axis=0)
        return {"v": float(worst[0]), "a": float(worst[1]), "j": float(worst[2])}

    def to_json(self) -> dict[str, Any]:
        """The JSON object ``packmotion plan --json`` prints for this result."""
        return {
            "axes": list(self.axes),
            "segment_s": [float(h) for h in self.segment_s],
            "total_s": float(self.total_s),
            "feasible": bool(self.feasible),
            "continuous": bool(self.continuous),
            "max_ratio": self.max_ratio,
            "lower_bound_s": float(self.lower_bound_s),
            "bounds_s": {k: float(v) for k, v in self.bounds_s.items()},
            "waypoint_error": float(self.waypoint_error),
            "evaluations": int(self.evaluations),
            "wall_s": float(self.wall_s),
        }
