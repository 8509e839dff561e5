"""A cocotb model of the robot cell around the core's pins (no callback per clock).

It follows the step/dir pins of every axis (waking only on their edges) to know where each axis
is, opens a limit switch while an axis stands beyond it (normally-closed switches: the pin goes
low), raises the material-detect sensor when told (an item arrives), and records the gripper
and enable outputs. Used by the system tests on the RTL.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cocotb
from cocotb.triggers import Edge, Timer
from cocotb.utils import get_sim_time

__all__ = ["CellEnvironment", "SwitchWindow"]


@dataclass(frozen=True)
class SwitchWindow:
    """Limit switches of one axis: ``min`` opens at positions ≤ ``lo_steps``, ``max`` at
    ≥ ``hi_steps`` (``None``: no switch on that side)."""

    lo_steps: int | None = None
    hi_steps: int | None = None


@dataclass
class CellEnvironment:
    dut: Any
    axes: int
    switches: dict[int, SwitchWindow] = field(default_factory=dict)
    positions: list[int] = field(default_factory=list)
    gripper_log: list[tuple[float, int]] = field(default_factory=list)  # (time s, level)
    trips: list[tuple[float, int, str]] = field(default_factory=list)  # (time s, axis, side)

    def __post_init__(self) -> None:
        self.positions = [0] * self.axes
        self._min = (1 << self.axes) - 1  # all switches closed (pins high)
        self._max = (1 << self.axes) - 1
        self._tasks: list[Any] = []

    def start(self) -> None:
        self.dut.limit_min.value = self._min
        self.dut.limit_max.value = self._max
        self.dut.material.value = 0
        self._tasks = [cocotb.start_soon(self._follow_steps()),
                       cocotb.start_soon(self._follow_gripper())]

    def stop(self) -> None:
        for t in self._tasks:
            t.cancel()

    async def item_arrives(self, after_s: float, hold_s: float = 0.01) -> None:
        """Raise the material sensor ``after_s`` from now for ``hold_s`` (an item passing)."""
        await Timer(round(after_s * 1e9), unit="ns")
        self.dut.material.value = 1
        await Timer(round(hold_s * 1e9), unit="ns")
        self.dut.material.value = 0

    def _update_switches(self, a: int) -> None:
        win = self.switches.get(a)
        if win is None:
            return
        p = self.positions[a]
        for side, beyond in (("min", win.lo_steps is not None and p <= win.lo_steps),
                             ("max", win.hi_steps is not None and p >= win.hi_steps)):
            attr = "_min" if side == "min" else "_max"
            level = getattr(self, attr)
            closed = (level >> a) & 1
            if beyond and closed:
                level &= ~(1 << a)
                self.trips.append((get_sim_time("sec"), a, side))
            elif not beyond and not closed:
                level |= 1 << a
            else:
                continue
            setattr(self, attr, level)
            getattr(self.dut, f"limit_{side}").value = level

    async def _follow_steps(self) -> None:
        prev = int(self.dut.step.value)
        while True:
            await Edge(self.dut.step)
            now = int(self.dut.step.value)
            rose = now & ~prev
            prev = now
            if not rose:
                continue
            d = int(self.dut.dir.value)
            for a in range(self.axes):
                if (rose >> a) & 1:
                    self.positions[a] += 1 if (d >> a) & 1 else -1
                    self._update_switches(a)

    async def _follow_gripper(self) -> None:
        while True:
            await Edge(self.dut.gripper)
            self.gripper_log.append((get_sim_time("sec"), int(self.dut.gripper.value)))
