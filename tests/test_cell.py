"""sw.cell over a fake register bus: jogging, material, moves, gripper, faults, stops, and the
supervisor's work cycle through DriverCell (fault, reset refused while active, restart)."""

from __future__ import annotations

import asyncio
import heapq
import itertools
from collections.abc import Callable, Coroutine
from typing import Any

import pytest

from sw.bus import BusError
from sw.cell import (
    CellError,
    DriverCell,
    DriverJogAxes,
    PlannedMove,
    map_faults,
)
from sw.driver import DriverError, MotionDriver
from sw.regmap import REGMAP
from sw.supervisor import CellIO, CycleTargets, Fault, FaultCause, State, StopMode, Supervisor
from sw.teach.session import JogAxes

TICK_HZ = 50e6 / 1024  # the reset CONFIG / CLK_HZ: 50 MHz, tick every 2**10 clocks
OFF = {r.name: r.offset for r in REGMAP}
NAME = {v: k for k, v in OFF.items()}
FAULT_BIT = {f.name: f.offset for f in REGMAP.by_name("FAULT").fields}


class FakeFabric:
    """A register-level fake of the core on a virtual clock.

    ``sleep`` parks the caller until the virtual time reaches its wake time; a ticker task
    advances time to the earliest wake once every task is blocked. Moves: the test's planner
    announces ``(target_steps, duration_s)`` with :meth:`expect_move`; ``CTRL.start`` runs it,
    the positions jump to the target when the duration has passed (``abort`` first: they stay).
    """

    def __init__(self) -> None:
        self.t = 0.0
        self.regs = {r.offset: (r.reset or 0) for r in REGMAP}
        self.writes: list[tuple[float, str, int]] = []
        self.pos = [0, 0, 0, 0]
        self.state = 0
        self.held: set[str] = set()  # fault sources still active (re-set after a clear)
        self.trips: dict[int, str] = {}  # axis -> "inhibit_neg" / "inhibit_pos"
        self.material = 0
        self.pending: tuple[tuple[int, ...], float] | None = None
        self.move_end: float | None = None
        self.words = 0
        self.jog: dict[int, int] = {}  # axis -> steps per poll while jogging
        self.jog_stopping: dict[int, int] = {}  # axis -> polls left until rest
        self.fail_read: int | None = None
        self._wakes: list[tuple[float, int, asyncio.Future[None]]] = []
        self._seq = itertools.count()
        self._events: list[tuple[float, int, Callable[[], None]]] = []

    # -- test controls -------------------------------------------------------------------
    def at(self, t: float, fn: Callable[[], None]) -> None:
        heapq.heappush(self._events, (t, next(self._seq), fn))

    def raise_fault(self, name: str, held: bool = True, axis: int = 0, side: int = 0) -> None:
        if not self.regs[OFF["FAULT"]]:
            self.regs[OFF["FAULT_CAUSE"]] = (FAULT_BIT[name] + 1) | axis << 8 | side << 12
        self.regs[OFF["FAULT"]] |= 1 << FAULT_BIT[name]
        if held:
            self.held.add(name)
        if name != "timing_wait":
            self._halt()

    def expect_move(self, target: tuple[int, ...], duration_s: float) -> None:
        self.pending = (target, duration_s)

    def _halt(self) -> None:
        self.state, self.move_end, self.jog = 0, None, {}

    # -- RegisterBus ---------------------------------------------------------------------
    async def read(self, addr: int) -> int:
        if addr == self.fail_read:
            raise BusError("read", addr, 2)
        name = NAME[addr]
        if name == "STATUS":
            return self.state | int(not self.words) << 2
        if name == "INPUTS":
            return self.material << 1 | int("estop" in self.held)
        if name.endswith("_POS"):
            return self.pos[int(name[4])] & 0xFFFF_FFFF
        if name.endswith("_AXIS_STATUS"):
            a = int(name[4])
            moving = a in self.jog or a in self.jog_stopping
            trip = {"inhibit_neg": 1 << 6, "inhibit_pos": 1 << 5}.get(self.trips.get(a, ""), 0)
            return int(moving) | trip
        if name in ("FIFO_LEVEL", "SEG_DATA", "CTRL", "WDT_KICK") or "AXIS_CTRL" in name:
            return 0
        return self.regs[addr]

    async def write(self, addr: int, value: int) -> None:
        name = NAME[addr]
        self.writes.append((self.t, name, value))
        if name == "FAULT":
            self.regs[addr] &= ~value
            for src in list(self.held):
                self.regs[addr] |= 1 << FAULT_BIT[src]
            if not self.regs[addr]:
                self.regs[OFF["FAULT_CAUSE"]] = 0
        elif name == "MATERIAL_EVENT":
            self.regs[addr] &= ~value
        elif name == "SEG_DATA":
            self.words += 1
        elif name == "CTRL":
            if value & 4:  # abort
                self._halt()
                self.words = 0
            elif value & 2:  # stop: ramps for 0.05 s
                if self.state:
                    self.state, self.move_end = 3, None
                    self.at(self.t + 0.05, self._halt)
            elif value & 1 and self.pending and not self.regs[OFF["FAULT"]]:
                target, dur = self.pending
                self.state, self.move_end, self.words = 1, self.t + dur, 0
                self.at(self.move_end, lambda: self._arrive(target))
        elif name.endswith("_AXIS_CTRL"):
            a = int(name[4])
            if value & 1:
                raw = self.regs[OFF[f"AXIS{a}_JOG_VEL"]]
                self.jog[a] = -100 if raw >> 31 else 100
            if value & 2 and a in self.jog:
                del self.jog[a]
                self.jog_stopping[a] = 3
        else:
            self.regs[addr] = value

    def _arrive(self, target: tuple[int, ...]) -> None:
        if self.state == 1:
            self.pos = list(target)
            self.state, self.move_end, self.pending = 0, None, None

    async def sleep(self, seconds: float) -> None:
        fut: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._wakes, (self.t + seconds, next(self._seq), fut))
        await fut

    async def ticker(self) -> None:
        """Advance virtual time whenever every other task is blocked."""
        while True:
            for _ in range(30):
                await asyncio.sleep(0)
            if not self._wakes:
                continue
            t, _, fut = heapq.heappop(self._wakes)
            while self._events and self._events[0][0] <= t:
                et, _, fn = heapq.heappop(self._events)
                self.t = max(self.t, et)
                fn()
            self.t = max(self.t, t)
            for a in list(self.jog):
                self.pos[a] += self.jog[a]
            for a in list(self.jog_stopping):
                self.jog_stopping[a] -= 1
                if not self.jog_stopping[a]:
                    del self.jog_stopping[a]
            if not fut.done():
                fut.set_result(None)


def run(fab: FakeFabric, coro: Coroutine[Any, Any, Any]) -> Any:
    async def main() -> Any:
        tick = asyncio.ensure_future(fab.ticker())
        try:
            return await asyncio.wait_for(coro, timeout=20)
        finally:
            tick.cancel()

    return asyncio.run(main())


async def connected(fab: FakeFabric) -> MotionDriver:
    d = MotionDriver(fab)
    await d.connect()
    return d


def names_written(fab: FakeFabric, name: str) -> list[int]:
    return [v for _, n, v in fab.writes if n == name]


# -- jogging ---------------------------------------------------------------------------------
def test_jog_writes_the_ramp_registers_in_their_per_tick_formats() -> None:
    fab = FakeFabric()

    async def go() -> None:
        d = await connected(fab)
        axes = DriverJogAxes(d, accel_steps_s2=TICK_HZ**2 / 1024, jerk_steps_s3=0.0)
        assert isinstance(axes, JogAxes)
        await axes.jog(1, -TICK_HZ)  # -1 step/tick
        await axes.stop(1)

    run(fab, go())
    # By hand: 1 step/tick with 22 fraction bits = 2**22 (negative: two's complement);
    # 2**-10 steps/tick^2 with 28 fraction bits = 2**18.
    assert names_written(fab, "AXIS1_JOG_VEL") == [(1 << 32) - (1 << 22)], fab.writes
    assert names_written(fab, "AXIS1_JOG_ACCEL") == [1 << 18], fab.writes
    assert names_written(fab, "AXIS1_JOG_JERK") == [0], fab.writes
    assert names_written(fab, "AXIS1_AXIS_CTRL") == [1, 2], fab.writes


def test_stop_returns_only_at_rest_and_positions_read_the_counters() -> None:
    fab = FakeFabric()

    async def go() -> tuple[list[int], list[int], float]:
        d = await connected(fab)
        axes = DriverJogAxes(d, accel_steps_s2=1e5, poll_s=0.01)
        await axes.jog(0, 1000.0)
        await d.bus.sleep(0.05)
        await axes.stop(0)
        t_stop = fab.t
        p1 = await axes.position_steps()
        await d.bus.sleep(0.1)
        return p1, await axes.position_steps(), t_stop

    p1, p2, t_stop = run(fab, go())
    assert p1 == p2 and p1[0] > 0 and p1[1:] == [0, 0, 0], (p1, p2)
    assert t_stop >= 0.08 - 1e-9, f"stop returned at {t_stop} s, before the 3 ramp polls ended"


def test_stop_times_out_when_the_axis_never_rests() -> None:
    fab = FakeFabric()

    async def go() -> None:
        d = await connected(fab)
        axes = DriverJogAxes(d, accel_steps_s2=1e5, poll_s=0.01, stop_timeout_s=0.02)
        await axes.jog(2, 500.0)
        fab.jog_stopping[2] = 10**9  # the fake never comes to rest
        await axes.stop(2)

    with pytest.raises(DriverError, match=r"axis 2 still moving 0\.02 s after jog_stop"):
        run(fab, go())


@pytest.mark.parametrize(("kw", "msg"), [
    ({"accel_steps_s2": 0.0}, r"Jog acceleration \[steps/s\^2\]\[0\] must be a positive"),
    ({"accel_steps_s2": [1.0, 2.0]}, "must be one number or 4 of them"),
    ({"accel_steps_s2": 1.0, "jerk_steps_s3": -1.0}, "must be a non-negative finite number"),
    ({"accel_steps_s2": 1.0, "poll_s": 0}, r"Poll period \[s\] must be a positive"),
])
def test_jog_axes_arguments_are_validated(kw: dict, msg: str) -> None:
    with pytest.raises(CellError, match=msg):
        DriverJogAxes(MotionDriver(FakeFabric()), **kw)


# -- fault mapping ---------------------------------------------------------------------------
def test_fault_mapping_names_the_z_limit_side_and_other_axes() -> None:
    no_cause = {"source": 0, "axis": 0, "side": 0}
    got = map_faults({"limit"}, no_cause, {2: {"inhibit_neg": 1}, 0: {"inhibit_pos": 1}})
    assert [(f.cause, f.axis) for f in got] == [(FaultCause.ACTION_ERROR, 0),
                                                (FaultCause.Z_LIMIT_LOW, 2)], got
    assert "max limit switch tripped (axis 0)" in got[0].detail, got
    got = map_faults({"limit"}, {"source": 2, "axis": 2, "side": 1}, {})
    assert [(f.cause, f.axis) for f in got] == [(FaultCause.Z_LIMIT_HIGH, 2)], got


def test_fault_mapping_orders_by_severity_and_ignores_timing_wait() -> None:
    cause = {"source": 3, "axis": 1, "side": 0}  # alarm first, on axis 1
    got = map_faults({"timing_wait", "underrun", "alarm", "estop", "watchdog"}, cause, {})
    assert [(f.cause, f.axis) for f in got] == [
        (FaultCause.ESTOP, None), (FaultCause.SERVO_ALARM, 1), (FaultCause.WATCHDOG, None),
        (FaultCause.UNDERRUN, None)], got
    assert map_faults({"timing_wait"}, cause, {}) == []
    got = map_faults({"bad_value"}, cause, {})
    assert [(f.cause, f.detail) for f in got] == [(FaultCause.ACTION_ERROR,
                                                   "fabric fault bad_value")], got


# -- DriverCell ------------------------------------------------------------------------------
class Planner:
    """Fake move planner: fixed targets, tells the fake fabric what the move will do."""

    def __init__(self, fab: FakeFabric, points: dict[str, tuple[int, ...]], dur: float = 0.3,
                 lie: bool = False) -> None:
        self.fab, self.points, self.dur, self.lie = fab, points, dur, lie
        self.calls: list[tuple[str, tuple[int, ...]]] = []

    def __call__(self, name: str, start: tuple[int, ...]) -> PlannedMove:
        self.calls.append((name, start))
        target = self.points[name]
        reach = tuple(v + 1 for v in target) if self.lie else target
        self.fab.expect_move(reach, self.dur)
        return PlannedMove([7] * 17 * 3, 17, target, self.dur)


def cell_for(fab: FakeFabric, points: dict | None = None, **kw: Any) -> tuple[DriverCell, Planner]:
    planner = Planner(fab, points or {"a": (10, -20, 30, 40), "b": (0, 5, 0, 0)},
                      **{k: kw.pop(k) for k in ("dur", "lie") if k in kw})
    driver = MotionDriver(fab)
    asyncio.run(driver.connect())  # the fake answers without sleeping
    return DriverCell(driver, planner, poll_s=0.01, **kw), planner


def test_wait_material_on_the_sticky_event_clears_it_and_on_the_level() -> None:
    fab = FakeFabric()
    cell, _ = cell_for(fab)
    assert isinstance(cell, CellIO)
    fab.at(0.5, lambda: fab.regs.__setitem__(OFF["MATERIAL_EVENT"], 1))

    async def go() -> tuple[float, float]:
        await cell.wait_material()
        t1 = fab.t
        fab.at(fab.t + 0.3, lambda: setattr(fab, "material", 1))
        await cell.wait_material()  # no new event: the level alone (item still waiting)
        return t1, fab.t

    t1, t2 = run(fab, go())
    assert 0.5 <= t1 <= 0.52, f"event at 0.5 s noticed at {t1} s (poll 0.01 s)"
    assert fab.regs[OFF["MATERIAL_EVENT"]] == 0, "event not cleared"
    assert names_written(fab, "MATERIAL_EVENT") == [1], fab.writes
    assert t1 + 0.3 - 1e-9 <= t2 <= t1 + 0.32, (t1, t2)


def test_move_to_plans_from_the_counters_streams_and_waits_for_rest() -> None:
    fab = FakeFabric()
    fab.pos = [1, 2, 3, 4]
    cell, planner = cell_for(fab, dur=0.3)
    run(fab, cell.move_to("a"))
    assert planner.calls == [("a", (1, 2, 3, 4))], planner.calls
    assert fab.pos == [10, -20, 30, 40] and fab.t >= 0.3, (fab.pos, fab.t)
    seq = [(n, v) for _, n, v in fab.writes if n in ("CTRL", "SEG_DATA")]
    assert seq[0] == ("CTRL", 4), "no flush before streaming"
    assert seq[1:] == [("SEG_DATA", 7)] * 51 + [("CTRL", 1)], seq
    assert names_written(fab, "WDT_KICK"), "the watchdog was not petted while moving"


def test_move_that_ends_off_target_is_an_error_naming_the_numbers() -> None:
    fab = FakeFabric()
    cell, _ = cell_for(fab, lie=True)
    with pytest.raises(CellError, match=r"'b' ended at \[1, 6, 1, 1\] steps, planned "
                                        r"\[0, 5, 0, 0\]"):
        run(fab, cell.move_to("b"))


def test_a_fault_during_a_move_is_left_to_the_fault_watch_then_named() -> None:
    fab = FakeFabric()
    cell, _ = cell_for(fab, dur=1.0)
    fab.at(0.3, lambda: fab.raise_fault("estop"))
    with pytest.raises(CellError, match="Fabric fault during the move: emergency stop"):
        run(fab, cell.move_to("a"))
    # It waited a few polls for the supervisor's fault watch before raising.
    assert 0.35 <= fab.t <= 0.5 and fab.pos == [0, 0, 0, 0], (fab.t, fab.pos)


def test_gripper_drives_the_output_and_waits_the_settle_time() -> None:
    fab = FakeFabric()
    cell, _ = cell_for(fab, gripper_settle_s=0.25)

    async def go() -> list[float]:
        await cell.set_gripper(True)
        t1 = fab.t
        await cell.set_gripper(False)
        return [t1, fab.t]

    times = run(fab, go())
    assert names_written(fab, "OUTPUTS") == [1, 0], fab.writes
    assert times == pytest.approx([0.25, 0.5]), times


def test_wait_fault_and_acknowledge_through_faults() -> None:
    fab = FakeFabric()
    cell, _ = cell_for(fab)
    fab.at(0.2, lambda: fab.raise_fault("timing_wait", held=False))  # informational only
    fab.at(0.4, lambda: fab.raise_fault("estop"))

    async def go() -> tuple[Fault, float, list[Fault], list[Fault]]:
        f = await cell.wait_fault()
        t = fab.t
        still = await cell.faults()  # E-stop still pressed: stays
        fab.held.discard("estop")
        return f, t, still, await cell.faults()

    f, t, still, after = run(fab, go())
    assert f.cause is FaultCause.ESTOP and 0.4 <= t <= 0.42, (f, t)
    assert [x.cause for x in still] == [FaultCause.ESTOP], still
    assert after == [] and fab.regs[OFF["FAULT"]] == 0, (after, fab.regs[OFF["FAULT"]])


def test_a_latched_z_limit_is_reported_with_its_side() -> None:
    fab = FakeFabric()
    cell, _ = cell_for(fab)
    fab.trips[2] = "inhibit_pos"
    fab.raise_fault("limit", held=False, axis=2, side=1)
    got = run(fab, cell.latched_faults())
    assert [(f.cause, f.axis) for f in got] == [(FaultCause.Z_LIMIT_HIGH, 2)], got


@pytest.mark.parametrize(("mode", "ctrl"), [(StopMode.IMMEDIATE, [4]), (StopMode.RAMP, [2, 4])])
def test_stop_motion_modes(mode: StopMode, ctrl: list[int]) -> None:
    fab = FakeFabric()
    fab.state = 1
    cell, _ = cell_for(fab)
    run(fab, cell.stop_motion(mode))
    assert names_written(fab, "CTRL") == ctrl and fab.state == 0, (fab.writes, fab.state)
    if mode is StopMode.RAMP:
        t_abort = next(t for t, n, v in fab.writes if n == "CTRL" and v == 4)
        assert t_abort >= 0.05, f"flushed at {t_abort} s, before the 0.05 s ramp ended"


def test_bus_error_propagates_as_bus_error() -> None:
    fab = FakeFabric()
    fab.fail_read = OFF["FAULT"]
    cell, _ = cell_for(fab)
    with pytest.raises(BusError):
        run(fab, cell.wait_fault())


# -- the supervisor's work cycle through DriverCell ------------------------------------------
POINTS = {"home": (0, 0, 500, 0), "pick": (100, 0, 0, 0), "lift": (100, 0, 400, 0),
          "above": (-50, 60, 400, 900), "place": (-50, 60, 100, 900)}
BOX = CycleTargets(pick="pick", lift="lift", above_place="above", place="place",
                   retreat="above", back="lift")


def test_work_cycle_fault_in_move_reset_refused_then_resume_only_on_start() -> None:
    fab = FakeFabric()
    cell, planner = cell_for(fab, POINTS, dur=0.2, gripper_settle_s=0.1)
    sup = Supervisor(cell, [BOX, BOX], home="home", clock=lambda: fab.t)

    async def until(state: State, limit: int = 30) -> None:
        for _ in range(limit):
            if sup.state is state:
                return
            await sup.step()
        raise AssertionError(f"never reached {state}; log {sup.log}")

    async def go() -> None:
        fab.material = 1  # the first item is waiting
        sup.start()
        await until(State.Move)
        # E-stop half way through the planned move above the place point.
        fab.at(fab.t + 0.1, lambda: fab.raise_fault("estop"))
        fab.at(fab.t + 0.1, lambda: setattr(fab, "material", 0))
        await sup.step()
        assert sup.state is State.Fault, sup.log
        assert sup.last_fault is not None and sup.last_fault.cause is FaultCause.ESTOP
        assert names_written(fab, "CTRL")[-1] == 4, "E-stop fault did not abort"
        assert fab.pos != list(POINTS["above"]), "the fake kept moving through the fault"
        with pytest.raises(Exception, match="Reset refused: faults still active: emergency"):
            await sup.reset()
        fab.held.discard("estop")
        await sup.reset()
        await sup.step()
        assert sup.state is State.Idle
        n_moves = len(planner.calls)
        # Idle waits for the operator: time passes, nothing moves.
        idle = asyncio.ensure_future(sup.step())
        await fab.sleep(1.0)
        assert not idle.done() and len(planner.calls) == n_moves, planner.calls
        sup.start()
        await idle
        # After the restart: home, then the interrupted box again (the item is still held).
        fab.material = 1
        await until(State.WaitMaterial)
        while sup.boxes_done < 2:
            await sup.step()
        await until(State.Idle)  # Return, then no more boxes

    run(fab, go())
    names = [n for n, _ in planner.calls]
    one = ["pick", "lift", "above", "place", "above", "lift"]
    assert names == ["home", *one[:3], "home", *one, *one], names
    assert sup.boxes_done == 2 and fab.pos == list(POINTS["lift"]), (sup.boxes_done, fab.pos)
    gripper = names_written(fab, "OUTPUTS")
    assert gripper == [1, 1, 0, 1, 0], gripper


# -- PointMovePlanner ------------------------------------------------------------------------
def test_point_move_planner_ends_on_the_point_within_limits() -> None:
    from sw.bounds import rest_to_rest_vaj
    from sw.cell import PointMovePlanner
    from sw.segments import records_positions, unpack

    spu = [100.0, 100.0, 100.0, 200.0]
    planner = PointMovePlanner({"p": (12.345, -3.0, 7.5, 45.0)}, [200.0] * 4, [2000.0] * 4,
                               [40000.0] * 4, spu, TICK_HZ, method="baseline")
    move = planner("p", (0, 0, 0, 0))
    # By hand: 12.345 mm x 100 = 1234.5 -> 1234 or 1235; the others exact.
    assert move.target_steps[1:] == (-300, 750, 9000) and move.target_steps[0] in (1234, 1235)
    records = unpack(list(move.words), 4)
    # 4 words per axis, the header in their spare nibbles: 16 words per record.
    assert len(move.words) == 16 * len(records) and move.record_words == 16, len(move.words)
    end = records_positions(records)[-1].tolist()
    assert end == list(move.target_steps), (end, move.target_steps)
    n_ticks = sum(r.n_ticks for r in records)
    assert n_ticks == round(move.duration_s * TICK_HZ), (n_ticks, move.duration_s)
    t_min = rest_to_rest_vaj(45.0, 200.0, 2000.0, 40000.0)  # r: the longest move
    assert move.duration_s >= t_min, (move.duration_s, t_min)
    assert planner("p", move.target_steps).words == ()
    with pytest.raises(CellError, match="Unknown point 'q'; known: p"):
        planner("q", (0, 0, 0, 0))
