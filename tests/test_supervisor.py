"""Work-cycle supervisor: every transition, a fault in every state, reset and restart rules."""

from __future__ import annotations

import asyncio
import itertools
from collections.abc import Coroutine
from typing import Any

import pytest

from sw.bus import BusError
from sw.supervisor import (
    DEFAULT_STOP_MODES,
    TRANSITIONS,
    CellIO,
    CycleTargets,
    Event,
    Fault,
    FaultCause,
    State,
    StopMode,
    Supervisor,
    SupervisorError,
)

S = State


def box(n: int) -> CycleTargets:
    return CycleTargets(pick="pick", lift="lift", above_place=f"b{n}.above", place=f"b{n}.place",
                        retreat=f"b{n}.above", back="lift")


def cycle_calls(n: int) -> list[tuple]:
    """What one nominal cycle for box ``n`` must ask of the cell, written out by hand."""
    return [("wait_material",), ("move_to", "pick"), ("gripper", True), ("move_to", "lift"),
            ("move_to", f"b{n}.above"), ("move_to", f"b{n}.place"), ("gripper", False),
            ("move_to", f"b{n}.above"), ("move_to", "lift")]


class FakeCell:
    """A cell whose actions complete at once, or block (``block = True``) until cancelled."""

    def __init__(self) -> None:
        self.calls: list[tuple] = []
        self.cancelled: list[tuple] = []
        self.block = False
        self.active: list[Fault] = []
        self.fail: dict[str, BaseException] = {}
        self._changed = asyncio.Event()

    async def _act(self, call: tuple) -> None:
        self.calls.append(call)
        if call[0] in self.fail:
            raise self.fail[call[0]]
        if self.block:
            try:
                await asyncio.Event().wait()
            except asyncio.CancelledError:
                self.cancelled.append(call)
                raise
        await asyncio.sleep(0)

    async def wait_material(self) -> None:
        await self._act(("wait_material",))

    async def move_to(self, point_name: str) -> None:
        await self._act(("move_to", point_name))

    async def set_gripper(self, closed: bool) -> None:
        await self._act(("gripper", closed))

    async def stop_motion(self, mode: StopMode) -> None:
        self.calls.append(("stop", mode))

    async def wait_fault(self) -> Fault:
        while not self.active:
            self._changed.clear()
            await self._changed.wait()
        return self.active[0]

    async def faults(self) -> list[Fault]:
        return list(self.active)

    def inject(self, fault: Fault) -> None:
        self.active.append(fault)
        self._changed.set()


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        self.t += 0.25
        return self.t


def run(coro: Coroutine[Any, Any, None]) -> None:
    asyncio.run(asyncio.wait_for(coro, timeout=10))


def make(cycles=None, **kw) -> tuple[Supervisor, FakeCell]:
    cell = FakeCell()
    assert isinstance(cell, CellIO)
    sup = Supervisor(cell, [box(0), box(1)] if cycles is None else cycles, home="home",
                     clock=Clock(), **kw)
    return sup, cell


async def drive_to(sup: Supervisor, target: State) -> list[State]:
    """From Idle: start, then step until ``target`` is the current state; the states visited."""
    seen = [sup.state]
    if target is S.Idle:
        return seen
    sup.start()
    while sup.state is not target:
        seen.append(await sup.step())
        assert len(seen) < 50, f"never reached {target}: {seen}"
    return seen


async def settle() -> None:
    for _ in range(10):
        await asyncio.sleep(0)


NOMINAL = [S.WaitMaterial, S.LowerZ, S.CloseGripper, S.Lift, S.Move, S.Lower, S.OpenGripper,
           S.Return]


def test_transition_table_shape() -> None:
    for s in State:
        assert s.value, f"{s} has no doc of what it waits for"
        if s is not S.Fault:
            assert TRANSITIONS[(s, Event.FAULT)] is S.Fault, s
    assert TRANSITIONS[(S.Fault, Event.RESET)] is S.Idle
    assert [k for k in TRANSITIONS if k[0] is S.Fault] == [(S.Fault, Event.RESET)]
    # The nominal cycle closes on itself, each step by exactly one non-fault event
    for a, b in itertools.pairwise([*NOMINAL, NOMINAL[0]]):
        nxt = [v for (st, ev), v in TRANSITIONS.items() if st is a and ev is not Event.FAULT
               and v is not S.Idle]
        assert nxt == [b], f"{a} -> {nxt}, expected {b}"


def test_two_full_cycles_then_done() -> None:
    async def body() -> None:
        sup, cell = make()
        states = await drive_to(sup, S.Idle)
        sup.start()
        for _ in range(1 + 1 + 8 + 8 + 1):  # Idle, Home, 2 cycles, DONE
            states.append(await sup.step())
        assert states == [S.Idle, S.Home, *NOMINAL, *NOMINAL, S.WaitMaterial, S.Idle], states
        assert cell.calls == [("move_to", "home"), *cycle_calls(0), *cycle_calls(1)], cell.calls
        assert sup.boxes_done == 2
        assert sup.log[-1].event is Event.DONE and sup.log[-1].next_state is S.Idle
        # every transition is logged with increasing supervisor-clock times
        times = [e.time_s for e in sup.log]
        assert times == sorted(times) and len(sup.log) == len(states) - 1
        assert [(e.state, e.next_state) for e in sup.log] == list(itertools.pairwise(states))
    run(body())


@pytest.mark.parametrize("state", [s for s in State if s is not S.Fault], ids=lambda s: s.name)
def test_fault_in_every_state(state: State) -> None:
    async def body() -> None:
        sup, cell = make()
        await drive_to(sup, state)
        cell.block = True
        n_calls = len(cell.calls)
        task = asyncio.ensure_future(sup.step())
        await settle()
        assert not task.done(), f"{state.name} did not wait"
        cell.inject(Fault(FaultCause.ESTOP, "button 2"))
        assert await task is S.Fault
        fault_entry, stop_entry = sup.log[-2], sup.log[-1]
        assert (fault_entry.state, fault_entry.event, fault_entry.next_state) == (
            state, Event.FAULT, S.Fault), fault_entry
        assert fault_entry.detail == "emergency stop: button 2"
        assert stop_entry.detail == "motion stopped: IMMEDIATE"
        assert fault_entry.time_s < stop_entry.time_s
        assert cell.calls[-1] == ("stop", StopMode.IMMEDIATE), cell.calls[n_calls:]
        started = cell.calls[n_calls:-1]
        # whatever the state was waiting on was cancelled, not left running
        assert cell.cancelled == started, (started, cell.cancelled)
        assert sup.last_fault == Fault(FaultCause.ESTOP, "button 2")
    run(body())


def test_reset_refused_while_fault_active_then_no_motion_until_start() -> None:
    async def body() -> None:
        sup, cell = make()
        await drive_to(sup, S.Move)            # box 0 gripped, moving to the pallet
        cell.block = True
        task = asyncio.ensure_future(sup.step())
        await settle()
        cell.inject(Fault(FaultCause.SERVO_ALARM, "drive fault", axis=1))
        assert await task is S.Fault
        with pytest.raises(SupervisorError, match=r"faults still active: servo alarm \(axis 1\)"):
            await sup.reset()
        with pytest.raises(SupervisorError, match="Start is allowed in Idle only, not in Fault"):
            sup.start()
        assert sup.state is S.Fault
        cell.active.clear()
        cell.block = False
        await sup.reset()
        assert await sup.step() is S.Idle
        assert sup.log[-1].event is Event.RESET
        n_calls = len(cell.calls)
        idle = asyncio.ensure_future(sup.step())
        for _ in range(20):
            await asyncio.sleep(0.001)
        assert not idle.done() and sup.state is S.Idle
        assert cell.calls[n_calls:] == [], f"moved after reset without start: {cell.calls}"
        sup.start()
        assert await idle is S.Home
        states = [await sup.step() for _ in range(3)]
        assert states == [S.WaitMaterial, S.LowerZ, S.CloseGripper]
        # the interrupted box 0 is done again, starting from the safe home point
        assert cell.calls[n_calls:] == [("move_to", "home"), *cycle_calls(0)[:2]]
    run(body())


def test_stale_start_does_not_replay_after_fault() -> None:
    async def body() -> None:
        sup, cell = make()
        sup.start()                              # given in Idle ...
        cell.inject(Fault(FaultCause.WATCHDOG))  # ... but a fault is already there
        assert await sup.step() is S.Fault
        assert cell.calls == [("stop", StopMode.RAMP)]
        cell.active.clear()
        await sup.reset()
        assert await sup.step() is S.Idle
        idle = asyncio.ensure_future(sup.step())
        await settle()
        assert not idle.done(), "the start given before the fault replayed by itself"
        idle.cancel()
    run(body())


def test_operator_commands_in_wrong_state() -> None:
    async def body() -> None:
        sup, _ = make()
        with pytest.raises(SupervisorError, match="Reset is allowed in Fault only, not in Idle"):
            await sup.reset()
        await drive_to(sup, S.Lift)
        with pytest.raises(SupervisorError, match="Start is allowed in Idle only, not in Lift"):
            sup.start()
    run(body())


def test_cycle_stop_finishes_the_box_first() -> None:
    async def body() -> None:
        sup, cell = make(cycles=itertools.repeat(box(0)))
        await drive_to(sup, S.Move)
        sup.request_cycle_stop()
        states = [await sup.step() for _ in range(5)]
        assert states == [S.Lower, S.OpenGripper, S.Return, S.WaitMaterial, S.Idle], states
        assert sup.boxes_done == 1 and sup.log[-1].event is Event.CYCLE_STOP
        assert cell.calls[-1] == ("move_to", "lift")
    run(body())


def test_fault_during_return_does_not_place_the_box_again() -> None:
    async def body() -> None:
        sup, cell = make()
        await drive_to(sup, S.Return)
        cell.fail["move_to"] = BusError("write", 0x40, 2)
        assert await sup.step() is S.Fault
        assert sup.last_fault.cause is FaultCause.LINK_ERROR
        assert "write at 0x0040 answered with error response 2" in sup.log[-2].detail
        assert cell.calls[-1] == ("stop", StopMode.RAMP)
        del cell.fail["move_to"]
        await sup.reset()
        await sup.step()
        n = len(cell.calls)
        await drive_to(sup, S.CloseGripper)
        assert sup.boxes_done == 1
        assert cell.calls[n:] == [("move_to", "home"), ("wait_material",), ("move_to", "pick")]
        assert sup.current_cycle == box(1), sup.current_cycle
    run(body())


def test_failed_action_and_timeout_are_faults() -> None:
    async def body() -> None:
        sup, cell = make()
        await drive_to(sup, S.CloseGripper)
        cell.fail["gripper"] = RuntimeError("no pressure")
        assert await sup.step() is S.Fault
        assert sup.last_fault == Fault(FaultCause.ACTION_ERROR,
                                       "CloseGripper: RuntimeError('no pressure')")
        sup2, cell2 = make(state_timeouts_s={S.Move: 0.02})
        await drive_to(sup2, S.Move)
        cell2.block = True
        assert await sup2.step() is S.Fault
        assert sup2.last_fault == Fault(FaultCause.TIMEOUT, "Move waited longer than 0.02 s")
        assert cell2.cancelled == [("move_to", "b0.above")]
    run(body())


def test_stop_mode_is_configurable_per_cause() -> None:
    assert DEFAULT_STOP_MODES[FaultCause.ESTOP] is StopMode.IMMEDIATE
    assert DEFAULT_STOP_MODES[FaultCause.UNDERRUN] is StopMode.RAMP
    assert set(DEFAULT_STOP_MODES) == set(FaultCause)

    async def body() -> None:
        sup, cell = make(stop_modes={FaultCause.UNDERRUN: StopMode.IMMEDIATE})
        cell.inject(Fault(FaultCause.UNDERRUN, "fifo empty at tick 1234"))
        assert await sup.step() is S.Fault
        assert cell.calls == [("stop", StopMode.IMMEDIATE)]
        sup2, cell2 = make()
        cell2.inject(Fault(FaultCause.Z_LIMIT_LOW))
        await sup2.step()
        assert cell2.calls == [("stop", StopMode.IMMEDIATE)]
    run(body())


def test_failed_stop_is_logged() -> None:
    async def body() -> None:
        sup, cell = make()

        async def broken(mode: StopMode) -> None:
            raise BusError("write", 0x10, 3)
        cell.stop_motion = broken
        cell.inject(Fault(FaultCause.LINK_ERROR, "no answer"))
        assert await sup.step() is S.Fault
        assert sup.log[-1].detail.startswith("stop_motion(RAMP) failed: BusError")
    run(body())


@pytest.mark.parametrize(("kw", "message"), [
    ({"home": ""}, "Home point must be a non-empty name"),
    ({"state_timeouts_s": {S.Idle: 1.0}}, "not <State.Idle"),
    ({"state_timeouts_s": {S.Move: -1}}, "Timeout of Move must be a positive number"),
    ({"stop_modes": {"estop": StopMode.RAMP}}, "must map FaultCause to StopMode"),
])
def test_bad_configuration(kw: dict, message: str) -> None:
    kw = {"home": "home", **kw}
    with pytest.raises(SupervisorError, match=message):
        Supervisor(FakeCell(), [], clock=Clock(), **kw)
