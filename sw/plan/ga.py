"""``ga``: a standard real-coded genetic algorithm, the paper's method 2.

A textbook GA with fixed rates, as the paper's "traditional GA" would have been:

- individuals: segment durations ``h`` [s] inside ``problem.h_bounds()``;
- cost: ``Σh`` [s] when every ratio is ≤ 1, else the penalty ``Σh_max · max_ratio``, which is
  larger than any feasible cost in the box (infeasible is least fit) and still ranks infeasible
  individuals by how far they break the limits;
- binary tournament selection, BLX-α blend crossover with probability ``pc`` per pair,
  Gaussian mutation with probability ``pm`` per gene and standard deviation ``sigma`` times the
  range of that gene, results clipped into the box;
- elitism: the ``n_elite`` best individuals enter the next generation unchanged.

Every generation evaluates its ``pop_size − n_elite`` children with one ``ratios`` call, until
the budget is spent.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from sw.plan.ga_common import (
    BudgetedEvaluator,
    Progress,
    check_planner_args,
    diversity,
    finite_or_nan,
    search_box,
)
from sw.plan.problem import BudgetExhausted, PlannerOutput

__all__ = ["GAParams", "penalty_cost", "plan_ga"]


@dataclass(frozen=True)
class GAParams:
    """Parameters of the standard GA.

    Attributes
    ----------
    pop_size : int
        Individuals per generation.
    n_elite : int
        Best individuals copied unchanged into the next generation.
    pc : float
        Crossover probability per pair.
    blx_alpha : float
        BLX-α: a child gene is uniform in ``[min − α·d, max + α·d]`` of its parents' genes,
        ``d = |a − b|``.
    pm : float or None
        Mutation probability per gene; ``None`` means ``1 / n_segments``.
    sigma : float
        Gaussian mutation standard deviation as a fraction of each gene's range.
    """

    pop_size: int = 50
    n_elite: int = 2
    pc: float = 0.8
    blx_alpha: float = 0.5
    pm: float | None = None
    sigma: float = 0.1

    def __post_init__(self) -> None:
        if not isinstance(self.pop_size, int) or self.pop_size < 2:
            raise ValueError(f"Population size must be an integer ≥ 2, not {self.pop_size!r}")
        if not isinstance(self.n_elite, int) or not 0 <= self.n_elite < self.pop_size:
            raise ValueError(
                f"Elite count must be an integer in 0..{self.pop_size - 1}, not {self.n_elite!r}"
            )
        if not 0.0 <= self.pc <= 1.0:
            raise ValueError(f"Crossover probability must be in [0, 1], not {self.pc!r}")
        if self.pm is not None and not 0.0 <= self.pm <= 1.0:
            raise ValueError(f"Mutation probability must be in [0, 1] or None, not {self.pm!r}")
        if not self.sigma > 0.0:
            raise ValueError(f"Mutation sigma must be positive, not {self.sigma!r}")


def penalty_cost(H: np.ndarray, R: np.ndarray, h_max: np.ndarray) -> np.ndarray:
    """Cost [s] to minimise: ``Σh`` if feasible, else ``Σh_max · max_ratio`` (> any feasible).

    Parameters
    ----------
    H : ndarray, shape (pop, n_seg)
        Durations [s].
    R : ndarray, shape (pop, n_axes, 3)
        Constraint ratios; feasible when all ≤ 1.
    h_max : ndarray, shape (n_seg,)
        Upper ends of the search box [s].
    """
    worst = R.reshape(R.shape[0], -1).max(axis=1)
    return np.where(worst <= 1.0, H.sum(axis=1), float(np.sum(h_max)) * np.maximum(worst, 1.0))


def plan_ga(
    problem: Any,
    *,
    seed: int,
    budget: int,
    progress: Progress | None = None,
    params: GAParams | None = None,
) -> PlannerOutput:
    """Minimise ``Σh`` with a standard real-coded GA (fixed rates, penalty fitness).

    Parameters
    ----------
    problem : PlanProblem
        ``ratios`` and ``h_bounds`` are used; every evaluated row counts.
    seed : int
        Seed of the one random generator; the same seed gives the same run.
    budget : int
        Maximum number of individuals evaluated.
    progress : Progress or None
        Told about evaluations spent.
    params : GAParams or None
        Defaults to ``GAParams()``.

    Returns
    -------
    PlannerOutput
        ``durations`` of the best individual [s]; ``history`` per generation
        ``(best feasible Σh, mean feasible Σh)`` [s] (NaN while none is feasible).
    """
    check_planner_args(problem, seed, budget)
    p = params or GAParams()
    rng = np.random.default_rng(seed)
    ev = BudgetedEvaluator(problem, budget, progress)
    lo, hi = search_box(problem)
    n_seg = int(problem.n_segments)
    span = hi - lo
    pm = p.pm if p.pm is not None else 1.0 / n_seg
    n_children = p.pop_size - p.n_elite

    H = rng.uniform(lo, hi, size=(min(p.pop_size, budget), n_seg))
    cost = penalty_cost(H, ev.ratios(H), hi)
    history: list[tuple[float, float]] = []
    div: list[float] = []
    try:
        while True:
            feasible = cost <= float(hi.sum())  # penalised costs exceed Σh_max
            totals = H[feasible].sum(axis=1)
            history.append((
                finite_or_nan(totals.min()) if totals.size else math.nan,
                float(totals.mean()) if totals.size else math.nan,
            ))
            div.append(diversity(H))
            if ev.remaining <= 0 or H.shape[0] < 2:
                break
            N = H.shape[0]
            # Binary tournaments, one per child slot (ties go to the first contestant).
            i, j = rng.integers(0, N, (2, n_children))
            parents = np.where(cost[i] <= cost[j], i, j)
            A, B = H[parents[0::2]], H[parents[1::2]]
            n_pairs = min(A.shape[0], B.shape[0])
            A, B = A[:n_pairs], B[:n_pairs]
            lo_ab, hi_ab = np.minimum(A, B), np.maximum(A, B)
            d = hi_ab - lo_ab
            cross = (rng.random(n_pairs) < p.pc)[:, None]
            C1 = np.where(cross, rng.uniform(lo_ab - p.blx_alpha * d, hi_ab + p.blx_alpha * d), A)
            C2 = np.where(cross, rng.uniform(lo_ab - p.blx_alpha * d, hi_ab + p.blx_alpha * d), B)
            children = np.concatenate([C1, C2, H[parents[2 * n_pairs:]]])[:n_children]
            hit = rng.random(children.shape) < pm
            children = children + hit * rng.normal(0.0, p.sigma, children.shape) * span
            children = np.clip(children, lo, hi)

            R = ev.ratios(children)
            children = children[: R.shape[0]]
            elite = np.argsort(cost, kind="stable")[: p.n_elite]
            H = np.concatenate([H[elite], children])
            cost = np.concatenate([cost[elite], penalty_cost(children, R, hi)])
    except BudgetExhausted:
        pass
    finally:
        if progress is not None:
            progress.close()

    best = int(np.argmin(cost))
    notes = {
        "feasible": bool(cost[best] <= float(hi.sum())),
        "generations": len(history) - 1,
        "best_total_s": float(H[best].sum()),
        "params": asdict(p) | {"pm_used": pm},
        "trace": {"diversity": div},
    }
    return PlannerOutput(
        durations=H[best].copy(), history=history, evaluations=ev.used, notes=notes
    )
