"""``ga+``: our genetic algorithm: the paper's ideas, plus what stops the search from freezing.

The faithful ``paper-ga`` collapses onto copies of its best individual and freezes (see
``docs/ga.md``). This planner keeps the paper's structure (real coding, elitism, crossover and
mutation whose strength depends on fitness relative to the mean, as eqs. 12–13) and changes five
things, each against one cause of the stall:

1. **Repair by uniform time scaling.** Every individual is a *shape*: its fitness is
   ``1 / feasible_total(h)``, the total after the minimal uniform time scale that makes it
   feasible. No individual is infeasible, no fitness is a flat penalty, and since scaling is
   exact the search runs over shapes only: individuals live as ``log h`` with zero mean.
2. **Diversity preservation.** Survivors are chosen best-first among parents and children, but
   a candidate closer than ``dup_tol`` (max-norm in ``log h``) to an already chosen one is
   dropped, so copies of the elite cannot fill the population.
3. **Restarts on stagnation.** When the best has not improved by ``restart_tol`` for
   ``patience`` generations, everything in the GA population but the elite is replaced by fresh
   random shapes (the local search below keeps its state).
4. **Adaptive rates with floors.** Eq. 12 / 13 style rates fall as fitness rises above the mean,
   but never below the floors (second entries of ``pc_range`` / ``pm_range``): the strong
   individuals keep breeding.
5. **Local refinement of the elite.** Each generation also samples ``n_local`` shapes from a
   CMA-ES (Hansen's (μ/μ_w, λ) with default constants) whose mean starts at the elite and is
   moved to any better shape the GA finds. Its learnt covariance walks the narrow valley where
   several velocity / acceleration / jerk limits bind at once, which isotropic mutation only
   crawls along. On the paper's case this and the repair carry the result (ablation in
   ``docs/ga.md``); 2–4 change nothing measurable there and are kept for multi-modal jobs.

Each generation costs one ``feasible_total`` call on ``pop_size + n_local`` rows; the last call
is cut to whatever budget remains. The returned durations are the best shape scaled to its
feasible total, so they meet every limit (ratio 1 on the binding one).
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
    search_box,
)
from sw.plan.problem import BudgetExhausted, PlannerOutput

__all__ = ["GAPlusParams", "plan_ga_plus", "unique_best_first"]


@dataclass(frozen=True)
class GAPlusParams:
    """Parameters of ``ga+`` (lengths in ``log h`` are relative changes of durations).

    Attributes
    ----------
    pop_size : int
        GA children per generation, and survivors kept.
    n_local : int
        Samples around the elite per generation (local refinement); 0 switches it off.
    pc_range : tuple of float
        Crossover probability for the weakest and for the best pair; the floor is the second.
    pm_range : tuple of float
        Per-gene mutation probability below the mean and for the best; the floor is the second.
    sigma_range : tuple of float
        Mutation step [log h] below the mean ("large") and for the best ("small").
    blx_alpha : float
        BLX-α blend crossover in ``log h``.
    dup_tol : float
        Two shapes closer than this in max-norm ``log h`` count as copies.
    patience : int
        Generations without improvement before a restart.
    restart_tol : float
        Relative improvement of the best total that counts as progress.
    local_sigma0 : float
        Initial step of the local refinement [log h].
    """

    pop_size: int = 40
    n_local: int = 20
    pc_range: tuple[float, float] = (0.9, 0.5)
    pm_range: tuple[float, float] = (0.5, 0.15)
    sigma_range: tuple[float, float] = (0.3, 0.03)
    blx_alpha: float = 0.3
    dup_tol: float = 1e-3
    patience: int = 100
    restart_tol: float = 1e-5
    local_sigma0: float = 0.05

    def __post_init__(self) -> None:
        for name in ("pop_size", "patience"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 2:
                raise ValueError(f"{name} must be an integer ≥ 2, not {v!r}")
        if not isinstance(self.n_local, int) or self.n_local == 1 or self.n_local < 0:
            raise ValueError(f"n_local must be 0 (no refinement) or an integer ≥ 2, not "
                             f"{self.n_local!r}")
        for name in ("pc_range", "pm_range"):
            hi, lo = getattr(self, name)
            if not 1.0 >= hi >= lo >= 0.0:
                raise ValueError(f"{name} must be (high, floor) with 1 ≥ high ≥ floor ≥ 0, not "
                                 f"{getattr(self, name)!r}")
        if not self.dup_tol >= 0.0:
            raise ValueError(f"dup_tol must be ≥ 0, not {self.dup_tol!r}")
        big, small = self.sigma_range
        if not big >= small > 0.0:
            raise ValueError(f"sigma_range must be (large, small) with large ≥ small > 0, not "
                             f"{self.sigma_range!r}")


def unique_best_first(U: np.ndarray, cost: np.ndarray, k: int, tol: float) -> np.ndarray:
    """Indices of up to ``k`` rows of ``U``, best (lowest cost) first, no two within ``tol``.

    Parameters
    ----------
    U : ndarray, shape (n, d)
        Candidates (``log h`` shapes).
    cost : ndarray, shape (n,)
        Lower is better.
    k : int
        How many to keep at most.
    tol : float
        A candidate within ``tol`` (max-norm) of an already kept one is a copy and is dropped.
    """
    order = np.argsort(cost, kind="stable")
    kept: list[int] = []
    for i in order:
        if kept and np.min(np.max(np.abs(U[kept] - U[i]), axis=1)) < tol:
            continue
        kept.append(int(i))
        if len(kept) == k:
            break
    return np.array(kept, dtype=int)


def _ramp(rank_fitness: np.ndarray, high: float, floor: float) -> np.ndarray:
    """Eq. 12/13 shape on a 0..1 score (0 at or below the mean, 1 for the best), floored."""
    return high - (high - floor) * rank_fitness


def _score(cost: np.ndarray) -> np.ndarray:
    """0 at or below mean fitness, rising linearly to 1 for the best (fitness = 1/cost)."""
    f = 1.0 / cost
    f_avg, f_max = f.mean(), f.max()
    if f_max <= f_avg:
        return np.zeros_like(f)
    return np.clip((f - f_avg) / (f_max - f_avg), 0.0, 1.0)


def _center(U: np.ndarray) -> np.ndarray:
    # Scale invariance: only the shape matters, so fix the mean of log h to 0.
    return U - U.mean(axis=-1, keepdims=True)


class _LocalSearch:
    """CMA-ES around the elite: the local refinement (Hansen's default constants, (μ/μ_w, λ)).

    The mean starts at (and is moved to) the GA's elite; the covariance learns the narrow valley
    where several limits bind at once, which isotropic mutation only crawls along.
    """

    def __init__(self, center: np.ndarray, sigma0: float, lam: int) -> None:
        n = center.size
        self.n, self.lam, self.sigma0 = n, lam, sigma0
        self.mu = lam // 2
        w = math.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.w = w / w.sum()
        self.mueff = 1.0 / float(np.sum(self.w**2))
        self.cc = (4 + self.mueff / n) / (n + 4 + 2 * self.mueff / n)
        self.cs = (self.mueff + 2) / (n + self.mueff + 5)
        self.c1 = 2 / ((n + 1.3) ** 2 + self.mueff)
        self.cmu = min(1 - self.c1,
                       2 * (self.mueff - 2 + 1 / self.mueff) / ((n + 2) ** 2 + self.mueff))
        self.damps = 1 + 2 * max(0.0, math.sqrt((self.mueff - 1) / (n + 1)) - 1) + self.cs
        self.chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        self.reset(center)

    def reset(self, center: np.ndarray) -> None:
        self.mean = center.copy()
        self.sigma = self.sigma0
        self.C = np.eye(self.n)
        self.pc = np.zeros(self.n)
        self.ps = np.zeros(self.n)
        self.gen = 0

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        d2, B = np.linalg.eigh(self.C)
        self._B, self._D = B, np.sqrt(np.maximum(d2, 1e-20))
        self._y = (rng.standard_normal((self.lam, self.n)) * self._D) @ B.T
        return self.mean + self.sigma * self._y

    def update(self, cost: np.ndarray) -> None:
        """Tell the costs of the last ``sample`` (fewer rows if the budget ran out)."""
        if cost.size < self.mu:
            return
        self.gen += 1
        y = self._y[: cost.size][np.argsort(cost, kind="stable")[: self.mu]]
        yw = self.w @ y
        self.mean = self.mean + self.sigma * yw
        inv_sqrt = self._B @ np.diag(1 / self._D) @ self._B.T
        self.ps = (1 - self.cs) * self.ps + math.sqrt(self.cs * (2 - self.cs) * self.mueff) * (
            inv_sqrt @ yw)
        norm_ps = float(np.linalg.norm(self.ps))
        hs = norm_ps / math.sqrt(1 - (1 - self.cs) ** (2 * self.gen)) < (
            (1.4 + 2 / (self.n + 1)) * self.chi_n)
        self.pc = (1 - self.cc) * self.pc + hs * math.sqrt(
            self.cc * (2 - self.cc) * self.mueff) * yw
        self.C = ((1 - self.c1 - self.cmu) * self.C
                  + self.c1 * (np.outer(self.pc, self.pc)
                               + (1 - hs) * self.cc * (2 - self.cc) * self.C)
                  + self.cmu * (y.T * self.w) @ y)
        self.C = 0.5 * (self.C + self.C.T)
        self.sigma *= math.exp((self.cs / self.damps) * (norm_ps / self.chi_n - 1))
        self.sigma = float(np.clip(self.sigma, 1e-9, 1.0))


def _breed(
    U: np.ndarray, cost: np.ndarray, p: GAPlusParams, rng: np.random.Generator
) -> tuple[np.ndarray, float, float]:
    """``pop_size`` children of the population ``U`` (``log h`` shapes) and the mean Pc / Pm."""
    N = U.shape[0]
    score = _score(cost)
    # Binary tournaments pick parents; pair strength sets the crossover rate (eq. 12 shape).
    i, j = rng.integers(0, N, (2, p.pop_size))
    par = np.where(cost[i] <= cost[j], i, j)
    a, b = par[0::2], par[1::2]
    pc = _ramp(np.maximum(score[a], score[b]), *p.pc_range)
    A, B = U[a], U[b]
    lo_ab, d = np.minimum(A, B), np.abs(A - B)
    cross = (rng.random(a.size) < pc)[:, None]
    C1 = np.where(cross, rng.uniform(lo_ab - p.blx_alpha * d, lo_ab + (1 + p.blx_alpha) * d), A)
    C2 = np.where(cross, rng.uniform(lo_ab - p.blx_alpha * d, lo_ab + (1 + p.blx_alpha) * d), B)
    children = np.concatenate([C1, C2])
    # Mutation (eq. 13 shape): weak parents get frequent large steps, strong ones rarer small
    # steps, with floors so that the best still move.
    s_par = np.concatenate([score[a], score[b]])
    pm = _ramp(s_par, *p.pm_range)
    sigma = _ramp(s_par, *p.sigma_range)
    hit = rng.random(children.shape) < pm[:, None]
    children = children + hit * sigma[:, None] * rng.standard_normal(children.shape)
    return children, float(pc.mean()), float(pm.mean())


def plan_ga_plus(
    problem: Any,
    *,
    seed: int,
    budget: int,
    progress: Progress | None = None,
    params: GAPlusParams | None = None,
) -> PlannerOutput:
    """Minimise the feasible total with ``ga+`` (shape search with repair by time scaling).

    Parameters
    ----------
    problem : PlanProblem
        ``feasible_total`` and ``h_bounds`` are used (the box only seeds the first shapes);
        every evaluated row counts.
    seed : int
        Seed of the one random generator; the same seed gives the same run.
    budget : int
        Maximum number of individuals evaluated.
    progress : Progress or None
        Told about evaluations spent.
    params : GAPlusParams or None
        Defaults to ``GAPlusParams()``.

    Returns
    -------
    PlannerOutput
        ``durations`` [s]: the best shape scaled to its feasible total; ``history`` per
        generation ``(best feasible total, mean feasible total)`` [s] over the survivors;
        ``notes`` with restarts, local step size and diversity per generation.
    """
    check_planner_args(problem, seed, budget)
    p = params or GAPlusParams()
    rng = np.random.default_rng(seed)
    ev = BudgetedEvaluator(problem, budget, progress)
    lo, hi = search_box(problem)
    n_seg = int(problem.n_segments)

    def fresh(n: int) -> np.ndarray:
        return _center(np.log(rng.uniform(lo, hi, size=(n, n_seg))))

    U = fresh(min(p.pop_size, budget))
    cost = ev.feasible_total(np.exp(U))
    best_u, best_cost = U[np.argmin(cost)].copy(), float(cost.min())
    local = _LocalSearch(best_u, p.local_sigma0, p.n_local) if p.n_local else None
    history: list[tuple[float, float]] = []
    trace: dict[str, list[float]] = {"diversity": [], "local_sigma": [], "pc_mean": [],
                                     "pm_mean": []}
    restarts: list[int] = []
    last_gain, generation, restart_pending = 0, 0, False
    try:
        while True:
            history.append((best_cost, float(cost.mean())))
            trace["diversity"].append(diversity(np.exp(U)))
            trace["local_sigma"].append(local.sigma if local else math.nan)
            if ev.remaining <= 0:
                break
            generation += 1
            if restart_pending:
                children, pc_mean, pm_mean = fresh(p.pop_size), math.nan, math.nan
                restart_pending = False
            else:
                children, pc_mean, pm_mean = _breed(U, cost, p, rng)

            around = local.sample(rng) if local else np.empty((0, n_seg))
            cand = np.concatenate([_center(children), around])
            c_cost = ev.feasible_total(np.exp(cand))
            cand = cand[: c_cost.size]
            n_child = min(children.shape[0], c_cost.size)
            cand = _center(cand)
            if local is not None:
                local.update(c_cost[n_child:])
            if local is not None and n_child and c_cost[:n_child].min() < min(
                    best_cost, c_cost[n_child:].min(initial=np.inf)):
                # The GA found a better basin than the local search: move the search there.
                local.mean = cand[int(np.argmin(c_cost[:n_child]))].copy()

            allU, allc = np.concatenate([U, cand]), np.concatenate([cost, c_cost])
            keep = unique_best_first(allU, allc, p.pop_size, p.dup_tol)
            U, cost = allU[keep], allc[keep]
            if cost[0] < best_cost * (1 - p.restart_tol):
                last_gain = generation
            if cost[0] < best_cost:
                best_u, best_cost = U[0].copy(), float(cost[0])

            trace["pc_mean"].append(pc_mean)
            trace["pm_mean"].append(pm_mean)
            if generation - last_gain >= p.patience:
                # Stagnation: keep the elite, re-seed the rest of the GA population.
                # The fresh shapes are the next generation's children: still one call each.
                U, cost, restart_pending = U[:1], cost[:1], True
                # The local search keeps learning across GA restarts (resetting it wastes what
                # its covariance has learnt) unless its step has collapsed to nothing.
                if local is not None and local.sigma < 1e-4 * local.sigma0:
                    local.reset(best_u)
                restarts.append(generation)
                last_gain = generation
    except BudgetExhausted:
        pass
    finally:
        if progress is not None:
            progress.close()

    shape = np.exp(best_u)
    # A hair above the exact scale so round-off never leaves a ratio at 1 + 1e-16.
    durations = shape * (best_cost / shape.sum()) * (1.0 + 1e-12)
    notes = {
        "feasible": bool(np.isfinite(best_cost)),
        "generations": generation,
        "best_total_s": best_cost,
        "restarts": restarts,
        "params": asdict(p),
        "trace": trace,
    }
    return PlannerOutput(durations=durations, history=history, evaluations=ev.used, notes=notes)

