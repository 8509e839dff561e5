"""cocotb monitors and drivers for the motion core's pins (no callback per clock).

:class:`StepMonitor` wakes only on step and dir edges and records, per axis, the cycle of every
step rising edge with the direction sampled there, and every dir change: the raw material of
:class:`sim.analysis.StepLog` and of the pulse-timing checks.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cocotb
import numpy as np
from cocotb.triggers import Edge
from cocotb.utils import get_sim_time

from sim.analysis import StepLog

__all__ = ["AxisTrace", "StepMonitor"]


@dataclass
class AxisTrace:
    rises: list[int] = field(default_factory=list)  # cycle of each step rising edge
    falls: list[int] = field(default_factory=list)  # cycle of each step falling edge
    dir_at_rise: list[int] = field(default_factory=list)  # +1 / -1
    dir_changes: list[tuple[int, int]] = field(default_factory=list)  # (cycle, new level)


class StepMonitor:
    """Timestamps every step and dir edge of ``axes`` axes on ``dut.step`` / ``dut.dir``.

    ``period_ns`` is the clock period. Cycles are numbered as the golden model numbers them:
    cycle 0 is the first clock period after reset, ending at the rising edge at ``origin_ns``
    (set by the testbench when it releases reset); a registered output that changes on the edge
    ending cycle ``c - 1`` is stamped ``c`` (the first cycle in which it is high).
    """

    def __init__(self, dut: Any, axes: int, period_ns: int, origin_ns: float = 0.0) -> None:
        self.dut, self.axes, self.period_ns = dut, axes, period_ns
        self.origin_ns = origin_ns
        self.traces = [AxisTrace() for _ in range(axes)]
        self._tasks = []

    def cycle_now(self) -> int:
        return round((get_sim_time("ns") - self.origin_ns) / self.period_ns) + 1

    def start(self) -> None:
        for a in range(self.axes):
            self._tasks.append(cocotb.start_soon(self._watch_step(a)))
            self._tasks.append(cocotb.start_soon(self._watch_dir(a)))

    def stop(self) -> None:
        for t in self._tasks:
            t.cancel()
        self._tasks.clear()

    def _bit(self, sig: Any, a: int) -> int:
        return (int(sig.value) >> a) & 1

    async def _watch_step(self, a: int) -> None:
        tr = self.traces[a]
        prev = self._bit(self.dut.step, a)
        while True:
            await Edge(self.dut.step)
            now = self._bit(self.dut.step, a)
            if now == prev:
                continue  # another axis' bit changed
            prev = now
            if now:
                tr.rises.append(self.cycle_now())
                tr.dir_at_rise.append(1 if self._bit(self.dut.dir, a) else -1)
            else:
                tr.falls.append(self.cycle_now())

    async def _watch_dir(self, a: int) -> None:
        tr = self.traces[a]
        prev = self._bit(self.dut.dir, a)
        while True:
            await Edge(self.dut.dir)
            now = self._bit(self.dut.dir, a)
            if now != prev:
                prev = now
                tr.dir_changes.append((self.cycle_now(), now))

    def step_log(self, clk_hz: float, tick_log2: int, start_cycle: int,
                 initial: list[int] | None = None) -> StepLog:
        return StepLog(
            clk_hz, tick_log2, start_cycle,
            [np.asarray(t.rises, dtype=np.int64) for t in self.traces],
            [np.asarray(t.dir_at_rise, dtype=np.int8) for t in self.traces],
            list(initial or [0] * self.axes),
        )

