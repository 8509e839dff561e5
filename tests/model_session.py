"""Shared helpers of the host-driver tests on the full-core model (``tests/test_model_core*``):
a fresh model behind a :class:`sim.model.bus.ModelBus`, velocity sampling on the tick grid and
a refill loop that carries on through the ``timing_wait`` warning."""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Awaitable, Callable

import numpy as np

from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sw.driver import AxisConfig, DriverError, MotionDriver
from sw.formats import ACC_FRAC, record_words

__all__ = ["AXES", "CLK_HZ", "FAST", "TICK_HZ", "TICK_LOG2", "session", "stream",
           "vel_samples"]

CLK_HZ = 1_000_000
TICK_LOG2 = 6
TICK_HZ = CLK_HZ / 2**TICK_LOG2
AXES = 4
FAST = AxisConfig(step_len=1, step_space=1, dir_setup=1, dir_hold=1,
                  max_rate_steps_s=100_000, stop_decel_steps_s2=2e6)


def session(body: Callable[[MotionDriver, ModelBus], Awaitable[None]], *, depth: int = 16,
            tick_log2: int = TICK_LOG2, clk_hz: int = CLK_HZ) -> ModelBus:
    """Run ``body(driver, bus)`` on a fresh model (connected, axes configured, enabled)."""
    bus = ModelBus(CoreModel(clk_hz, tick_log2, AXES, depth), log=True)
    drv = MotionDriver(bus)

    async def main() -> None:
        await drv.connect()
        # FAST's rate, capped at what 1 + 1 cycle pulses allow at this clock
        fast = dataclasses.replace(FAST, max_rate_steps_s=min(FAST.max_rate_steps_s,
                                                             clk_hz / 2))
        for a in range(AXES):
            await drv.configure_axis(a, fast)
        await drv.set_enable(0xF)
        await body(drv, bus)

    asyncio.run(main())
    return bus


async def vel_samples(drv: MotionDriver, bus: ModelBus, axis: int, n: int, dt_s: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(time [s], velocity [steps/s]) read from ``AXISn_VEL`` every ``dt_s``.

    The velocity changes once per tick (each axis' ramp step a few cycles after the tick,
    time-shared), so every sample is read in the middle of a tick, cycle ``j T + T / 2``, and
    timed as tick ``j``; host time would add up to one tick of error per interval.
    """
    t, v = [], []
    period = 2**TICK_LOG2
    for _ in range(n):
        await bus.sleep(dt_s)
        c = bus.cycle
        # after a sleep that ends on an edge, the handshake falls in the cycle the host is in
        # and the strobe in the next (the AXI slave registers the beat)
        target = c + 1 + (period // 2 - c - 1) % period
        await bus.sleep((target - 1 - c) / CLK_HZ)
        raw = await drv.read_wide(f"AXIS{axis}_VEL")
        _, cycle, *_ = bus.log[-2]  # the LO read (it latches HI): its strobe cycle
        t.append((cycle // 2**TICK_LOG2) / TICK_HZ)
        assert cycle % period == period // 2, (cycle, target)
        v.append(raw / 2**ACC_FRAC * TICK_HZ)
    return np.array(t), np.array(v)


async def stream(drv: MotionDriver, bus: ModelBus, words: list[int], poll_s: float) -> dict:
    """``MotionDriver.play``'s refill loop, but a ``timing_wait`` warning does not end it.

    Real quantised trajectories raise ``timing_wait`` now and then: a record's exact start
    value may sit a hair across a half-step boundary from where the previous record ended, so
    the commanded position flickers by one step for a cycle while a pulse is still high. The
    bit is a warning (not stop-enabled by default), but ``play`` raises on any FAULT bit.
    """
    w = record_words(AXES)
    depth = drv.info.fifo_depth_records
    pos, started, min_level, warnings = 0, False, None, 0
    while pos < len(words):
        level = await drv.fifo_level()
        if started:
            min_level = level if min_level is None else min(min_level, level)
        n = min((depth - level) * w, len(words) - pos)
        await drv.push_words(words[pos:pos + n])
        pos += n
        if not started:
            await drv.start()
            started = True
        await drv.kick()
        faults = await drv.faults()
        if faults - {"timing_wait"}:
            raise DriverError(f"fault while streaming: {sorted(faults)}")
        if faults:
            warnings += 1
            await drv.clear_faults(["timing_wait"])
        await bus.sleep(poll_s)
    return {"min_level": min_level, "warnings": warnings}


# --- configuration ---------------------------------------------------------------------------
