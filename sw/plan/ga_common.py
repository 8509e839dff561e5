"""Operators and book-keeping shared by the three genetic planners (``ga``, ``paper-ga``, ``ga+``).

Everything here is vectorised over the population: an individual is one row of a duration
matrix ``H`` of shape ``(pop, n_segments)`` [s]. The paper's formulas (eqs. 10–13, 15 of
"Packaging Robot Trajectory Planning Based on Improved Genetic Algorithm") are written once here
so that the faithful planner and the unit tests use the same code and the tests can compare it
with hand-computed values.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sw.plan.problem import BudgetExhausted, Progress

__all__ = [
    "BudgetedEvaluator",
    "Progress",
    "check_planner_args",
    "crossover_probability",
    "digit_mutation",
    "diversity",
    "finite_or_nan",
    "mutation_probability",
    "n_unique",
    "paper_fitness",
    "search_box",
    "survivors",
]


def check_planner_args(problem: Any, seed: object, budget: object) -> None:
    """Validate the planner arguments once at the boundary; deep code trusts them."""
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool):
        raise ValueError(f"Seed must be an integer, not {seed!r}")
    if not isinstance(budget, int | np.integer) or isinstance(budget, bool) or budget < 1:
        raise ValueError(f"Budget must be a positive integer number of evaluations, not {budget!r}")
    n = getattr(problem, "n_segments", None)
    if not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"Problem n_segments must be a positive integer, not {n!r}")


def search_box(problem: Any) -> tuple[np.ndarray, np.ndarray]:
    """``problem.h_bounds()`` as float arrays [s], checked: ``0 < low ≤ high``, finite."""
    lo, hi = (np.asarray(b, dtype=float) for b in problem.h_bounds())
    n = int(problem.n_segments)
    if lo.shape != (n,) or hi.shape != (n,):
        raise ValueError(f"h_bounds must be two arrays of shape ({n},), not {lo.shape} and "
                         f"{hi.shape}")
    if not (np.all(np.isfinite(lo) & np.isfinite(hi)) and np.all(lo > 0) and np.all(hi >= lo)):
        raise ValueError(f"h_bounds must be finite with 0 < low ≤ high [s], not low={lo!r}, "
                         f"high={hi!r}")
    return lo, hi


class BudgetedEvaluator:
    """Counts evaluations and never asks the problem for more rows than the budget allows.

    Parameters
    ----------
    problem : PlanProblem
        The problem; its ``ratios`` / ``feasible_total`` count every row they evaluate.
    budget : int
        Maximum number of individuals this planner may evaluate.
    progress : Progress or None
        Told ``update(used, budget)`` after every call.

    Attributes
    ----------
    used : int
        Rows evaluated so far by this planner.
    """

    def __init__(self, problem: Any, budget: int, progress: Progress | None = None) -> None:
        self.problem = problem
        self.budget = int(budget)
        self.used = 0
        self.progress = progress

    @property
    def remaining(self) -> int:
        return self.budget - self.used

    def _take(self, H: np.ndarray) -> np.ndarray:
        n = min(H.shape[0], self.remaining)
        if n <= 0:
            raise BudgetExhausted(f"Budget of {self.budget} evaluations is spent")
        return H[:n]

    def _done(self, n: int) -> None:
        self.used += n
        if self.progress is not None:
            self.progress.update(self.used, self.budget)

    def ratios(self, H: np.ndarray) -> np.ndarray:
        """Constraint ratios of the first rows of ``H`` that fit in the budget.

        Returns shape ``(k, n_axes, 3)`` with ``k <= len(H)``; raises ``BudgetExhausted`` when
        nothing is left.
        """
        H = self._take(H)
        R = np.asarray(self.problem.ratios(H), dtype=float)
        self._done(H.shape[0])
        return R

    def feasible_total(self, H: np.ndarray) -> np.ndarray:
        """Feasible totals [s] of the first rows of ``H`` that fit in the budget, shape ``(k,)``."""
        H = self._take(H)
        T = np.asarray(self.problem.feasible_total(H), dtype=float)
        self._done(H.shape[0])
        return T


def paper_fitness(H: np.ndarray, R: np.ndarray, h_max: np.ndarray) -> np.ndarray:
    """Eq. 15: ``f = 1/Σh`` when every constraint holds, else ``1/Σh_max`` [1/s].

    Parameters
    ----------
    H : ndarray, shape (pop, n_seg)
        Segment durations [s].
    R : ndarray, shape (pop, n_axes, 3)
        Ratios ``max|v|/vmax``, ``max|a|/amax``, ``max|j|/jmax``; feasible when all ≤ 1.
    h_max : ndarray, shape (n_seg,)
        Upper end of each duration's search range [s]. Any feasible individual in the box has
        ``Σh ≤ Σh_max``, so an infeasible one is never fitter than a feasible one.
    """
    feasible = np.all(R.reshape(R.shape[0], -1) <= 1.0, axis=1)
    return np.where(feasible, 1.0 / H.sum(axis=1), 1.0 / float(np.sum(h_max)))


def survivors(f: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Selection eqs. 10–11: which individuals survive (boolean mask, shape ``(pop,)``).

    ``f_i ≥ f_avg`` survives (eq. 10). Of the ``M`` individuals below the mean, individual ``i``
    survives when ``P_i = f_i / Σ_{k below} f_k`` (eq. 11) exceeds its own fresh uniform draw
    ``r_i`` in (0, 1). Elitism is applied by the caller.

    Parameters
    ----------
    f : ndarray, shape (pop,)
        Fitness [1/s].
    r : ndarray, shape (pop,)
        One uniform random number per individual (only those below the mean are used).
    """
    f_avg = f.mean()
    above = f >= f_avg
    below = ~above
    total_below = f[below].sum()
    if total_below <= 0.0:
        return above
    P = np.where(below, f / total_below, 0.0)
    return above | (below & (P > r))


def crossover_probability(
    f_cm: np.ndarray, f_avg: float, f_min: float, f_max: float, pc: tuple[float, float, float]
) -> np.ndarray:
    """Eq. 12: adaptive crossover probability of each pair, shape like ``f_cm``.

    ``f_cm`` is the larger fitness of the pair; ``pc = (Pc1, Pc2, Pc3)`` with Pc1 > Pc2 > Pc3.
    ``f_cm ≤ f_avg``: ``Pc2 + (Pc1 − Pc2)(f_avg − f_cm)/(f_avg − f_min)``;
    ``f_cm > f_avg``: ``Pc2 − (Pc2 − Pc3)(f_cm − f_avg)/(f_max − f_avg)``.
    The only 0/0 case (every fitness equal, so ``f_cm = f_avg = f_min``) is read as ``Pc2``.
    """
    pc1, pc2, pc3 = pc
    f_cm = np.asarray(f_cm, dtype=float)
    weak_den = f_avg - f_min
    strong_den = f_max - f_avg
    weak = pc2 + (pc1 - pc2) * np.divide(
        f_avg - f_cm, weak_den, out=np.zeros_like(f_cm), where=weak_den > 0
    )
    strong = pc2 - (pc2 - pc3) * np.divide(
        f_cm - f_avg, strong_den, out=np.zeros_like(f_cm), where=strong_den > 0
    )
    return np.where(f_cm <= f_avg, weak, strong)


def mutation_probability(
    f: np.ndarray, f_avg: float, f_max: float, pm: tuple[float, float]
) -> np.ndarray:
    """Eq. 13: adaptive mutation probability of each individual, shape like ``f``.

    ``pm = (Pm1, Pm2)`` with Pm1 > Pm2. ``f ≤ f_avg``: ``Pm1``; ``f > f_avg``:
    ``Pm1 − (Pm1 − Pm2)(f − f_avg)/(f_max − f_avg)`` (the denominator is positive there).
    """
    pm1, pm2 = pm
    f = np.asarray(f, dtype=float)
    den = f_max - f_avg
    strong = pm1 - (pm1 - pm2) * np.divide(f - f_avg, den, out=np.zeros_like(f), where=den > 0)
    return np.where(f <= f_avg, pm1, strong)


def digit_mutation(
    h: np.ndarray, positions: np.ndarray, digits: np.ndarray
) -> np.ndarray:
    """Replace one decimal digit of each duration: the paper's "high/low-order digit" change.

    ``h`` [s] is read as a decimal number; the digit worth ``10**positions`` seconds is replaced
    by ``digits`` (0..9). Position 0 is the units of a second, −4 the paper's last printed digit
    (its Table 3 gives durations to 0.1 ms). All arrays broadcast together; ``h ≥ 0``.
    """
    unit = np.power(10.0, positions)
    old = np.floor(h / unit + 1e-9) % 10.0
    return h + (digits - old) * unit


def diversity(H: np.ndarray) -> float:
    """Population spread: mean over segments of std(h_i) / mean(h_i) (0 for identical copies)."""
    mean = H.mean(axis=0)
    return float(np.mean(H.std(axis=0) / np.where(mean > 0, mean, 1.0)))


def n_unique(H: np.ndarray) -> int:
    """Number of distinct individuals (exact row equality)."""
    return int(np.unique(H, axis=0).shape[0])


def finite_or_nan(x: float) -> float:
    """``x`` when finite, else NaN: history entries before anything is feasible."""
    return float(x) if math.isfinite(x) else math.nan
