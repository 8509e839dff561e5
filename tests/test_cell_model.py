"""The supervisor's work cycle on the golden model through DriverCell: material arrives, z moves
to the pick point, the gripper output, an E-stop in a motion state stops the steps, reset is
refused while it is pressed, Idle holds still until start, then the box is placed."""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import itertools
from collections.abc import Coroutine
from typing import Any

import numpy as np
import pytest

from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sw.cell import DriverCell, PointMovePlanner
from sw.driver import AxisConfig, MotionDriver
from sw.supervisor import CycleTargets, FaultCause, State, StopMode, Supervisor, SupervisorError

SPU = np.array([100.0, 100.0, 100.0, 200.0])  # steps per unit (x, y, z mm; r deg)
VMAX = np.array([200.0, 200.0, 200.0, 360.0])  # [unit/s]
AMAX = np.array([2000.0, 2000.0, 2000.0, 3600.0])  # [unit/s^2]
JMAX = np.array([40000.0, 40000.0, 40000.0, 72000.0])  # [unit/s^3]
POINTS = {"home": (0.0, 0.0, 40.0, 0.0), "pick": (-20.0, 0.0, 0.0, 0.0),
          "lift": (-20.0, 0.0, 30.0, 0.0), "above": (30.0, 10.0, 30.0, 90.0),
          "place": (30.0, 10.0, 10.0, 90.0)}
STEPS = {k: [round(v * s) for v, s in zip(p, SPU, strict=True)] for k, p in POINTS.items()}
BOX = CycleTargets(pick="pick", lift="lift", above_place="above", place="place",
                   retreat="above", back="lift")


class SharedClock:
    """One bus master and one host clock for several asyncio tasks over a ModelBus.

    ``ModelBus.sleep`` advances host time without yielding, so two polling tasks (the
    supervisor's action and its fault watch) would starve each other. Here ``sleep`` parks the
    task until a ticker, once every task is blocked, advances the model to the earliest wake.
    Transactions are serialised as on a real single-master bus.
    """

    def __init__(self, bus: ModelBus) -> None:
        self.bus = bus
        self._wakes: list[tuple[int, int, asyncio.Future[None]]] = []
        self._seq = itertools.count()

    @property
    def time_s(self) -> float:
        return self.bus.time_s

    async def read(self, addr: int) -> int:
        return await self.bus.read(addr)

    async def write(self, addr: int, value: int) -> None:
        await self.bus.write(addr, value)

    async def sleep(self, seconds: float) -> None:
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._wakes, (self.bus.t_ns + round(seconds * 1e9), next(self._seq), fut))
        await fut

    async def ticker(self) -> None:
        while True:
            for _ in range(30):
                await asyncio.sleep(0)
            if not self._wakes:
                continue
            t_ns, _, fut = heapq.heappop(self._wakes)
            if t_ns > self.bus.t_ns:
                await self.bus.sleep((t_ns - self.bus.t_ns) * 1e-9)
            if not fut.done():
                fut.set_result(None)


def run(clock: SharedClock, coro: Coroutine[Any, Any, Any]) -> Any:
    async def main() -> Any:
        tick = asyncio.ensure_future(clock.ticker())
        try:
            return await asyncio.wait_for(coro, timeout=120)
        finally:
            tick.cancel()

    return asyncio.run(main())


async def setup(clock: SharedClock) -> tuple[MotionDriver, DriverCell, PointMovePlanner]:
    d = MotionDriver(clock)
    info = await d.connect()
    for a in range(4):
        await d.configure_axis(a, AxisConfig(max_rate_steps_s=1.05 * VMAX[a] * SPU[a],
                                             stop_decel_steps_s2=AMAX[a] * SPU[a]))
    await d.set_enable(0xF)
    await d.set_watchdog(0.05)  # the fault watch's kicks must keep it quiet
    planner = PointMovePlanner(POINTS, VMAX, AMAX, JMAX, SPU, info.tick_hz, method="baseline")
    return d, DriverCell(d, planner, poll_s=0.005, gripper_settle_s=0.05), planner


# (state the fault hits, pin, active value, idle value, cause, axis): the E-stop while carrying,
# the z lower limit switch on the way down to the pick point, an x servo alarm while lifting.
# Pins are active-low (INPUT_POLARITY reset); per-axis pins are masks (bit n = axis n).
FAULT_CASES = [
    (State.Move, "estop_n", 0, 1, FaultCause.ESTOP, None),
    (State.LowerZ, "limit_min", 0b1011, 0b1111, FaultCause.Z_LIMIT_LOW, 2),
    (State.Lift, "alarm", 0b1110, 0b1111, FaultCause.SERVO_ALARM, 0),
]


@pytest.mark.parametrize(("state", "pin", "active", "idle", "cause", "axis"), FAULT_CASES,
                         ids=[c[4].name for c in FAULT_CASES])
def test_work_cycle_on_the_golden_model_with_a_fault(state: State, pin: str, active: int,
                                                      idle: int, cause: FaultCause,
                                                      axis: int | None) -> None:
    core = CoreModel()
    bus = ModelBus(core)
    clock = SharedClock(bus)
    seen: dict[str, Any] = {}

    async def go() -> Supervisor:
        d, cell, _ = await setup(clock)
        sup = Supervisor(cell, [BOX], home="home", clock=lambda: clock.time_s)

        async def until(target: State, limit: int = 20) -> None:
            for _ in range(limit):
                if sup.state is target:
                    return
                if sup.state is State.Lift:
                    bus.set_pin("material", 0)  # the item leaves the sensor with the gripper
                await sup.step()
            raise AssertionError(f"never reached {target}: {sup.log}")

        sup.start()
        await until(State.WaitMaterial)
        seen["home"] = await d.positions()
        t_item = clock.time_s + 0.2
        bus.set_pin("material", 1, at_s=t_item)
        await sup.step()  # WaitMaterial -> LowerZ on the sensor's rising edge
        seen["material_dt"] = sup.log[-1].time_s - t_item
        if state is not State.LowerZ:
            await sup.step()  # LowerZ: z down to the pick point
            seen["pick"] = await d.positions()
            await sup.step()  # CloseGripper
            seen["gripper_closed"] = core.gripper_changes[-1][1]
        await until(state)
        # The fault 60 ms into the state's move.
        bus.set_pin(pin, active, at_s=clock.time_s + 0.06)
        await sup.step()
        seen["fault"] = (sup.state, sup.last_fault, sup.log[-1].detail)
        stop_pos = await d.positions()
        edges = [len(core.step_edges(a)) for a in range(4)]
        await clock.sleep(0.5)
        seen["stopped"] = (stop_pos, await d.positions(),
                           edges, [len(core.step_edges(a)) for a in range(4)])
        try:
            await sup.reset()
            seen["refused"] = None
        except SupervisorError as exc:
            seen["refused"] = str(exc)
        bus.set_pin(pin, idle)
        await clock.sleep(0.01)  # past the debounce
        await sup.reset()  # acknowledges the latched fault (and the unpetted watchdog)
        await sup.step()
        assert sup.state is State.Idle, sup.log
        idle_step = asyncio.ensure_future(sup.step())
        before = await d.positions()
        await clock.sleep(1.0)
        seen["idle"] = (idle_step.done(), before, await d.positions())
        bus.set_pin("material", 1)  # the item is (back) at the pick station
        sup.start()
        await idle_step
        while sup.state is not State.Idle:  # home, the whole box again, then no more boxes
            await sup.step()
        seen["end"] = await d.positions()
        seen["faults_end"] = await d.faults()
        return sup

    sup = run(clock, go())
    assert seen["home"] == STEPS["home"], seen["home"]
    assert 0 <= seen["material_dt"] <= 0.01, f"item seen {seen['material_dt']} s after arrival"
    if state is not State.LowerZ:
        assert seen["pick"] == STEPS["pick"], (seen["pick"], STEPS["pick"])
        assert seen["gripper_closed"] == 1
    got_state, fault, detail = seen["fault"]
    assert got_state is State.Fault and fault.cause is cause and fault.axis == axis, \
        (got_state, fault)
    assert detail == f"motion stopped: {StopMode.IMMEDIATE.name}", detail
    stop_pos, later, edges, edges_later = seen["stopped"]
    assert stop_pos == later and edges == edges_later, seen["stopped"]
    assert stop_pos not in [STEPS[p] for p in POINTS], (stop_pos, STEPS)
    assert seen["refused"] and cause.value in seen["refused"], seen["refused"]
    done, before, after = seen["idle"]
    assert not done and before == after, seen["idle"]
    assert seen["end"] == STEPS["lift"] and sup.boxes_done == 1, (seen["end"], sup.boxes_done)
    # timing_wait (a step delayed a cycle to honour dir setup at a reversal) is informational.
    assert seen["faults_end"] <= {"timing_wait"}, seen["faults_end"]
    # Gripper output: closed once (kept closed through a fault: a held box is not dropped),
    # open at the place point.
    assert [v for _, v in core.gripper_changes] == [0, 1, 0], core.gripper_changes
    events = [e.event.name for e in sup.log]
    assert events.count("START") == 2 and events.count("RESET") == 1, events


def test_cancelled_move_then_ramp_stop_brings_the_axes_to_rest_on_the_model() -> None:
    """What the supervisor does on a host-side fault: cancel the move, stop_motion(RAMP)."""
    core = CoreModel()
    bus = ModelBus(core)
    clock = SharedClock(bus)

    async def go() -> tuple[float, float, list[int], dict[str, int], int, list[int]]:
        d, cell, _ = await setup(clock)
        move = asyncio.ensure_future(cell.move_to("home"))  # a 0.45 s move, z up 4000 steps
        await clock.sleep(0.1)
        move.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await move
        t_stop = clock.time_s
        await cell.stop_motion(StopMode.RAMP)
        t_rest = clock.time_s
        rest = await d.positions()
        await clock.sleep(0.3)
        return t_stop, t_rest, rest, await d.status(), await d.fifo_level(), await d.positions()

    t_stop, t_rest, rest, status, level, later = run(clock, go())
    edges = np.array(core.step_edges(2)) / core.clk_hz  # [s]
    ramp = int(np.sum((edges > t_stop) & (edges <= t_rest)))
    # z decelerates at its STOP_DECEL (2e5 steps/s^2): it keeps stepping after the stop and is
    # at rest when stop_motion returns, short of home; nothing is left queued.
    assert ramp > 0 and not np.any(edges > t_rest), (ramp, edges[-3:], t_rest)
    assert t_rest - t_stop < 0.2 and rest == later and 0 < rest[2] < STEPS["home"][2], \
        (t_stop, t_rest, rest, later)
    assert status["state"] == 0 and level == 0, (status, level)


def test_teach_session_jogs_the_model_and_records_its_position_counters(tmp_path) -> None:
    from sw.cell import DriverJogAxes
    from sw.teach.session import TeachSession
    from sw.teach.store import TeachStore

    core = CoreModel()
    bus = ModelBus(core)

    async def go() -> tuple[tuple[int, ...], list[int], list[int], list[int]]:
        d = MotionDriver(bus)
        await d.connect()
        for a in range(4):
            await d.configure_axis(a, AxisConfig(max_rate_steps_s=1.05 * VMAX[a] * SPU[a],
                                                 stop_decel_steps_s2=AMAX[a] * SPU[a]))
        await d.set_enable(0xF)
        axes = DriverJogAxes(d, accel_steps_s2=list(AMAX * SPU), poll_s=0.005)
        with TeachStore(tmp_path / "teach.db") as store:
            store.create_program("p", ["x", "y", "z", "r"], [float(v) for v in SPU])
            s = TeachSession(store, "p", axes, max_jog_steps_s=[float(v) for v in VMAX * SPU])
            await s.jog(0, 5000.0)
            await s.jog(2, -3000.0)
            await bus.sleep(0.2)
            await s.stop_all()
            at_stop = [core.position(a) for a in range(4)]
            await bus.sleep(0.1)
            point = await s.record("stop", "P1")
            return point.steps, at_stop, [core.position(a) for a in range(4)], \
                [len(core.step_edges(a)) for a in range(4)]

    steps, at_stop, later, edges = run_plain(go())
    assert list(steps) == later == at_stop, (steps, later, at_stop)
    assert edges == [abs(p) for p in later], (edges, later)
    # By hand, ramps at 2e5 steps/s^2: x ramps 25 ms (62.5 steps) to 5000 steps/s, runs to
    # 0.2 s, ramps down 25 ms (62.5): 62.5 + 5000 * 0.175 + 62.5 = 1000. stop_all stops the axes
    # one after the other, so z jogs 25 ms longer: 22.5 + 3000 * 0.21 + 22.5 = 675 steps down.
    # y and r never moved. (A few bus transactions of slack: +-2 %.)
    assert 980 <= steps[0] <= 1020 and -690 <= steps[2] <= -660, steps
    assert steps[1] == 0 and steps[3] == 0, steps


def run_plain(coro: Coroutine[Any, Any, Any]) -> Any:
    return asyncio.run(asyncio.wait_for(coro, timeout=60))
