"""``paper-ga``: the paper's improved genetic algorithm (its method 3), implemented faithfully.

What the paper specifies, and what this module does:

- Real-coded individuals: the vector ``h`` of segment durations [s], drawn uniformly inside
  ``problem.h_bounds()`` and clipped back into it after every operator.
- Fitness, eq. 15: ``f = 1/Σh`` when every velocity / acceleration / jerk ratio is ≤ 1, else
  ``f = 1/Σh_max``, which no feasible individual inside the box can fall below.
- Selection, eqs. 10–11, with elitism: above-average individuals survive; one below the mean
  survives when ``P_i = f_i / Σ_below f_k`` beats a fresh uniform ``r``. The best individual
  always survives and is copied unchanged into the next generation.
- Adaptive crossover, eq. 12 (``Pc1 > Pc2 > Pc3``), on random pairs; whole arithmetic crossover
  ``c1 = αa + (1−α)b``, ``c2 = (1−α)a + αb`` with one ``α ~ U(0, 1)`` per pair.
- Adaptive mutation, eq. 13 (``Pm1 > Pm2``), per gene, with the "high-order digit" change for
  ``f ≤ f_avg`` and the "low-order digit" change for ``f > f_avg``.

Where the paper is silent (documented choices, see ``docs/ga.md``):

- Refill: after selection the population is topped up to its size with copies of survivors
  drawn uniformly at random (with replacement). Selection thus reproduces what survived; it is
  this step that lets copies of the best individual take over the population.
- Mutation fitness: eq. 13 uses the fitness the individual carried into crossover (the parent's
  fitness in its slot); evaluating children before mutating them would double the cost.
- Digits: a duration is read as a decimal number of seconds. A high-order change replaces the
  digit at one of the two most significant places of the search range (for ``h_max`` < 10 s, the
  units and the tenths of a second) by a uniform random digit; a low-order change replaces the
  digit at 1 ms or 0.1 ms (the paper prints durations to 0.1 ms).
- Only changed individuals are evaluated again (the fitness is deterministic), so a frozen
  population spends almost no budget per generation; ``max_generations`` caps the loop.

It is faithful even where that performs badly: on the paper's case the population collapses onto
copies of its best individual and the search freezes. Every generation records best and mean
total, diversity, distinct individuals and the Pc / Pm actually applied, in ``notes``.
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
    crossover_probability,
    digit_mutation,
    diversity,
    finite_or_nan,
    mutation_probability,
    n_unique,
    paper_fitness,
    search_box,
    survivors,
)
from sw.plan.problem import BudgetExhausted, PlannerOutput

__all__ = ["PaperGAParams", "plan_paper_ga"]


@dataclass(frozen=True)
class PaperGAParams:
    """Parameters of the faithful GA (the paper gives no values; these are common AGA choices).

    Attributes
    ----------
    pop_size : int
        Individuals per generation.
    pc : tuple of float
        ``(Pc1, Pc2, Pc3)`` for eq. 12, Pc1 > Pc2 > Pc3, per pair.
    pm : tuple of float
        ``(Pm1, Pm2)`` for eq. 13, Pm1 > Pm2, per gene.
    low_positions : tuple of int
        Decimal places [log10 s] of the "low-order digit" change.
    max_generations : int
        Hard cap on generations (a frozen population evaluates next to nothing).
    """

    pop_size: int = 40
    pc: tuple[float, float, float] = (0.9, 0.6, 0.3)
    pm: tuple[float, float] = (0.1, 0.01)
    low_positions: tuple[int, ...] = (-3, -4)
    max_generations: int = 5000

    def __post_init__(self) -> None:
        if not isinstance(self.pop_size, int) or self.pop_size < 2:
            raise ValueError(f"Population size must be an integer ≥ 2, not {self.pop_size!r}")
        pc1, pc2, pc3 = self.pc
        if not 1.0 >= pc1 > pc2 > pc3 >= 0.0:
            raise ValueError(
                f"Crossover probabilities must obey 1 ≥ Pc1 > Pc2 > Pc3 ≥ 0, not {self.pc!r}"
            )
        pm1, pm2 = self.pm
        if not 1.0 >= pm1 > pm2 >= 0.0:
            raise ValueError(
                f"Mutation probabilities must obey 1 ≥ Pm1 > Pm2 ≥ 0, not {self.pm!r}"
            )


def high_positions(h_max: np.ndarray) -> tuple[int, int]:
    """The two most significant decimal places [log10 s] of the search range ``h_max`` [s]."""
    top = math.floor(math.log10(float(np.max(h_max))))
    return top, top - 1


def _stats(H: np.ndarray, f: np.ndarray, f_inf: float) -> tuple[float, float, float]:
    feasible = f > f_inf
    if not np.any(feasible):
        return math.inf, math.nan, 0.0
    totals = H[feasible].sum(axis=1)
    return float(totals.min()), float(totals.mean()), float(feasible.mean())


def plan_paper_ga(
    problem: Any,
    *,
    seed: int,
    budget: int,
    progress: Progress | None = None,
    params: PaperGAParams | None = None,
) -> PlannerOutput:
    """Minimise ``Σh`` with the paper's improved GA, exactly as published.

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
    params : PaperGAParams or None
        Defaults to ``PaperGAParams()``.

    Returns
    -------
    PlannerOutput
        ``durations`` of the best individual [s] (feasible whenever any individual was);
        ``history`` per generation ``(best feasible Σh, mean feasible Σh)`` [s] (NaN before any
        feasible one); ``notes`` with the per-generation traces and the measured stall.
    """
    check_planner_args(problem, seed, budget)
    p = params or PaperGAParams()
    rng = np.random.default_rng(seed)
    ev = BudgetedEvaluator(problem, budget, progress)
    lo, hi = search_box(problem)
    n_seg = int(problem.n_segments)
    f_inf = 1.0 / float(hi.sum())
    high = np.array(high_positions(hi))
    low = np.array(p.low_positions)

    H = rng.uniform(lo, hi, size=(p.pop_size, n_seg))
    H = H[: min(p.pop_size, budget)]
    f = paper_fitness(H, ev.ratios(H), hi)
    N = H.shape[0]

    trace: dict[str, list[float]] = {
        k: [] for k in ("best_total_s", "mean_total_s", "feasible_fraction", "diversity",
                        "unique", "near_elite", "pc_mean", "pm_mean", "crossovers_effective",
                        "genes_mutated", "mean_step", "evaluated")
    }
    history: list[tuple[float, float]] = []
    generation = 0
    try:
        while True:
            best, mean, feas = _stats(H, f, f_inf)
            history.append((finite_or_nan(best), mean))
            trace["best_total_s"].append(finite_or_nan(best))
            trace["mean_total_s"].append(mean)
            trace["feasible_fraction"].append(feas)
            trace["diversity"].append(diversity(H))
            trace["unique"].append(n_unique(H))
            # Share of the population that is a copy of the best (within 0.1 % per gene).
            h_best = H[int(np.argmax(f))]
            trace["near_elite"].append(float(np.mean(np.all(np.abs(H / h_best - 1) < 1e-3, 1))))
            if ev.remaining <= 0 or generation >= p.max_generations or N < 2:
                break
            generation += 1
            f_avg, f_min, f_max = float(f.mean()), float(f.min()), float(f.max())
            elite = int(np.argmax(f))

            # Eqs. 10–11 plus elitism, then refill with uniform copies of the survivors.
            keep = survivors(f, rng.random(N))
            keep[elite] = True
            alive = np.flatnonzero(keep)
            pool = np.concatenate([alive, rng.choice(alive, N - alive.size)])
            pool = pool[rng.permutation(N)]
            Hp, fp = H[pool], f[pool]

            # Eq. 12 on consecutive pairs of the shuffled pool.
            a, b = np.arange(0, N - 1, 2), np.arange(1, N, 2)
            Pc = crossover_probability(np.maximum(fp[a], fp[b]), f_avg, f_min, f_max, p.pc)
            cross = rng.random(a.size) < Pc
            alpha = rng.random(a.size)[:, None]
            Hc = Hp.copy()
            Hc[a[cross]] = (alpha * Hp[a] + (1 - alpha) * Hp[b])[cross]
            Hc[b[cross]] = ((1 - alpha) * Hp[a] + alpha * Hp[b])[cross]
            distinct = np.any(Hp[a] != Hp[b], axis=1)

            # Eq. 13 per gene: large change below the mean, small change above it.
            Pm = mutation_probability(fp, f_avg, f_max, p.pm)
            hit = rng.random((N, n_seg)) < Pm[:, None]
            pos = np.where((fp <= f_avg)[:, None], rng.choice(high, (N, n_seg)),
                           rng.choice(low, (N, n_seg)))
            mutated = digit_mutation(Hc, pos, rng.integers(0, 10, (N, n_seg)).astype(float))
            Hc = np.clip(np.where(hit, mutated, Hc), lo, hi)

            # Elitism: the best individual enters the next generation unchanged, in slot 0.
            Hc[0], fc = H[elite], fp.copy()
            fc[0] = f[elite]
            changed = np.flatnonzero(np.any(Hc != Hp, axis=1) & (np.arange(N) > 0))
            if changed.size:
                R = ev.ratios(Hc[changed])
                done = changed[: R.shape[0]]
                fc[done] = paper_fitness(Hc[done], R, hi)
                undone = changed[R.shape[0]:]
                Hc[undone] = Hp[undone]  # out of budget: these children are never born
            H, f = Hc, fc

            trace["pc_mean"].append(float(Pc.mean()) if Pc.size else math.nan)
            trace["pm_mean"].append(float(Pm.mean()))
            trace["crossovers_effective"].append(int(np.sum(cross & distinct)))
            trace["genes_mutated"].append(int(hit.sum()))
            # How far the operators moved the population (relative change per gene).
            trace["mean_step"].append(float(np.mean(np.abs(Hc - Hp) / Hp)))
            trace["evaluated"].append(int(changed.size))
    except BudgetExhausted:
        pass  # the problem's own counter agrees with ours; the current population stands
    finally:
        if progress is not None:
            progress.close()

    best_row = int(np.argmax(f))
    notes = _stall_notes(trace, generation, f[best_row] > f_inf)
    notes["params"] = asdict(p)
    notes["trace"] = trace
    return PlannerOutput(
        durations=H[best_row].copy(), history=history, evaluations=ev.used, notes=notes
    )


def _stall_notes(trace: dict[str, list[float]], generations: int, feasible: bool) -> dict:
    """Summaries that make the freeze visible: when the best stopped moving, final Pc / Pm."""
    best = np.array(trace["best_total_s"], dtype=float)
    final = best[-1] if best.size else math.nan
    # First generation from which the best total never improves by another 0.1 %.
    stall = 0
    if math.isfinite(final):
        within = np.flatnonzero(~(best <= final * 1.001))
        stall = int(within[-1] + 1) if within.size else 0
    # Collapse: at least half the population are (near) copies of the best individual.
    collapsed = np.flatnonzero(np.array(trace["near_elite"]) >= 0.5)
    tail = slice(-max(1, len(trace["pc_mean"]) // 10), None)
    return {
        "feasible": bool(feasible),
        "generations": generations,
        "best_total_s": float(final),
        "stall_generation": stall,
        "collapse_generation": int(collapsed[0]) if len(collapsed) else None,
        "final_pc_mean": float(np.mean(trace["pc_mean"][tail])) if trace["pc_mean"] else None,
        "final_pm_mean": float(np.mean(trace["pm_mean"][tail])) if trace["pm_mean"] else None,
        "final_effective_crossovers": (
            float(np.mean(trace["crossovers_effective"][tail])) if trace["pc_mean"] else None
        ),
        "final_mean_step": float(np.mean(trace["mean_step"][tail])) if trace["pc_mean"] else None,
        "final_near_elite": float(np.mean(trace["near_elite"][tail])),
        "final_diversity": trace["diversity"][-1] if trace["diversity"] else None,
    }
