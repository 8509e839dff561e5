"""The minimum-time planning problem every duration-based planner searches.

A :class:`PlanProblem` holds the waypoints, the limits and the trajectory model; it evaluates a
whole population of segment-duration vectors at once (batched spline build + exact closed-form
check, no sampling) and counts every individual against a budget. Planners are functions

    plan_xxx(problem, *, seed, budget, progress=None) -> PlannerOutput

registered by name in :mod:`sw.plan`. ``sync`` planning is one problem over all axes; per-axis
planning is one problem per axis (:meth:`PlanProblem.axis`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from sw.bounds import rest_to_rest_va
from sw.check import limit_ratios, piece_maxima, required_scale
from sw.spline import DEFAULT_MODEL, MODELS, batch_coefficients, build_trajectory
from sw.trajectory import PiecewiseCubic

if TYPE_CHECKING:
    from sw.job import Job

__all__ = ["DEFAULT_BUDGET", "BudgetExhausted", "PlanProblem", "PlannerOutput", "Progress"]

DEFAULT_BUDGET = 20_000
"""Default number of fitness evaluations (individuals) a planner may spend."""


class BudgetExhausted(Exception):
    """Evaluating the requested rows would exceed the problem's evaluation budget."""


class Progress(Protocol):
    """What a planner may report progress to (see :mod:`sw.progress`)."""

    def update(self, done: int, total: int) -> None: ...

    def close(self) -> None: ...


@dataclass
class PlannerOutput:
    """What a planner returns.

    Attributes
    ----------
    durations : ndarray, shape (n_segments,)
        The best segment durations found [s]. Need not be feasible as is: the orchestration
        (:mod:`sw.plan.run`) scales them by :meth:`PlanProblem.scale` and checks the result.
    history : list of (best_total_s, mean_total_s)
        One entry per generation / iteration (may be empty for one-shot planners).
    evaluations : int
        Individuals evaluated.
    notes : dict
        Anything method specific worth reporting (parameters, stall diagnostics, ...).
    """

    durations: np.ndarray
    history: list[tuple[float, float]] = field(default_factory=list)
    evaluations: int = 0
    notes: dict[str, Any] = field(default_factory=dict)


class PlanProblem:
    """Minimum ``T = Σ h_i`` through ``waypoints`` within per-axis v/a/j limits.

    Parameters
    ----------
    waypoints : ndarray, shape (n_points, n_axes)
        Taught positions [axis unit], n_points ≥ 2.
    vmax, amax, jmax : ndarray, shape (n_axes,)
        Velocity [unit/s], acceleration [unit/s²] and jerk [unit/s³] limits, all positive.
    model : str
        Trajectory model, one of :data:`sw.spline.MODELS`.
    budget : int or None
        Maximum number of individuals :meth:`ratios` may evaluate (None: unlimited).
    axis_names : sequence of str, optional
        For reports.

    Attributes
    ----------
    n_segments : int
        Number of segment durations (n_points − 1).
    n_axes : int
    evaluations : int
        Individuals evaluated so far (every row of every H passed to :meth:`ratios`,
        :meth:`scale` or :meth:`feasible_total`).
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        vmax: np.ndarray,
        amax: np.ndarray,
        jmax: np.ndarray,
        model: str = DEFAULT_MODEL,
        budget: int | None = None,
        axis_names: list[str] | None = None,
    ) -> None:
        q = np.asarray(waypoints, dtype=float)
        if q.ndim == 1:
            q = q[:, None]
        if q.ndim != 2 or q.shape[0] < 2 or not np.all(np.isfinite(q)):
            raise ValueError(f"Waypoints must be finite, shape (n_points >= 2, n_axes), not {q!r}")
        if np.all(q == q[0]):
            raise ValueError("Waypoints must move at least one axis; these never move")
        self.waypoints = q
        self.n_axes = q.shape[1]
        self.n_segments = q.shape[0] - 1
        lim = []
        for name, value in (("vmax", vmax), ("amax", amax), ("jmax", jmax)):
            v = np.broadcast_to(np.asarray(value, dtype=float), (self.n_axes,)).copy()
            if not np.all(np.isfinite(v) & (v > 0)):
                raise ValueError(f"{name} must be finite and positive for every axis, not {v!r}")
            lim.append(v)
        self.vmax, self.amax, self.jmax = lim
        if model not in MODELS:
            raise ValueError(f"Trajectory model must be one of {', '.join(MODELS)}, not {model!r}")
        self.model = model
        if budget is not None and (not isinstance(budget, int) or budget < 1):
            raise ValueError(f"Budget must be a positive integer or None, not {budget!r}")
        self.budget = budget
        self.axis_names = (
            list(axis_names) if axis_names else [f"axis{i}" for i in range(self.n_axes)]
        )
        self.evaluations = 0

    @classmethod
    def from_job(
        cls, job: Job, model: str | None = None, budget: int | None = None
    ) -> PlanProblem:
        """The synchronised problem of a :class:`~sw.job.Job` (all axes; ``model`` defaults to
        the job's). Use :meth:`axis` for the per-axis problems."""
        return cls(job.program.waypoints, job.vmax, job.amax, job.jmax,
                   model or job.planner.model, budget, job.axis_names)

    # -- sub-problems -------------------------------------------------------------------------
    def axis(self, index: int) -> PlanProblem:
        """The same problem for axis ``index`` alone (per-axis mode), with a fresh counter."""
        return PlanProblem(
            self.waypoints[:, [index]], self.vmax[[index]], self.amax[[index]],
            self.jmax[[index]], self.model, self.budget, [self.axis_names[index]],
        )

    # -- evaluation -----------------------------------------------------------------------------
    def _count(self, n: int) -> None:
        if self.budget is not None and self.evaluations + n > self.budget:
            raise BudgetExhausted(
                f"Evaluating {n} more individuals would exceed the budget of {self.budget} "
                f"({self.evaluations} used)"
            )
        self.evaluations += n

    def ratios(self, H: np.ndarray) -> np.ndarray:
        """Exact per-axis limit ratios of each duration vector.

        Parameters
        ----------
        H : ndarray, shape (pop, n_segments) or (n_segments,)
            Segment durations [s]. Rows with a non-finite or non-positive entry get ratio inf.

        Returns
        -------
        ndarray, shape (pop, n_axes, 3)
            max|v|/vmax, max|a|/amax, max|j|/jmax per axis.

        Raises
        ------
        BudgetExhausted
            Before evaluating anything, if the rows would exceed the budget.
        """
        H = self._rows(H)
        self._count(H.shape[0])
        out = np.full((H.shape[0], self.n_axes, 3), np.inf)
        ok = np.all(np.isfinite(H) & (H > 0), axis=1)
        if np.any(ok):
            coeffs, widths = batch_coefficients(self.waypoints, H[ok], self.model)
            out[ok] = limit_ratios((coeffs, widths), self.vmax, self.amax, self.jmax)
        return out

    def piece_ratios(self, H: np.ndarray) -> np.ndarray:
        """Limit ratios on every cubic piece (for constrained optimisers); counted like ratios.

        Returns
        -------
        ndarray, shape (pop, n_pieces, n_axes, 3)
            Per piece and axis: max|v|/vmax, max|a|/amax, max|j|/jmax. Rows with a non-finite or
            non-positive duration get inf.
        """
        H = self._rows(H)
        self._count(H.shape[0])
        lim = np.stack([self.vmax, self.amax, self.jmax], axis=-1)
        ok = np.all(np.isfinite(H) & (H > 0), axis=1)
        n_pieces = self.n_segments + (2 if self.model == "bspline" else 0)
        out = np.full((H.shape[0], n_pieces, self.n_axes, 3), np.inf)
        if np.any(ok):
            coeffs, widths = batch_coefficients(self.waypoints, H[ok], self.model)
            out[ok] = piece_maxima(coeffs, widths) / lim
        return out

    def _rows(self, H: np.ndarray) -> np.ndarray:
        H = np.atleast_2d(np.asarray(H, dtype=float))
        if H.ndim != 2 or H.shape[1] != self.n_segments:
            raise ValueError(f"H must have shape (pop, {self.n_segments}), not {H.shape!r}")
        return H

    def scale(self, H: np.ndarray) -> np.ndarray:
        """Minimal time scale c ≥ 0 per row making the shape exactly feasible, shape (pop,).

        Feasible durations are ``c * H[row]``; c < 1 means the shape could run faster.
        """
        return required_scale(self.ratios(H))

    def feasible_total(self, H: np.ndarray) -> np.ndarray:
        """``c · Σ h`` per row [s]: the total of each shape once scaled to be feasible, (pop,)."""
        H = np.atleast_2d(np.asarray(H, dtype=float))
        return self.scale(H) * H.sum(axis=1)

    def h_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """A search box for each h_i [s]: (low, high), each shape (n_segments,).

        ``low`` is the per-segment velocity bound ``max_axes |Δq_i| / vmax`` (no feasible
        duration is shorter); ``high`` is three times the slowest axis's v/a-limited rest-to-rest
        time for the segment, which is slower than any sensible optimum. Segments where no axis
        moves get a small positive box.
        """
        dq = np.abs(np.diff(self.waypoints, axis=0))  # (n_seg, n_axes)
        low = (dq / self.vmax).max(axis=1)
        r2r = np.array(
            [
                max(
                    rest_to_rest_va(dq[i, a], self.vmax[a], self.amax[a])
                    for a in range(self.n_axes)
                )
                for i in range(self.n_segments)
            ]
        )
        floor = 0.01 * max(float(r2r.max()), 1.0)
        low = np.maximum(low, floor * 0.1)
        high = np.maximum(3.0 * r2r, np.maximum(low * 3.0, floor))
        return low, high

    # -- reference (scipy) path -----------------------------------------------------------------
    def trajectory(self, durations: np.ndarray) -> PiecewiseCubic:
        """The trajectory of one duration vector, built by the scipy reference builder."""
        return build_trajectory(self.waypoints, durations, self.model)
