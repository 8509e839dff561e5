"""Search for the pass-through states (v, a) at the ``via`` waypoints of a chain of motions.

The total time of a chain (:mod:`sw.plan.jerk_chain`) is a sum of segment durations, and
segment ``k`` depends only on the states at its two ends: ``T = Σ_k S_k(x_k, x_{k+1})``. Given
a finite set of candidate states per waypoint, the best combination is therefore a shortest
path through a layered graph, found exactly by dynamic programming (:func:`chain_dp`) at the
cost of ``Σ_k |C_k| |C_{k+1}|`` ruckig solves. Both searches below are built on that move:

:func:`search_axis` (one axis)
    a global DP over a coarse (v, a) grid at every via waypoint, then repeated DPs over a
    small local grid around the incumbent whose spacing halves whenever it brings no gain.
:func:`search_sync` (all axes on one time base)
    the state of a waypoint has ``2 n_axes`` dimensions, too many for a grid, so each DP's
    candidates are the incumbent, a few steps along random directions (scaled by the limits)
    and along the last successful move; the step grows on success and shrinks on failure, and
    once it is tiny the search restarts from a random kick around the best chain found.
    Random *joint* directions matter: at the optimum several axes tie for the slowest in a
    segment, and only moving them together gains anything.

Both are local searches on a non-convex, non-smooth function: the result is the best chain
found, not a proven optimum (the lower bounds in :mod:`sw.bounds` say how far it can be).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from sw.plan.jerk_chain import SegmentSolver, project_state, state_valid

__all__ = ["chain_dp", "search_axis", "search_sync"]

State = tuple[np.ndarray, np.ndarray]
"""(v, a) of one waypoint, each shape (n_axes,)."""


def chain_dp(waypoints: np.ndarray, layers: Sequence[Sequence[State]],
             solver: SegmentSolver) -> tuple[float, list[int]]:
    """The best choice of one candidate state per waypoint (exact over the candidates).

    Parameters
    ----------
    waypoints : ndarray, shape (n_waypoints, n_axes)
        Positions [unit].
    layers : sequence of sequences of State
        Candidate states per waypoint (``layers[k][i] = (v, a)``).
    solver : SegmentSolver

    Returns
    -------
    total_s : float
        The shortest total [s] (``inf`` if no combination has a motion in every segment).
    choice : list of int
        The index of the chosen candidate in every layer.
    """
    q = [p.tolist() for p in np.asarray(waypoints, dtype=float)]
    lists = [[(v.tolist(), a.tolist()) for v, a in layer] for layer in layers]
    cost = np.zeros(len(lists[0]))
    back = []
    for k in range(len(lists) - 1):
        seg = np.empty((len(lists[k]), len(lists[k + 1])))
        for i, (v0, a0) in enumerate(lists[k]):
            solver.set_start(q[k], v0, a0)
            seg[i] = [solver.solve_to(q[k + 1], v1, a1) for v1, a1 in lists[k + 1]]
        total = cost[:, None] + seg
        back.append(np.argmin(total, axis=0))
        cost = total[back[-1], np.arange(total.shape[1])]
    end = int(np.argmin(cost))
    choice = [end]
    for b in reversed(back):
        choice.append(int(b[choice[-1]]))
    return float(cost[end]), choice[::-1]


def _rest(n_axes: int) -> State:
    return np.zeros(n_axes), np.zeros(n_axes)


def search_axis(
    waypoints: np.ndarray,
    stops: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    solver: SegmentSolver,
    *,
    grid: int = 15,
    local: int = 2,
    min_step: float = 1e-7,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pass-through states of one axis: coarse global DP, then shrinking local-grid DPs.

    Parameters
    ----------
    waypoints : ndarray, shape (n_waypoints, 1)
        Positions [unit].
    stops : ndarray of bool, shape (n_waypoints,)
        Waypoints held at rest (always the first and the last).
    limits : (vmax, amax, jmax), each ndarray shape (1,)
        Limits [unit/s], [unit/s²], [unit/s³].
    solver : SegmentSolver
        For this axis.
    grid : int
        Coarse grid points per dimension (v and a) of the global DP.
    local : int
        The local grid spans ``±local`` steps per dimension around the incumbent.
    min_step : float
        Stop when the local step falls below this fraction of the limits.

    Returns
    -------
    vel, acc : ndarray, shape (n_waypoints, 1)
        Velocity [unit/s] and acceleration [unit/s²] at every waypoint.
    """
    vmax, amax, jmax = limits
    n = waypoints.shape[0]
    vs = np.linspace(-vmax[0], vmax[0], grid)
    as_ = np.linspace(-amax[0], amax[0], grid)
    coarse = [(np.array([v]), np.array([a])) for v in vs for a in as_
              if state_valid(v, a, vmax[0], amax[0], jmax[0])]
    layers: list[list[State]] = [[_rest(1)] if stops[k] else coarse for k in range(n)]
    best, choice = chain_dp(waypoints, layers, solver)
    path = [layers[k][i] for k, i in enumerate(choice)]
    step = np.array([2.0 * vmax[0], 2.0 * amax[0]]) / (grid - 1)
    offsets = [(i, j) for i in range(-local, local + 1) for j in range(-local, local + 1)]
    rounds = 0
    while step[0] > min_step * vmax[0]:
        layers = []
        for k in range(n):
            if stops[k]:
                layers.append([_rest(1)])
                continue
            v0, a0 = path[k]
            cand = [project_state(v0 + i * step[0], a0 + j * step[1], vmax, amax, jmax)
                    for i, j in offsets]
            layers.append([path[k], *cand])
        total, choice = chain_dp(waypoints, layers, solver)
        new = [layers[k][i] for k, i in enumerate(choice)]
        if total < best - 1e-12:
            best, path = total, new
        else:
            step = step / 2.0
        rounds += 1
        if progress is not None:
            progress(rounds, rounds + 1)
    vel = np.array([p[0] for p in path])
    acc = np.array([p[1] for p in path])
    return vel, acc


def search_sync(
    waypoints: np.ndarray,
    stops: np.ndarray,
    limits: tuple[np.ndarray, np.ndarray, np.ndarray],
    solver: SegmentSolver,
    rng: np.random.Generator,
    *,
    iterations: int = 1200,
    directions: int = 4,
    start: tuple[np.ndarray, np.ndarray] | None = None,
    step0: float = 0.3,
    kick: float = 0.1,
    min_step: float = 1e-5,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Pass-through states of all axes on one time base: randomised DP pattern search.

    Parameters
    ----------
    waypoints : ndarray, shape (n_waypoints, n_axes)
        Positions [unit].
    stops : ndarray of bool, shape (n_waypoints,)
        Waypoints held at rest (always the first and the last).
    limits : (vmax, amax, jmax), each ndarray shape (n_axes,)
        Limits [unit/s], [unit/s²], [unit/s³].
    solver : SegmentSolver
        Synchronised, for all axes.
    rng : numpy.random.Generator
        Source of the search directions (seeded by the caller: results are reproducible).
    iterations : int
        DP rounds (each costs about ``7 (2 directions + 4)²`` solves per segment).
    directions : int
        Random directions per waypoint and round (each tried with + and − step).
    start : (vel, acc), optional
        Initial states, shape (n_waypoints, n_axes) each; default rest everywhere.
    step0, kick, min_step : float
        Initial step, restart kick and the step below which the search restarts, all as a
        fraction of (vmax, amax) per axis.

    Returns
    -------
    vel, acc : ndarray, shape (n_waypoints, n_axes)
        Velocity [unit/s] and acceleration [unit/s²] at every waypoint of the best chain.
    history : list of float
        Best total [s] after every round.
    """
    vmax, amax, jmax = limits
    n, n_axes = waypoints.shape
    scale = np.stack([vmax, amax])  # (2, n_axes): one unit of step per limit
    rest = _rest(n_axes)
    if start is None:
        path = [rest for _ in range(n)]
    else:
        path = [rest if stops[k] else project_state(start[0][k], start[1][k], vmax, amax, jmax)
                for k in range(n)]
    best, _ = chain_dp(waypoints, [[s] for s in path], solver)
    g_best, g_path = best, path
    momentum: list[np.ndarray] | None = None
    step = step0
    history = []
    for it in range(iterations):
        if step < min_step:  # converged: restart around the best chain found
            if best < g_best:
                g_best, g_path = best, path
            path = []
            for k in range(n):
                if stops[k]:
                    path.append(rest)
                    continue
                d = kick * rng.normal(size=(2, n_axes)) * scale
                path.append(project_state(g_path[k][0] + d[0], g_path[k][1] + d[1],
                                          vmax, amax, jmax))
            best, _ = chain_dp(waypoints, [[s] for s in path], solver)
            step, momentum = kick, None
        layers: list[list[State]] = []
        for k in range(n):
            if stops[k]:
                layers.append([rest])
                continue
            v0, a0 = path[k]
            cand = [path[k]]
            if momentum is not None:
                cand += [project_state(v0 + c * momentum[k][0], a0 + c * momentum[k][1],
                                       vmax, amax, jmax) for c in (0.5, 1.0, 2.0)]
            for _ in range(directions):
                d = rng.normal(size=(2, n_axes))
                d *= step / np.linalg.norm(d)
                d *= scale
                cand.append(project_state(v0 + d[0], a0 + d[1], vmax, amax, jmax))
                cand.append(project_state(v0 - d[0], a0 - d[1], vmax, amax, jmax))
            layers.append(cand)
        total, choice = chain_dp(waypoints, layers, solver)
        if total < best - 1e-12:
            new = [layers[k][i] for k, i in enumerate(choice)]
            momentum = [np.stack(new[k]) - np.stack(path[k]) for k in range(n)]
            best, path = total, new
            step *= 1.2
        else:
            step *= 0.7
        history.append(min(best, g_best))
        if progress is not None and it % 20 == 0:
            progress(it, iterations)
    if best < g_best:
        g_best, g_path = best, path
    vel = np.array([p[0] for p in g_path])
    acc = np.array([p[1] for p in g_path])
    return vel, acc, history
