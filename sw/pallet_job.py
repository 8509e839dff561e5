"""A pallet job: a :class:`~sw.pallet.PalletPattern` on a job's axes, planned box by box.

The pattern comes from documented defaults (:data:`DEFAULT_PALLET`, sized for the seed job's
travel), optionally a ``[pallet]`` table in a separate TOML file (the job loader refuses
unknown tables, so the pattern does not live in the job file), then command-line overrides.
Travel ranges come from the job's axes, which must be named x, y, z, r.

One box's work cycle, from where the previous one ended (``return``, above the pick station)::

    return -> pick                               (z down; stop: the gripper closes)
    pick -> lift -> above_place -> place         (vias passed at speed; stop: the gripper opens)
    place -> retreat -> return                   (back above the pick station; stop)

Each move is planned synchronised over all axes with every requested method through
:func:`sw.plan.run.plan_problem` (exact limit check, lower bounds, optional tick alignment), and
its position is checked exactly against the travel ranges. The cycle time is the motion time
plus one gripper time per close and per open.
"""

from __future__ import annotations

import math
import time
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sw.job import Job
from sw.pallet import AXES, PalletError, PalletPattern
from sw.plan.problem import PlanProblem
from sw.plan.result import PlanResult
from sw.plan.run import plan_problem
from sw.trajectory import PiecewiseCubic

__all__ = [
    "DEFAULT_PALLET",
    "BoxCycle",
    "PalletPlan",
    "cycle_moves",
    "load_pallet_table",
    "pallet_for_job",
    "plan_pallet",
    "position_range",
]

DEFAULT_PALLET: Mapping[str, Any] = {
    "rows": 4,
    "columns": 3,
    "layers": 2,
    "box_size": (40.0, 30.0, 25.0),
    "origin": (20.0, -60.0, -100.0),
    "pick": (-120.0, 0.0, 0.0, 0.0),
    "approach_height": 50.0,
    "rotate_alternate_layers": True,
    "place_r": 0.0,
    "gap": 0.0,
}
"""The default pattern, in the job's units (the seed job: its x, y, z, r in degrees).

4 rows x 3 columns of 40 x 30 x 25 boxes (3 x 40 = 4 x 30, so the turned odd layers interlock
on the same 120 x 120 footprint), 2 layers: 24 boxes; pallet corner (20, -60), top surface at
z = -100; pick station at (-120, 0), box top at z = 0; approach 50 above pick and place."""

_KEYS = tuple(DEFAULT_PALLET)


class _Error(PalletError):
    pass


def load_pallet_table(path: str | Path) -> dict[str, Any]:
    """The ``[pallet]`` table of a TOML file, keys checked (values: by the pattern).

    Raises
    ------
    PalletError
        Unreadable file, bad TOML, no ``[pallet]`` table, other top-level tables or unknown keys;
        the message names the file and the key.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise _Error(f"{p}: cannot read the pallet file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise _Error(f"{p}: not valid TOML ({exc})") from None
    if set(data) != {"pallet"} or not isinstance(data["pallet"], dict):
        raise _Error(f"{p}: must hold exactly one [pallet] table, not {sorted(data)!r}")
    table = data["pallet"]
    unknown = sorted(set(table) - set(_KEYS))
    if unknown:
        raise _Error(f"{p}: pallet.{unknown[0]} is not a pallet key; allowed: {', '.join(_KEYS)}")
    return {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}


def pallet_for_job(job: Job, *layers: Mapping[str, Any]) -> PalletPattern:
    """The pattern of :data:`DEFAULT_PALLET` updated by each mapping in turn, on ``job``'s travel.

    Raises
    ------
    PalletError
        If the job's axes are not x, y, z, r, or the pattern is invalid.
    """
    if job.axis_names != list(AXES):
        raise _Error(f"A pallet job needs the axes {list(AXES)} in that order, not "
                     f"{job.axis_names!r}")
    args = dict(DEFAULT_PALLET)
    for layer in layers:
        for k, v in layer.items():
            if k not in _KEYS:
                raise _Error(f"{k} is not a pallet key; allowed: {', '.join(_KEYS)}")
            args[k] = v
    travel = {a.name: (a.travel_min, a.travel_max) for a in job.axes}
    return PalletPattern(travel=travel, **args)


def cycle_moves(pattern: PalletPattern, box: int) -> list[tuple[np.ndarray, tuple[str, ...]]]:
    """The three moves of box ``box``'s cycle: (waypoints, shape (k, 4), kinds) each."""
    wps = {w.role: w.position for w in pattern.waypoints()[6 * box : 6 * box + 6]}
    routes = (("return", "pick"), ("pick", "lift", "above_place", "place"),
              ("place", "retreat", "return"))
    out = []
    for route in routes:
        q = np.array([wps[r] for r in route], dtype=float)
        out.append((q, ("stop",) + ("via",) * (len(route) - 2) + ("stop",)))
    return out


def position_range(traj: PiecewiseCubic) -> tuple[np.ndarray, np.ndarray]:
    """Exact min and max position of every axis over the whole trajectory, shape (n_axes,) each.

    Each cubic piece's extremes lie at its ends or where its derivative vanishes inside it.
    """
    c = traj.coeffs  # (4, n_pieces, n_axes), highest power first, local variable u
    widths = np.diff(traj.breaks)
    cand = [np.zeros_like(c[0]), np.broadcast_to(widths[:, None], c[0].shape)]
    a, b, d = 3 * c[0], 2 * c[1], c[2]
    disc = b * b - 4 * a * d
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        for r in ((-b + sq) / (2 * a), (-b - sq) / (2 * a),
                  np.where(b != 0, -d / b, np.nan)):  # the last: a == 0 (quadratic piece)
            cand.append(r)
    lo = np.full(c.shape[2], np.inf)
    hi = np.full(c.shape[2], -np.inf)
    for u in cand:
        u = np.where(np.isfinite(u) & (u >= 0) & (u <= widths[:, None]), u, 0.0)
        p = ((c[0] * u + c[1]) * u + c[2]) * u + c[3]
        lo = np.minimum(lo, p.min(axis=0))
        hi = np.maximum(hi, p.max(axis=0))
    return lo, hi


@dataclass
class BoxCycle:
    """One box's cycle with one method: move durations, cycle time, worst limit ratios."""

    box: int
    move_s: list[float]
    cycle_s: float
    max_ratio: dict[str, float]
    feasible: bool


@dataclass
class PalletPlan:
    """Every box planned with every method (see :func:`plan_pallet`)."""

    pattern: PalletPattern
    gripper_s: float
    tick_hz: float | None
    cycles: dict[str, list[BoxCycle]] = field(default_factory=dict)
    wall_s: dict[str, float] = field(default_factory=dict)

    def total_s(self, method: str) -> float:
        """Time to fill the pallet [s] (sum of the cycles; the approach from home excluded)."""
        return float(sum(c.cycle_s for c in self.cycles[method]))

    def boxes_per_hour(self, method: str) -> float:
        """Throughput over the whole pallet [boxes/h]."""
        return 3600.0 * len(self.cycles[method]) / self.total_s(method)


def plan_pallet(job: Job, pattern: PalletPattern, methods: Sequence[str], *,
                gripper_s: float = 0.2, tick_hz: float | None = None, seed: int = 1,
                budget: int | None = None) -> PalletPlan:
    """Plan every box's cycle with every method; raise if any move breaks a limit or travel.

    Parameters
    ----------
    job : Job
        Limits and travel per axis.
    pattern : PalletPattern
    methods : sequence of str
        Duration planners (:data:`sw.plan.PLANNERS`), e.g. ``("baseline", "optimal")``.
    gripper_s : float
        Time of one gripper close or open [s], non-negative; added twice per cycle.
    tick_hz : float or None
        Round every segment up to whole ticks of this rate (still feasible), or not at all.
    seed, budget : int
        Planner seed and evaluation budget (default: the job's).

    Raises
    ------
    RuntimeError
        A planned move that the exact check finds beyond a limit (a planner bug).
    PalletError
        A planned move that leaves the travel range (the pattern is too close to its edge).
    """
    if type(gripper_s) not in (int, float) or not math.isfinite(gripper_s) or gripper_s < 0:
        raise _Error(f"Gripper time must be a non-negative number of seconds, not {gripper_s!r}")
    budget = job.planner.budget if budget is None else budget
    lo_t = np.array([a.travel_min for a in job.axes])
    hi_t = np.array([a.travel_max for a in job.axes])
    plan = PalletPlan(pattern, float(gripper_s), tick_hz)
    for method in methods:
        t0 = time.perf_counter()
        cache: dict[bytes, PlanResult] = {}
        out = []
        for box in range(pattern.n_boxes):
            results = []
            for q, kinds in cycle_moves(pattern, box):
                key = q.tobytes()
                if key not in cache:  # every box's first move is the same
                    problem = PlanProblem(q, job.vmax, job.amax, job.jmax, job.planner.model,
                                          budget, job.axis_names)
                    res = plan_problem(problem, method, seed=seed, budget=budget, kinds=kinds,
                                       show_progress=False, tick_hz=tick_hz)
                    if not res.feasible:
                        raise RuntimeError(
                            f"{method}: box {box} move through {q.tolist()} fails the exact "
                            f"check: ratios {res.max_ratio}, waypoint error "
                            f"{res.waypoint_error}, continuous {res.continuous}")
                    lo, hi = position_range(res.trajectory)
                    out_of = [f"{a} {lo[i]:g}..{hi[i]:g} (travel {lo_t[i]:g}..{hi_t[i]:g})"
                              for i, a in enumerate(job.axis_names)
                              if lo[i] < lo_t[i] - 1e-9 or hi[i] > hi_t[i] + 1e-9]
                    if out_of:
                        raise _Error(f"Box {box}: the {method} move through {q.tolist()} "
                                     f"leaves the travel range: {'; '.join(out_of)}")
                    cache[key] = res
                results.append(cache[key])
            ratio = {k: max(r.max_ratio[k] for r in results) for k in ("v", "a", "j")}
            moves = [r.total_s for r in results]
            out.append(BoxCycle(box, moves, float(sum(moves)) + 2 * gripper_s, ratio,
                                all(r.feasible for r in results)))
        plan.cycles[method] = out
        plan.wall_s[method] = time.perf_counter() - t0
    return plan
