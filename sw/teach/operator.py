"""An automated operator: teaches target points by jogging, as a person at the pendant would.

For each target the operator jogs every axis toward it at once through the fabric's ramp
generator, stops each axis (ramped) when it comes within its stopping distance, then creeps the
remaining few steps at a low speed, and records whatever the position counters then read. The
stored point is the counter reading, not the target: teaching stores where the robot *is*.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sw.driver import MotionDriver
from sw.teach.store import TeachPoint, TeachStore

__all__ = ["JogProfile", "TeachReport", "teach_points"]


@dataclass(frozen=True)
class JogProfile:
    """Jog speeds and ramp per axis [steps/s], [steps/s²]; ``tolerance_steps`` for the creep."""

    fast_steps_s: tuple[float, ...]
    accel_steps_s2: tuple[float, ...]
    creep_fraction: float = 0.05
    tolerance_steps: int = 0
    poll_s: float = 0.01


@dataclass
class TeachReport:
    targets: np.ndarray  # (n_points, n_axes) [steps]
    taught: np.ndarray  # (n_points, n_axes) [steps] what the counters read
    jog_commands: int
    host_time_s: float

    @property
    def max_offset_steps(self) -> int:
        return int(np.max(np.abs(self.taught - self.targets)))


async def _jog_pass(driver: MotionDriver, targets: Sequence[int], speeds: Sequence[float],
                    accels: Sequence[float], poll_s: float, tol: int) -> tuple[int, float]:
    """Jog every axis toward its target at ``speeds``; ramped stop inside the stop distance."""
    pos = await driver.positions()
    active = {}
    commands = 0
    for a, (p, t) in enumerate(zip(pos, targets, strict=True)):
        if abs(t - p) > tol and speeds[a] > 0:
            v = speeds[a] if t > p else -speeds[a]
            await driver.jog(a, v, accels[a])
            active[a] = v
            commands += 1
    waited = 0.0
    while active:
        await driver.bus.sleep(poll_s)
        waited += poll_s
        for a, v in list(active.items()):
            remaining = (targets[a] - await driver.position(a)) * (1 if v > 0 else -1)
            speed = abs(await driver.velocity_steps_s(a))
            # the distance a ramped stop from the present speed covers, plus one more poll
            stop_dist = speed * speed / (2 * accels[a]) + speed * poll_s
            if remaining <= stop_dist:
                await driver.jog_stop(a)
                commands += 1
                del active[a]
    await driver.wait_idle(timeout_s=60.0, poll_s=poll_s, kick=False)
    return commands, waited


async def teach_points(
    driver: MotionDriver,
    store: TeachStore,
    program: str,
    targets_steps: np.ndarray,
    kinds: Sequence[str],
    axis_names: Sequence[str],
    steps_per_unit: Sequence[float],
    profile: JogProfile,
    on_point: Callable[[int, list[int]], None] | None = None,
) -> TeachReport:
    """Jog to every target, record the counter readings as ``program`` in ``store``.

    Each point is committed before the next is jogged to (acknowledged only after its
    transaction commits). Needs ``driver.connect()`` first.
    """
    targets = np.asarray(targets_steps, dtype=np.int64)
    store.create_program(program, list(axis_names), list(steps_per_unit))
    taught = []
    commands = 0
    host_s = 0.0
    creep = [v * profile.creep_fraction for v in profile.fast_steps_s]
    for i, tgt in enumerate(targets):
        tgt_list = [int(x) for x in tgt]
        for speeds in (profile.fast_steps_s, creep):
            c, w = await _jog_pass(driver, tgt_list, speeds, profile.accel_steps_s2,
                                   profile.poll_s, profile.tolerance_steps)
            commands += c
            host_s += w
        pos = await driver.positions()
        store.append_point(program, TeachPoint.from_steps(pos, steps_per_unit, kinds[i],
                                                          f"P{i + 1}"), note=f"teach P{i + 1}")
        taught.append(pos)
        if on_point:
            on_point(i, pos)
    return TeachReport(targets, np.asarray(taught, dtype=np.int64), commands, host_s)
