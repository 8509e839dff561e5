"""The work-cycle supervisor: the paper's pick-and-place cycle as an explicit state machine.

::

    Idle --start--> Home --> WaitMaterial --> LowerZ --> CloseGripper --> Lift --> Move
     ^                        ^    |                                               |
     |                        |    +--> Idle   (cycle stop requested / no more boxes)
     |                        |                                                    v
     |                      Return <-- OpenGripper <-- Lower <---------------------+
     |
     +--reset-- Fault <-- every other state, on a fault: z limit, servo alarm, E-stop,
                          watchdog, FIFO underrun, link error, state timeout, failed action
                          (motion stopped as configured, logged with time and cause)

Every transition is one entry of :data:`TRANSITIONS`; each :class:`State`'s value says what it
waits for (both in :mod:`sw.supervisor_states`, re-exported here). The machine drives the cell
only through :class:`CellIO`, so a fake drives the tests and the integrator binds the real
driver. After a fault the operator must ``reset`` (refused while any fault is still active); the
machine then waits in ``Idle`` and moves again only when the operator calls ``start``, which
first goes ``Home``. A box counts as placed once its ``OpenGripper`` completes; a cycle
interrupted earlier is repeated after the restart.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time
from collections.abc import Awaitable, Callable, Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from types import MappingProxyType
from typing import Protocol, runtime_checkable

from sw.bus import BusError
from sw.supervisor_states import TRANSITIONS, Event, State

__all__ = [
    "DEFAULT_STOP_MODES",
    "TRANSITIONS",
    "CellIO",
    "CycleTargets",
    "Event",
    "Fault",
    "FaultCause",
    "LogEntry",
    "State",
    "StopMode",
    "Supervisor",
    "SupervisorError",
]


class FaultCause(Enum):
    """Why the machine entered Fault."""

    Z_LIMIT_LOW = "z lower limit switch"
    Z_LIMIT_HIGH = "z upper limit switch"
    SERVO_ALARM = "servo alarm"
    ESTOP = "emergency stop"
    WATCHDOG = "fabric watchdog expired"
    UNDERRUN = "segment FIFO underrun"
    LINK_ERROR = "register bus error"
    TIMEOUT = "state timeout"
    ACTION_ERROR = "cell action failed"


class StopMode(Enum):
    """How motion is stopped on a fault."""

    RAMP = "controlled stop through the ramp generator"
    IMMEDIATE = "step output cut at once"


DEFAULT_STOP_MODES: Mapping[FaultCause, StopMode] = MappingProxyType({
    # Hard safety inputs: a ramp would keep driving into the limit or the person.
    FaultCause.Z_LIMIT_LOW: StopMode.IMMEDIATE,
    FaultCause.Z_LIMIT_HIGH: StopMode.IMMEDIATE,
    FaultCause.SERVO_ALARM: StopMode.IMMEDIATE,
    FaultCause.ESTOP: StopMode.IMMEDIATE,
    # Host-side trouble: the mechanics are fine, so stop without a jolt (no shaken stack).
    FaultCause.WATCHDOG: StopMode.RAMP,
    FaultCause.UNDERRUN: StopMode.RAMP,
    FaultCause.LINK_ERROR: StopMode.RAMP,
    FaultCause.TIMEOUT: StopMode.RAMP,
    FaultCause.ACTION_ERROR: StopMode.RAMP,
})
"""Stop mode per fault cause unless the caller configures another."""


@dataclass(frozen=True)
class Fault:
    """One fault: its cause, a free-text detail and the axis concerned, if any."""

    cause: FaultCause
    detail: str = ""
    axis: int | None = None

    def __str__(self) -> str:
        where = f" (axis {self.axis})" if self.axis is not None else ""
        return f"{self.cause.value}{where}{': ' + self.detail if self.detail else ''}"


@dataclass(frozen=True)
class LogEntry:
    """One line of the event log: time [s, supervisor clock], state, event, detail, next state."""

    time_s: float
    state: State
    event: Event
    detail: str
    next_state: State


@dataclass(frozen=True)
class CycleTargets:
    """Names of the points one work cycle moves to (bound to taught / pallet points by CellIO).

    ``pick`` (LowerZ), ``lift`` (Lift), ``above_place`` (Move), ``place`` (Lower), then
    ``retreat`` and ``back`` (Return: up above the place point, back above the pick station).
    """

    pick: str
    lift: str
    above_place: str
    place: str
    retreat: str
    back: str


@runtime_checkable
class CellIO(Protocol):
    """What the supervisor needs from the cell; every call may raise :class:`BusError`.

    ``wait_material`` returns when the material sensor sees an item; ``move_to`` runs the
    planned move to a named point and returns when it is there; ``set_gripper`` returns when the
    gripper reports the requested state; ``wait_fault`` returns an active fault as soon as there
    is one (at once if one is already active); ``faults`` lists the active faults;
    ``stop_motion`` stops all axes in the given mode. A cancelled call must leave motion to the
    following ``stop_motion``.
    """

    async def wait_material(self) -> None: ...

    async def move_to(self, point_name: str) -> None: ...

    async def set_gripper(self, closed: bool) -> None: ...

    async def wait_fault(self) -> Fault: ...

    async def faults(self) -> list[Fault]: ...

    async def stop_motion(self, mode: StopMode) -> None: ...


class SupervisorError(RuntimeError):
    """An operator command not allowed in the current state (nothing changed)."""


class Supervisor:
    """Runs the work cycle over a :class:`CellIO`.

    Parameters
    ----------
    cell : CellIO
    cycles : iterable of CycleTargets
        One entry per box, in order (``itertools.repeat(t)`` for a fixed single-point cell);
        when it runs out the machine returns to Idle.
    home : str
        Safe point moved to after every start (z up, clear of the pallet).
    stop_modes : mapping FaultCause -> StopMode, optional
        Overrides of :data:`DEFAULT_STOP_MODES`.
    state_timeouts_s : mapping State -> float, optional
        Longest time a motion or gripper state may wait [s]; longer is a TIMEOUT fault.
    clock : callable, optional
        Time source for the event log [s]; ``time.monotonic`` by default.
    """

    def __init__(self, cell: CellIO, cycles: Iterable[CycleTargets], home: str,
                 stop_modes: Mapping[FaultCause, StopMode] | None = None,
                 state_timeouts_s: Mapping[State, float] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not isinstance(home, str) or not home:
            raise SupervisorError(f"Home point must be a non-empty name, not {home!r}")
        modes = dict(DEFAULT_STOP_MODES)
        for cause, mode in (stop_modes or {}).items():
            if not isinstance(cause, FaultCause) or not isinstance(mode, StopMode):
                raise SupervisorError(f"Stop modes must map FaultCause to StopMode, not "
                                      f"{cause!r}: {mode!r}")
            modes[cause] = mode
        timeouts = dict(state_timeouts_s or {})
        for st, t in timeouts.items():
            if st in (State.Idle, State.WaitMaterial, State.Fault) or not isinstance(st, State):
                raise SupervisorError(f"State timeouts apply to Home and the motion and gripper "
                                      f"states, not {st!r}")
            if type(t) not in (int, float) or not math.isfinite(t) or t <= 0:
                raise SupervisorError(f"Timeout of {st.name} must be a positive number of "
                                      f"seconds, not {t!r}")
        self._cell = cell
        self._cycles = iter(cycles)
        self._home = home
        self._modes = modes
        self._timeouts = timeouts
        self._clock = clock
        self._state = State.Idle
        self._start = asyncio.Event()
        self._reset = asyncio.Event()
        self._cycle_stop = False
        self._current: CycleTargets | None = None
        self._placed: CycleTargets | None = None
        self.last_fault: Fault | None = None
        """The fault that caused the latest entry into Fault."""
        self.boxes_done = 0
        """Boxes placed (OpenGripper completed) since construction."""
        self.log: list[LogEntry] = []
        """The event log: every transition, fault, stop and operator command, in order."""

    @property
    def state(self) -> State:
        """The current state."""
        return self._state

    @property
    def current_cycle(self) -> CycleTargets | None:
        """Targets of the box being handled (None between boxes)."""
        return self._current

    # -- operator ----------------------------------------------------------------------------
    def start(self) -> None:
        """Operator start: leave Idle (go Home, then run cycles). Only allowed in Idle."""
        if self._state is not State.Idle:
            raise SupervisorError(f"Start is allowed in Idle only, not in {self._state.name}")
        self._cycle_stop = False
        self._start.set()

    async def reset(self) -> None:
        """Operator reset: leave Fault for Idle. Refused while any fault is still active."""
        if self._state is not State.Fault:
            raise SupervisorError(f"Reset is allowed in Fault only, not in {self._state.name}")
        active = await self._cell.faults()
        if active:
            raise SupervisorError(f"Reset refused: faults still active: "
                                  f"{', '.join(map(str, active))}")
        self._reset.set()

    def request_cycle_stop(self) -> None:
        """Finish the current box, then go to Idle instead of waiting for the next item."""
        self._cycle_stop = True

    # -- the machine -------------------------------------------------------------------------
    async def run(self) -> None:
        """Step forever (cancel the task to end it)."""
        while True:
            await self.step()

    async def step(self) -> State:
        """Wait for whatever ends the current state, take the transition, return the new state."""
        state = self._state
        action = asyncio.ensure_future(self._action(state))
        watch = None if state is State.Fault else asyncio.ensure_future(self._cell.wait_fault())
        waiting = {action} if watch is None else {action, watch}
        done, _ = await asyncio.wait(waiting, timeout=self._timeouts.get(state),
                                     return_when=asyncio.FIRST_COMPLETED)
        for task in waiting - done:
            task.cancel()
        for task in waiting - done:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task
        # A fault wins over an action that finished in the same instant.
        if watch is not None and watch in done:
            exc = watch.exception()
            fault = (watch.result() if exc is None else self._fault_from(exc, "fault readout"))
            await self._fault(fault)
        elif action in done:
            exc = action.exception()
            if exc is None:
                self._take(action.result(), "")
            else:
                await self._fault(self._fault_from(exc, state.name))
        else:
            await self._fault(Fault(FaultCause.TIMEOUT, f"{state.name} waited longer than "
                                                         f"{self._timeouts[state]} s"))
        return self._state

    def _action(self, state: State) -> Awaitable[Event]:
        cell = self._cell
        actions: dict[State, Callable[[], Awaitable[Event]]] = {
            State.Idle: lambda: self._wait_flag(self._start, Event.START),
            State.Home: lambda: self._then(cell.move_to(self._home), Event.HOMED),
            State.WaitMaterial: self._wait_material,
            State.LowerZ: lambda: self._then(cell.move_to(self._cyc().pick), Event.AT_PICK),
            State.CloseGripper: lambda: self._then(cell.set_gripper(True), Event.CLOSED),
            State.Lift: lambda: self._then(cell.move_to(self._cyc().lift), Event.LIFTED),
            State.Move: lambda: self._then(cell.move_to(self._cyc().above_place),
                                           Event.ABOVE_PLACE),
            State.Lower: lambda: self._then(cell.move_to(self._cyc().place), Event.AT_PLACE),
            State.OpenGripper: self._open_gripper,
            State.Return: self._return,
            State.Fault: lambda: self._wait_flag(self._reset, Event.RESET),
        }
        return actions[state]()

    def _cyc(self) -> CycleTargets:
        assert self._current is not None, "motion states run with a current cycle"
        return self._current

    @staticmethod
    async def _then(call: Awaitable[None], event: Event) -> Event:
        await call
        return event

    @staticmethod
    async def _wait_flag(flag: asyncio.Event, event: Event) -> Event:
        await flag.wait()
        return event

    async def _wait_material(self) -> Event:
        if self._cycle_stop:
            return Event.CYCLE_STOP
        if self._current is None:
            self._current = next(self._cycles, None)
            if self._current is None:
                return Event.DONE
        await self._cell.wait_material()
        return Event.MATERIAL

    async def _open_gripper(self) -> Event:
        await self._cell.set_gripper(False)
        # The box is on the stack now: a later fault must not make us place it again.
        self.boxes_done += 1
        self._placed, self._current = self._current, None
        return Event.OPENED

    async def _return(self) -> Event:
        cyc = self._placed
        assert cyc is not None, "Return follows OpenGripper"
        await self._cell.move_to(cyc.retreat)
        await self._cell.move_to(cyc.back)
        return Event.RETURNED

    def _take(self, event: Event, detail: str) -> None:
        nxt = TRANSITIONS[(self._state, event)]
        self.log.append(LogEntry(self._clock(), self._state, event, detail, nxt))
        self._state = nxt
        # Clear operator flags on entry, so a start or reset given before a fault can never
        # replay later and set the machine moving without a fresh command.
        if nxt in (State.Idle, State.Fault):
            self._start.clear()
            self._reset.clear()

    def _fault_from(self, exc: BaseException, where: str) -> Fault:
        if isinstance(exc, BusError):
            return Fault(FaultCause.LINK_ERROR, f"{where}: {exc}")
        return Fault(FaultCause.ACTION_ERROR, f"{where}: {exc!r}")

    async def _fault(self, fault: Fault) -> None:
        self._take(Event.FAULT, str(fault))
        self.last_fault = fault
        mode = self._modes[fault.cause]
        try:
            await self._cell.stop_motion(mode)
            detail = f"motion stopped: {mode.name}"
        except Exception as exc:  # the stop itself failed: say so, the fabric watchdog remains
            detail = f"stop_motion({mode.name}) failed: {exc!r}"
        self.log.append(LogEntry(self._clock(), State.Fault, Event.FAULT, detail, State.Fault))
