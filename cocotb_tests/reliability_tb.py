"""Shared parts of the reliability testbenches (no cocotb test in this file).

The ``reliability_<topic>_tb.py`` modules attack the whole :class:`hdl.top.MotionCore` through
its AXI4-Lite slave and its pins. Everything they share lives here: the parameters (from the
environment, set by ``cocotb_tests/test_reliability.py``), the ALWAYS-ON pulse-timing monitor
(item 9 of issue 5), the testbench class with reset / configuration / pin drivers, a seeded
random segment-program generator with exact end positions, and the figures file.

Cycle convention: the runner's Verilog wrapper makes the clock with rising edges at
``(n + 1/2)·P`` ns, so an edge in the middle of cycle ``n`` (and every registered output that
changes on it) is stamped ``n = t // P``. A pin written from Python right after the rising edge
that starts cycle ``n`` is sampled at the end of cycle ``n``: its stamp is ``n`` too.
Nothing here wakes per clock: monitors wait on value changes of ``step`` / ``dir`` /
``enable`` / ``bvalid``; the testbench sleeps with ``ClockCycles`` or ``Timer``.
"""

from __future__ import annotations

import itertools
import json
import os
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cocotb
from cocotb.triggers import ClockCycles, RisingEdge, ValueChange
from cocotb.utils import get_sim_time

from sim.cocotb_bus import CocotbAxiLiteBus
from sw.driver import MotionDriver
from sw.formats import ACC_FRAC, ACCEL, D1, D2, P0, VELOCITY, VMAX
from sw.segments import SegmentRecord, pack

__all__ = [
    "AXES",
    "CLK_HZ",
    "DEBOUNCE",
    "FIFO_DEPTH",
    "PERIOD_NS",
    "SEED",
    "TICK",
    "TIMING",
    "Program",
    "PulseMonitor",
    "RelTB",
    "constant_program",
    "decel_ratio",
    "env_int",
    "now_cycle",
    "random_program",
    "record_figures",
    "sample_velocity",
]


def env_int(name: str, default: int) -> int:
    """An integer parameter from the environment (the pytest wrapper sets them)."""
    return int(os.environ.get(name, str(default)))


CLK_HZ = env_int("PM_CLK_HZ", 1_000_000)
TICK_LOG2 = env_int("PM_TICK_LOG2", 6)
FIFO_DEPTH = env_int("PM_FIFO_DEPTH", 16)
SEED = env_int("PM_SEED", 1)
PERIOD_NS = round(1e9 / CLK_HZ)
TICK = 1 << TICK_LOG2  # [cycles]
AXES = 4
DEBOUNCE = 4  # [cycles] programmed into DEBOUNCE by RelTB.configure
TIMING = {"step_len": 3, "step_space": 3, "dir_setup": 4, "dir_hold": 3}  # [cycles]
"""Step/dir timing every test programs (not the reset values, so a lost write shows)."""
_ACTIVE_LOW = {"estop_n": True, "limit_min": True, "limit_max": True, "alarm": True,
               "material": False}  # reset polarity of INPUT_POLARITY


def record_figures(key: str, value: Any) -> None:
    """Merge ``{key: value}`` into ``figures.json`` in the cocotb run folder (cwd)."""
    path = Path.cwd() / "figures.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[key] = value
    path.write_text(json.dumps(data, indent=1))


def now_cycle() -> int:
    """Stamp of the current simulation time [cycles] (see the module docstring)."""
    return int(get_sim_time("ns")) // PERIOD_NS


@dataclass
class AxisPins:
    rises: list[int] = field(default_factory=list)
    falls: list[int] = field(default_factory=list)
    dir_at_rise: list[int] = field(default_factory=list)  # +1 / -1
    dir_changes: list[int] = field(default_factory=list)
    last_rise: int | None = None
    last_fall: int | None = None
    last_dir: int | None = None


class PulseMonitor:
    """Always-on step/dir timing checker (item 9) and edge recorder, woken by edges only.

    Checks per axis, against ``timing`` (mutable: a test that programs other values updates
    it): high time >= ``step_len``, low time between pulses >= ``step_space``, a rise at least
    ``dir_setup`` cycles after the last dir change, a dir change at least ``dir_hold`` cycles
    after the last fall and never while step is high. ``enable_falls`` records every cycle an
    enable bit fell, ``(cycle, axis)``.
    """

    def __init__(self, dut: Any, timing: dict[str, int] | None = None) -> None:
        self.dut = dut
        self.timing = [dict(timing or TIMING) for _ in range(AXES)]
        self.axes = [AxisPins() for _ in range(AXES)]
        self.violations: list[str] = []
        self.enable_falls: list[tuple[int, int]] = []
        self.checked_pulses = 0
        self.paused = False  # during a hardware reset: pins jump to 0, nothing to check
        self._step = self._dir = self._en = 0
        for coro in (self._watch_step(), self._watch_dir(), self._watch_enable()):
            cocotb.start_soon(coro)

    def resync(self) -> None:
        """After a reset: forget the last edges (the reset cut them), take the pins as they
        are now, and check again."""
        for p in self.axes:
            p.last_rise = p.last_fall = p.last_dir = None
        self._step, self._dir = int(self.dut.step.value), int(self.dut.dir.value)
        self._en = int(self.dut.enable.value)
        self.paused = False

    def rises_after(self, cycle: int, axis: int | None = None) -> list[tuple[int, int]]:
        """``(axis, cycle)`` of every step rise later than ``cycle``."""
        axes = range(AXES) if axis is None else [axis]
        return [(a, c) for a in axes for c in self.axes[a].rises if c > cycle]

    def total_rises(self) -> int:
        return sum(len(p.rises) for p in self.axes)

    async def _watch_step(self) -> None:
        while True:
            await ValueChange(self.dut.step)
            v, c = int(self.dut.step.value), now_cycle()
            if self.paused:
                continue
            d = int(self.dut.dir.value)
            for a in range(AXES):
                was, now = self._step >> a & 1, v >> a & 1
                p, t = self.axes[a], self.timing[a]
                if now and not was:
                    p.rises.append(c)
                    p.dir_at_rise.append(1 if d >> a & 1 else -1)
                    if p.last_fall is not None and c - p.last_fall < t["step_space"]:
                        self.violations.append(
                            f"axis {a}: step space {c - p.last_fall} < {t['step_space']} at {c}")
                    if p.last_dir is not None and c - p.last_dir < t["dir_setup"]:
                        self.violations.append(
                            f"axis {a}: dir setup {c - p.last_dir} < {t['dir_setup']} at {c}")
                    p.last_rise = c
                elif was and not now:
                    p.falls.append(c)
                    self.checked_pulses += 1
                    if p.last_rise is not None and c - p.last_rise < t["step_len"]:
                        self.violations.append(
                            f"axis {a}: step high {c - p.last_rise} < {t['step_len']} at {c}")
                    p.last_fall = c
            self._step = v

    async def _watch_dir(self) -> None:
        while True:
            await ValueChange(self.dut.dir)
            v, c = int(self.dut.dir.value), now_cycle()
            if self.paused:
                continue
            for a in range(AXES):
                if (v ^ self._dir) >> a & 1:
                    p, t = self.axes[a], self.timing[a]
                    p.dir_changes.append(c)
                    if self._step >> a & 1:
                        self.violations.append(f"axis {a}: dir changed while step high at {c}")
                    if p.last_fall is not None and c - p.last_fall < t["dir_hold"]:
                        self.violations.append(
                            f"axis {a}: dir hold {c - p.last_fall} < {t['dir_hold']} at {c}")
                    p.last_dir = c
            self._dir = v

    async def _watch_enable(self) -> None:
        while True:
            await ValueChange(self.dut.enable)
            v, c = int(self.dut.enable.value), now_cycle()
            if self.paused:
                continue
            for a in range(AXES):
                if self._en >> a & 1 and not v >> a & 1:
                    self.enable_falls.append((c, a))
            self._en = v


class RelTB:
    """Reset, configuration, pin drivers, the driver over AXI4-Lite and the monitors."""

    def __init__(self, dut: Any) -> None:
        self.dut = dut
        self.bus = CocotbAxiLiteBus(dut, dut.clk, dut.rst)
        self.drv = MotionDriver(self.bus)
        self.mon = PulseMonitor(dut)
        self.bvalid_stamps: list[int] = []
        self.pins = {"estop_n": 1, "limit_min": (1 << AXES) - 1,
                     "limit_max": (1 << AXES) - 1, "alarm": (1 << AXES) - 1, "material": 0}
        cocotb.start_soon(self._watch_bvalid())

    async def _watch_bvalid(self) -> None:
        while True:
            await RisingEdge(self.dut.s_axil_bvalid)
            self.bvalid_stamps.append(now_cycle())

    async def reset(self) -> None:
        """Hardware reset (positions 0, every register at its reset value), pins idle."""
        d = self.dut
        for name, value in self.pins.items():
            self.pins[name] = value = (1 if name == "estop_n" else
                                       0 if name == "material" else (1 << AXES) - 1)
            getattr(d, name).value = value
        for name in ("awvalid", "wvalid", "arvalid", "bready", "rready"):
            getattr(d, f"s_axil_{name}").value = 0
        # A reset cuts a pulse in flight: the monitor checks pulses, not resets.
        self.mon.paused = True
        d.rst.value = 1
        await ClockCycles(d.clk, 4)
        d.rst.value = 0
        await ClockCycles(d.clk, 2)
        self.mon.resync()

    async def configure(self, *, vmax_spt: float = 6.0, decel_spt2: float = 0.25,
                        debounce: int = DEBOUNCE, enable: int = (1 << AXES) - 1) -> None:
        """Program step timing, VMAX [steps/tick], STOP_DECEL [steps/tick²], debounce, enables."""
        w = self.drv.write
        for a in range(AXES):
            await w(f"AXIS{a}_STEP_LEN", cycles=TIMING["step_len"])
            await w(f"AXIS{a}_STEP_SPACE", cycles=TIMING["step_space"])
            await w(f"AXIS{a}_DIR_SETUP", cycles=TIMING["dir_setup"])
            await w(f"AXIS{a}_DIR_HOLD", cycles=TIMING["dir_hold"])
            await w(f"AXIS{a}_VMAX", value=VMAX.to_int(vmax_spt))
            await w(f"AXIS{a}_STOP_DECEL", value=ACCEL.to_int(decel_spt2))
        await w("DEBOUNCE", cycles=debounce)
        await w("ENABLE", axes=enable)

    async def jog(self, axis: int, v_spt: float, accel_spt2: float = 0.0) -> None:
        """Jog ``axis`` toward ``v_spt`` [steps/tick] (accel 0 = no limit)."""
        await self.drv.write(f"AXIS{axis}_JOG_VEL", value=VELOCITY.to_int(v_spt))
        await self.drv.write(f"AXIS{axis}_JOG_ACCEL", value=ACCEL.to_int(accel_spt2))
        await self.drv.write(f"AXIS{axis}_AXIS_CTRL", jog_start=1)

    def drive(self, pin: str, bit: int, active: bool) -> None:
        """Set one input pin bit to its active (fault) or inactive level (default polarity)."""
        level = int(active) ^ int(_ACTIVE_LOW[pin])
        v = self.pins[pin] & ~(1 << bit) | (level << bit)
        self.pins[pin] = v
        getattr(self.dut, pin).value = v

    async def cycles(self, n: int) -> None:
        if n > 0:
            await ClockCycles(self.dut.clk, n)

    async def faults(self) -> set[str]:
        return await self.drv.faults()

    async def state(self) -> int:
        return (await self.drv.read("STATUS"))["state"]

    def enable_pins(self) -> int:
        return int(self.dut.enable.value)

    def assert_no_violations(self) -> None:
        v = self.mon.violations
        assert not v, f"{len(v)} pulse-timing violations, first: {v[:5]}"


@dataclass
class Program:
    """Segment records with their exact end positions [steps] (floor of the accumulator)."""

    records: list[SegmentRecord]
    end_steps: list[int]
    ticks: int

    @property
    def words(self) -> list[int]:
        return pack(self.records)


def random_program(rng: random.Random, n_records: int, vlim_spt: float,
                   start_steps: list[int] | None = None, last: bool = True) -> Program:
    """Random chained records: per axis a velocity ramp (continuous across records) to a new
    random velocity in ``[-vlim, vlim]`` steps/tick, so they contain ramps, reversals (dir
    changes) and cruise; each record starts where the previous ended (p0 floored to its 4
    fraction bits). ``end_steps`` is the emitted position after the program."""
    sh_p0, sh_d1, sh_d2 = ACC_FRAC - P0.frac, ACC_FRAC - D1.frac, ACC_FRAC - D2.frac
    start = start_steps or [0] * AXES
    acc = [(s << ACC_FRAC) + (1 << (ACC_FRAC - 1)) for s in start]  # +1/2 step bias
    vel = [0.0] * AXES
    recs, ticks = [], 0
    for i in range(n_records):
        n = rng.choice([3, 5, 8, 12, 20, 30])
        p0, d1, d2 = [], [], []
        for a in range(AXES):
            v1 = rng.uniform(-vlim_spt, vlim_spt) * rng.choice([0.0, 0.3, 1.0])
            accel = (v1 - vel[a]) / n
            p0.append(acc[a] >> sh_p0)
            d1.append(D1.to_int(vel[a] + accel / 2))
            d2.append(D2.to_int(accel))
        rec = SegmentRecord(n, last and i == n_records - 1, tuple(p0), tuple(d1), tuple(d2),
                            (0,) * AXES)
        for a in range(AXES):
            acc[a] = ((rec.p0[a] << sh_p0) + n * (rec.d1[a] << sh_d1)
                      + n * (n - 1) // 2 * (rec.d2[a] << sh_d2))
            vel[a] = ((rec.d1[a] << sh_d1) + n * (rec.d2[a] << sh_d2)) / 2**ACC_FRAC
            vel[a] -= rec.d2[a] / 2**D2.frac / 2  # back from the difference to the velocity
        recs.append(rec)
        ticks += n
    return Program(recs, [x >> ACC_FRAC for x in acc], ticks)


def constant_program(v_spt: list[float], n_records: int, n_ticks: int,
                     last: bool = True) -> Program:
    """Records at constant velocity ``v_spt[a]`` [steps/tick] per axis, from position 0."""
    sh_p0, sh_d1 = ACC_FRAC - P0.frac, ACC_FRAC - D1.frac
    acc = [1 << (ACC_FRAC - 1)] * AXES
    recs = []
    for i in range(n_records):
        d1 = tuple(D1.to_int(v) for v in v_spt)
        rec = SegmentRecord(n_ticks, last and i == n_records - 1,
                            tuple(x >> sh_p0 for x in acc), d1, (0,) * AXES, (0,) * AXES)
        acc = [(rec.p0[a] << sh_p0) + n_ticks * (d1[a] << sh_d1) for a in range(AXES)]
        recs.append(rec)
    return Program(recs, [x >> ACC_FRAC for x in acc], n_records * n_ticks)


async def sample_velocity(tb: RelTB, axis: int, n_samples: int,
                          gap_cycles: int) -> list[tuple[int, int]]:
    """``(cycle, raw VEL_ACC)`` of ``axis`` read over the bus every ``gap_cycles``."""
    out = []
    for _ in range(n_samples):
        v = await tb.drv.read_wide(f"AXIS{axis}_VEL")
        out.append((now_cycle(), v))
        await tb.cycles(gap_cycles)
    return out


def decel_ratio(samples: list[tuple[int, int]], decel_spt2: float,
                slack_cycles: int = 8) -> tuple[float, bool]:
    """How the speed drops between velocity samples compare with ``decel_spt2``.

    Returns ``(bound_ratio, whole_steps)``. ``bound_ratio`` is the largest speed drop between
    two samples divided by ``decel * ticks``, ``ticks`` being the most tick boundaries an
    interval that long (plus ``slack_cycles`` of uncertainty at each end) can hold, whatever
    the tick phase: > 1 means the limit was certainly exceeded. ``whole_steps`` says every
    drop except the last (which ends at 0) is a whole multiple of the programmed decel in the
    internal scale, i.e. the speed fell by exactly ``decel`` at each tick it fell."""
    step = ACCEL.to_int(decel_spt2) << (ACC_FRAC - ACCEL.frac)
    ratio, whole = 0.0, True
    for (c1, v1), (c2, v2) in itertools.pairwise(samples):
        drop = abs(v1) - abs(v2)
        ticks = (c2 - c1 + 2 * slack_cycles) // TICK + 1
        ratio = max(ratio, drop / 2**ACC_FRAC / (decel_spt2 * ticks))
        if v2 != 0 and drop % step:
            whole = False
    return ratio, whole
