"""What the pins did, against what was planned: step logs → executed motion → figures.

A :class:`StepLog` holds, per axis, the clock cycle of every step rising edge and the direction
sampled with it, whichever backend produced them (the golden model's prediction or a cocotb
monitor on the RTL's pins). :func:`analyse` compares it with the float trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sw.trajectory import PiecewiseCubic

__all__ = ["AxisExecution", "ExecutionReport", "StepLog", "analyse", "compare_logs", "counts_at"]


@dataclass
class StepLog:
    """Step edges per axis.

    Attributes
    ----------
    clk_hz : float
        Core clock [Hz].
    tick_log2 : int
        Interpolator tick = 2**tick_log2 cycles.
    start_cycle : int
        Cycle at which trajectory tick 0 begins.
    edges : list of ndarray (int64), one per axis
        Cycle of each step rising edge, increasing.
    dirs : list of ndarray (int8), one per axis
        +1 or -1 per edge (the dir pin sampled at the edge).
    initial : list of int
        Position counter per axis before the first edge [steps].
    """

    clk_hz: float
    tick_log2: int
    start_cycle: int
    edges: list[np.ndarray]
    dirs: list[np.ndarray]
    initial: list[int]

    @property
    def n_axes(self) -> int:
        return len(self.edges)

    def n_steps(self, axis: int) -> int:
        return int(self.edges[axis].size)


def compare_logs(a: StepLog, b: StepLog) -> dict[str, int]:
    """Edge-by-edge comparison of two runs of the same program, from each run's tick 0 on.

    Two backends may start the program at different absolute cycles (the host's polling before
    the start need not take the same cycles on every simulator), so edges are compared relative
    to each log's ``start_cycle``: the same cycle offset and direction for every step, and the
    same position on every axis at the start. Returns the number of edges compared and of
    mismatches (an edge present in one log only counts once).
    """
    compared = mismatches = 0
    for axis in range(a.n_axes):
        if counts_at(a, axis, [a.start_cycle - 1])[0] != counts_at(b, axis, [b.start_cycle - 1])[0]:
            mismatches += 1
        ka = a.edges[axis] >= a.start_cycle
        kb = b.edges[axis] >= b.start_cycle
        ea, da = a.edges[axis][ka] - a.start_cycle, a.dirs[axis][ka]
        eb, db = b.edges[axis][kb] - b.start_cycle, b.dirs[axis][kb]
        n = min(ea.size, eb.size)
        compared += max(ea.size, eb.size)
        mismatches += int(np.count_nonzero((ea[:n] != eb[:n]) | (da[:n] != db[:n])))
        mismatches += abs(int(ea.size) - int(eb.size))
    return {"edges_compared": compared, "mismatches": mismatches}


def counts_at(log: StepLog, axis: int, cycles: np.ndarray) -> np.ndarray:
    """Position [steps] of ``axis`` just after each of ``cycles`` (edges at that cycle count)."""
    e = log.edges[axis]
    cum = np.concatenate([[0], np.cumsum(log.dirs[axis].astype(np.int64))])
    idx = np.searchsorted(e, np.asarray(cycles, dtype=np.int64), side="right")
    return log.initial[axis] + cum[idx]


@dataclass
class AxisExecution:
    name: str
    expected_at_waypoints: list[int]
    observed_at_waypoints: list[int]
    max_abs_error_steps: float
    steps_emitted: int
    peak_velocity_ratio: float
    peak_accel_ratio: float
    quantisation_v: float  # documented estimator bound, in units of the limit
    quantisation_a: float

    @property
    def waypoint_errors(self) -> list[int]:
        return [o - e for o, e in zip(self.observed_at_waypoints, self.expected_at_waypoints,
                                       strict=True)]


@dataclass
class ExecutionReport:
    axes: list[AxisExecution]
    window_s: float
    ticks: int
    series: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    @property
    def max_waypoint_error(self) -> int:
        return max(max((abs(x) for x in a.waypoint_errors), default=0) for a in self.axes)

    @property
    def max_abs_error_steps(self) -> float:
        return max(a.max_abs_error_steps for a in self.axes)


def analyse(
    log: StepLog,
    traj: PiecewiseCubic,
    steps_per_unit: np.ndarray,
    names: list[str],
    vmax: np.ndarray,
    amax: np.ndarray,
    *,
    latency_cycles: int,
    window_s: float = 0.1,
) -> ExecutionReport:
    """Executed against planned, per axis.

    The executed position is read at every tick boundary plus the core's fixed step latency
    (``latency_cycles``: from the tick at which the commanded integer position changes to the
    step edge on the pin) and compared with ``traj(t)·steps_per_unit`` [steps]. Waypoints are
    read the same way at their (tick-aligned) times and compared with the rounded taught
    position. Velocity and acceleration are estimated from the pulse train by counting steps
    over a sliding window of ``window_s`` (central differences of the windowed count); counting
    quantises the estimate by up to one step per window, i.e. ±1/W [steps/s] for velocity and
    ±2/W² [steps/s²] for acceleration: those bounds are reported beside the peaks.
    """
    spu = np.asarray(steps_per_unit, dtype=float)
    tick_cycles = 1 << log.tick_log2
    tick_hz = log.clk_hz / tick_cycles
    n_ticks = round(traj.duration * tick_hz)
    ticks = np.arange(n_ticks + 1)
    t = np.minimum(ticks / tick_hz, traj.breaks[-1])
    cyc = log.start_cycle + ticks * tick_cycles + latency_cycles
    planned = traj.evaluate(t) * spu  # (ticks, axes) [steps]
    wp_ticks = np.rint(traj.knot_times * tick_hz).astype(np.int64)
    w = max(1, round(window_s * tick_hz))
    W = w / tick_hz
    series: dict[str, np.ndarray] = {"t_s": t}
    axes = []
    for a in range(log.n_axes):
        counts = counts_at(log, a, cyc).astype(float)
        err = counts - planned[:, a]
        # windowed count differences → velocity [steps/s], then acceleration [steps/s²]
        vel = np.full(counts.shape, np.nan)
        vel[w:-w] = (counts[2 * w :] - counts[: -2 * w]) / (2 * W)
        acc = np.full(counts.shape, np.nan)
        acc[2 * w : -2 * w] = (vel[3 * w : -w] - vel[w : -3 * w]) / (2 * W)
        vlim = vmax[a] * spu[a]
        alim = amax[a] * spu[a]
        expected = [round(float(x)) for x in traj.evaluate(traj.knot_times)[:, a] * spu[a]]
        observed = [int(c) for c in counts_at(log, a, log.start_cycle + wp_ticks * tick_cycles
                                              + latency_cycles)]
        axes.append(AxisExecution(
            name=names[a],
            expected_at_waypoints=expected,
            observed_at_waypoints=observed,
            max_abs_error_steps=float(np.max(np.abs(err))),
            steps_emitted=log.n_steps(a),
            peak_velocity_ratio=float(np.nanmax(np.abs(vel)) / vlim) if n_ticks > 2 * w else 0.0,
            peak_accel_ratio=float(np.nanmax(np.abs(acc)) / alim) if n_ticks > 4 * w else 0.0,
            quantisation_v=float(1 / W / vlim),
            quantisation_a=float(2 / W**2 / alim),
        ))
        series[f"{names[a]}.executed"] = counts
        series[f"{names[a]}.planned"] = planned[:, a]
        series[f"{names[a]}.error"] = err
        series[f"{names[a]}.velocity"] = vel
        series[f"{names[a]}.acceleration"] = acc
    return ExecutionReport(axes, W, n_ticks, series)
