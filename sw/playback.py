"""Playback: taught points → synchronised plan → fixed-point records → streamed and executed.

The ARM side of the paper's "teach and playback". Everything here runs unchanged on any
``RegisterBus`` backend; the only hardware facts it uses are the ones the core reports
(``CONFIG``, ``CLK_HZ``). Bad or unsafe programs are refused here, before any motion, with an
error naming the point and the field.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sw.check import limit_ratios
from sw.driver import AxisConfig, MotionDriver
from sw.formats import record_words
from sw.job import Job
from sw.plan.result import PlanResult
from sw.plan.run import plan_job
from sw.segments import SegmentRecord, pack, quantise

__all__ = [
    "PlaybackError", "PlaybackPlan", "PlaybackRun", "approach", "axis_configs", "execute",
    "prepare", "validate_points",
]

VMAX_MARGIN = 1.02
"""VMAX is set this much above the axis limit: the core refuses anything faster (bad_value), so
a plan that broke its velocity limit by more than quantisation would stop instead of running."""


class PlaybackError(ValueError):
    """A program that must not run: the message names the point, the field and the problem."""


@dataclass
class PlaybackPlan:
    """What will be streamed.

    Attributes
    ----------
    result : PlanResult
        The checked synchronised plan (tick-aligned waypoint times) [axis units].
    records : list of SegmentRecord
        Its fixed-point records; ``words`` packed for the FIFO.
    expected_steps : ndarray, shape (n_points, n_axes)
        The taught positions [steps]: what the counters must read at every waypoint.
    tick_hz : float
    """

    result: PlanResult
    records: list[SegmentRecord]
    words: list[int]
    expected_steps: np.ndarray
    steps_per_unit: np.ndarray
    tick_hz: float

    @property
    def record_words(self) -> int:
        return record_words(self.expected_steps.shape[1])


@dataclass
class PlaybackRun:
    """What the host saw while executing."""

    final_steps: list[int]
    faults: tuple[str, ...]
    warnings: tuple[str, ...]
    run_tick: int
    polls: int
    min_fifo_level: int | None
    host_wait_s: float

    @property
    def ok(self) -> bool:
        return not self.faults


def validate_points(job: Job, points_steps: np.ndarray) -> np.ndarray:
    """Taught points [steps] → [units], refusing non-finite, non-integer or out-of-travel values."""
    pts = np.asarray(points_steps)
    n_axes = len(job.axes)
    if pts.ndim != 2 or pts.shape[1] != n_axes or pts.shape[0] < 2:
        raise PlaybackError(f"program must have >= 2 points of {n_axes} axes, not shape "
                            f"{pts.shape!r}")
    units = np.empty(pts.shape, dtype=float)
    for i, row in enumerate(pts):
        for a, ax in enumerate(job.axes):
            v = row[a]
            field = f"points[{i}].{ax.name}"
            if not isinstance(v, int | np.integer) and not (
                    isinstance(v, float | np.floating) and math.isfinite(v) and v == int(v)):
                raise PlaybackError(f"{field} must be a whole number of steps, not {v!r}")
            u = float(v) / ax.steps_per_unit
            if not ax.travel_min <= u <= ax.travel_max:
                raise PlaybackError(f"{field} = {int(v)} steps ({u:g} {ax.unit}) is outside the "
                                    f"travel {ax.travel_min:g}..{ax.travel_max:g} {ax.unit}")
            units[i, a] = u
    return units


def prepare(
    job: Job,
    points_steps: np.ndarray,
    tick_hz: float,
    *,
    method: str = "optimal",
    seed: int = 1,
    budget: int | None = None,
    kinds: Sequence[str] | None = None,
    show_progress: bool = False,
) -> PlaybackPlan:
    """Plan the taught points synchronised, tick-aligned, checked, and quantise them."""
    units = validate_points(job, points_steps)
    kinds = tuple(kinds) if kinds is not None else (
        job.program.kinds if len(job.program.kinds) == len(units)
        else ("stop", *["via"] * (len(units) - 2), "stop"))
    taught = dataclasses.replace(
        job, program=dataclasses.replace(job.program, waypoints=units, kinds=kinds))
    (result,) = plan_job(taught, method, "sync", seed=seed, budget=budget,
                         show_progress=show_progress, tick_hz=tick_hz)
    if not result.feasible:
        worst = {k: round(v, 6) for k, v in result.max_ratio.items()}
        raise PlaybackError(f"plan by {method} is not feasible (worst ratios to the limits "
                            f"{worst}); refusing to run it")
    spu = np.array([a.steps_per_unit for a in job.axes])
    records = quantise(result.trajectory, spu, tick_hz)
    return PlaybackPlan(result, records, pack(records), np.asarray(points_steps, dtype=np.int64),
                        spu, tick_hz)


def axis_configs(job: Job, timing: dict[str, int], clk_hz: float | None = None
                 ) -> list[AxisConfig]:
    """Per-axis core settings from the job's limits: VMAX just above the velocity limit, the
    controlled stop at the acceleration limit; ``timing`` gives the step/dir cycle counts.

    With ``clk_hz``, VMAX is capped at the rate the step timing allows (clock / (step_len +
    step_space)); :func:`execute` then refuses a plan that would need more."""
    cap = float("inf") if clk_hz is None else clk_hz / (timing["step_len"] + timing["step_space"])
    return [
        AxisConfig(max_rate_steps_s=min(ax.max_velocity * abs(ax.steps_per_unit) * VMAX_MARGIN,
                                        cap),
                   stop_decel_steps_s2=ax.max_acceleration * abs(ax.steps_per_unit), **timing)
        for ax in job.axes
    ]


def _peak_rates(plan: PlaybackPlan) -> np.ndarray:
    """Largest |velocity| of each axis over the plan [steps/s] (exact, closed form per piece)."""
    traj = plan.result.trajectory
    ones = np.ones(traj.n_axes)
    return limit_ratios(traj, ones, ones, ones)[:, 0] * np.abs(plan.steps_per_unit)


def approach(job: Job, here_steps: Sequence[int], plan: PlaybackPlan) -> PlaybackPlan | None:
    """A synchronised rest-to-rest move from ``here_steps`` to the program's first point, or
    ``None`` if the axes are already there. A program never starts from elsewhere: the records
    begin at the first taught position, and jumping to it would be a step burst."""
    start = plan.expected_steps[0]
    here = np.asarray(here_steps, dtype=np.int64)
    if np.array_equal(here, start):
        return None
    return prepare(job, np.stack([here, start]), plan.tick_hz, method="optimal",
                   kinds=("stop", "stop"))


async def execute(
    driver: MotionDriver,
    plan: PlaybackPlan,
    configs: Sequence[AxisConfig],
    *,
    poll_s: float = 0.02,
    watchdog_s: float = 0.0,
    on_poll: Callable[[int, int], None] | None = None,
) -> PlaybackRun:
    """Configure, stream, run to the end, and report. Needs ``driver.connect()`` first.

    The axes must stand at the program's first point (see :func:`approach`). The driver refills
    the FIFO every ``poll_s`` (choose it well below the FIFO's duration); with
    ``watchdog_s > 0`` the core's watchdog is armed and petted at every poll.
    """
    peaks = _peak_rates(plan)
    for a, (peak, cfg) in enumerate(zip(peaks, configs, strict=True)):
        if peak > cfg.max_rate_steps_s:
            raise PlaybackError(
                f"axis {plan.result.axes[a]}: the plan needs {peak:.0f} steps/s, more than the "
                f"{cfg.max_rate_steps_s:.0f} steps/s this axis is configured for (velocity "
                "limit or step timing); refusing to run it")
    here = await driver.positions()
    if here != [int(x) for x in plan.expected_steps[0]]:
        raise PlaybackError(f"axes stand at {here} steps, the program starts at "
                            f"{plan.expected_steps[0].tolist()}: move there first (approach())")
    for a, cfg in enumerate(configs):
        await driver.configure_axis(a, cfg)
    await driver.set_enable((1 << len(configs)) - 1)
    left = await driver.clear_faults()  # so what is reported below belongs to this run
    if left:
        raise PlaybackError(f"faults still active, refusing to start: {', '.join(sorted(left))}")
    if watchdog_s:
        await driver.set_watchdog(watchdog_s)
        await driver.kick()
    rep = await driver.play(plan.words, plan.record_words, poll_s=poll_s, on_poll=on_poll)
    duration = plan.result.total_s
    waited = await driver.wait_idle(timeout_s=duration * 2 + 1.0, poll_s=poll_s)
    latched = await driver.faults()
    faults = tuple(sorted(await driver.stopping_faults()))
    if watchdog_s:
        await driver.set_watchdog(0.0)
    return PlaybackRun(
        final_steps=await driver.positions(), faults=faults,
        warnings=tuple(sorted(latched - set(faults))),
        run_tick=await driver.read_wide("RUN_TICK"), polls=rep.polls,
        min_fifo_level=rep.min_level_records, host_wait_s=waited,
    )
