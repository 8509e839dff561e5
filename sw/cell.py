"""The cell bound to the real driver: teach-mode jogging and the supervisor's cell I/O.

:class:`DriverJogAxes` implements :class:`sw.teach.session.JogAxes` and :class:`DriverCell`
implements :class:`sw.supervisor.CellIO`, both over :class:`sw.driver.MotionDriver`, so teach
mode and the work cycle run unchanged against the golden model, the RTL under cocotb or real
fabric. Every wait polls registers with ``bus.sleep`` (host time; simulated time on a simulated
fabric): the host never needs to wake every clock. :class:`sw.cell_moves.PointMovePlanner` is a
ready-made ``move_planner`` (named points → a rest-to-rest planned, tick-aligned, quantised
move); it stays importable from here.

Register use
------------
- material: ``INPUTS.material`` (level) and ``MATERIAL_EVENT.event`` (sticky rise, W1C).
- gripper: ``OUTPUTS.gripper`` (the map has no gripper feedback input, so a settle time stands
  in for "the gripper reports closed").
- faults: ``FAULT`` (sticky, W1C), ``FAULT_CAUSE`` and per-axis ``AXISn_AXIS_STATUS`` inhibits
  (which switch tripped), mapped to :class:`sw.supervisor.FaultCause` by :func:`map_faults`.
- stop: ``CTRL.abort`` (immediate, FIFO flush) or ``CTRL.stop`` (controlled, STOP_DECEL).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass

from sw.driver import DriverError, MotionDriver
from sw.supervisor import Fault, FaultCause, StopMode

__all__ = [
    "CellError",
    "DriverCell",
    "DriverJogAxes",
    "MovePlanner",
    "PlannedMove",
    "map_faults",
]

# FAULT bit index + 1 is FAULT_CAUSE.source (docs/regmap.md).
_SOURCE = {"estop": 1, "limit": 2, "alarm": 3, "watchdog": 4, "wiring": 5, "underrun": 6,
           "overflow": 7, "bad_value": 8, "timing_wait": 9}
_ORDER = ("estop", "wiring", "alarm", "limit", "watchdog", "underrun", "overflow", "bad_value",
          "timing_wait")  # report order: the fabric's cause priority, then the spare bits


class CellError(RuntimeError):
    """A cell action that could not complete (the supervisor logs it as ACTION_ERROR)."""


@dataclass(frozen=True)
class PlannedMove:
    """One planned move, ready to stream.

    Attributes
    ----------
    words : sequence of int
        Packed segment records (:func:`sw.segments.pack`); empty when already at the target.
    record_words : int
        Words per record (:func:`sw.formats.record_words`).
    target_steps : tuple of int
        Where every axis' position counter must read after the move [steps].
    duration_s : float
        Planned motion time [s].
    """

    words: Sequence[int]
    record_words: int
    target_steps: tuple[int, ...]
    duration_s: float


MovePlanner = Callable[[str, tuple[int, ...]], "PlannedMove | Awaitable[PlannedMove]"]
"""``planner(point_name, start_steps) -> PlannedMove`` (plain or async)."""


def _positive(name: str, v: object, zero_ok: bool = False) -> float:
    if (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0
            or (v == 0 and not zero_ok)):
        what = "a non-negative" if zero_ok else "a positive"
        raise CellError(f"{name} must be {what} finite number, not {v!r}")
    return float(v)


def _per_axis(name: str, v: float | Sequence[float], n: int, zero_ok: bool) -> tuple[float, ...]:
    vals = [v] * n if isinstance(v, (int, float)) else list(v)
    if len(vals) != n:
        raise CellError(f"{name} must be one number or {n} of them, not {v!r}")
    return tuple(_positive(f"{name}[{i}]", x, zero_ok) for i, x in enumerate(vals))


class DriverJogAxes:
    """:class:`~sw.teach.session.JogAxes` over the fabric's ramp generator.

    Parameters
    ----------
    driver : MotionDriver
        Connected (``connect()`` done) and configured.
    accel_steps_s2 : float or sequence of float
        Jog acceleration per axis [steps/s²], positive.
    jerk_steps_s3 : float or sequence of float
        Jog jerk per axis [steps/s³]; 0 = trapezoid.
    poll_s : float
        Status poll period while waiting for rest [s].
    stop_timeout_s : float
        Longest wait for an axis to come to rest after ``stop`` [s].
    """

    def __init__(self, driver: MotionDriver, accel_steps_s2: float | Sequence[float],
                 jerk_steps_s3: float | Sequence[float] = 0.0, poll_s: float = 0.01,
                 stop_timeout_s: float = 30.0) -> None:
        n = driver.regmap.axes
        self._driver = driver
        self._accel = _per_axis("Jog acceleration [steps/s^2]", accel_steps_s2, n, False)
        self._jerk = _per_axis("Jog jerk [steps/s^3]", jerk_steps_s3, n, True)
        self._poll = _positive("Poll period [s]", poll_s)
        self._timeout = _positive("Stop timeout [s]", stop_timeout_s)

    async def jog(self, axis: int, velocity_steps_s: float) -> None:
        """Ramp ``axis`` toward ``velocity_steps_s`` [steps/s] at the axis' jog accel/jerk."""
        await self._driver.jog(axis, velocity_steps_s, self._accel[axis], self._jerk[axis])

    async def stop(self, axis: int) -> None:
        """Ramp ``axis`` to rest; returns once its status no longer reads ``moving``."""
        await self._driver.jog_stop(axis)
        waited = 0.0
        while (await self._driver.read(f"AXIS{axis}_AXIS_STATUS"))["moving"]:
            if waited >= self._timeout:
                raise DriverError(f"axis {axis} still moving {self._timeout:g} s after jog_stop")
            await self._driver.bus.sleep(self._poll)
            waited += self._poll

    async def position_steps(self) -> list[int]:
        """Every axis' emitted position counter [steps]."""
        return await self._driver.positions()


def map_faults(names: set[str], cause: Mapping[str, int],
               axis_status: Mapping[int, Mapping[str, int]], z_axis: int = 2,
               ignored: Sequence[str] = ("timing_wait",)) -> list[Fault]:
    """Fabric fault bits → supervisor faults, most severe first.

    Parameters
    ----------
    names : set of str
        Set bits of ``FAULT``.
    cause : mapping
        Fields of ``FAULT_CAUSE`` (``source``, ``axis``, ``side``): the first fault.
    axis_status : mapping axis -> fields of ``AXISn_AXIS_STATUS``
        Latched limit trips show as ``inhibit_neg`` (min switch) / ``inhibit_pos`` (max); read
        only when ``limit`` is set (may be empty otherwise).
    z_axis : int
        The vertical axis: its limits are the supervisor's z-limit causes. Limits of other axes
        (the supervisor has no cause for them) are ACTION_ERROR with the axis named.
    ignored : sequence of str
        Bits that are not faults of the cycle (``timing_wait`` is informational: flag only in
        the fabric's reset ``FAULT_STOP_ENABLE``).
    """
    cause_of = next((n for n, s in _SOURCE.items() if s == cause.get("source")), None)
    out: list[Fault] = []
    for name in _ORDER:
        if name not in names or name in ignored:
            continue
        if name == "estop":
            out.append(Fault(FaultCause.ESTOP, "E-stop input"))
        elif name == "limit":
            trips = [(a, side) for a, st in sorted(axis_status.items())
                     for side, key in ((0, "inhibit_neg"), (1, "inhibit_pos")) if st.get(key)]
            if not trips and cause_of == "limit":
                trips = [(cause["axis"], cause["side"])]
            for a, side in trips or [(None, None)]:
                out.append(_limit_fault(a, side, z_axis))
        elif name == "alarm":
            axis = cause["axis"] if cause_of == "alarm" else None
            out.append(Fault(FaultCause.SERVO_ALARM, "servo alarm input", axis))
        elif name == "watchdog":
            out.append(Fault(FaultCause.WATCHDOG, "no WDT_KICK within WDT_PERIOD"))
        elif name == "underrun":
            out.append(Fault(FaultCause.UNDERRUN, "segment FIFO ran dry while moving"))
        elif name == "wiring":
            axis = cause["axis"] if cause_of == "wiring" else None
            out.append(Fault(FaultCause.ACTION_ERROR, "limit wiring: both switches of one axis "
                                                      "active", axis))
        else:
            out.append(Fault(FaultCause.ACTION_ERROR, f"fabric fault {name}"))
    return out


def _limit_fault(axis: int | None, side: int | None, z_axis: int) -> Fault:
    side_name = {0: "min", 1: "max"}.get(side, "unknown side")  # type: ignore[arg-type]
    if axis == z_axis and side in (0, 1):
        cause = FaultCause.Z_LIMIT_LOW if side == 0 else FaultCause.Z_LIMIT_HIGH
        return Fault(cause, f"{side_name} limit switch", axis)
    where = "axis unknown" if axis is None else f"axis {axis}"
    return Fault(FaultCause.ACTION_ERROR, f"{side_name} limit switch tripped ({where})", axis)


class DriverCell:
    """:class:`~sw.supervisor.CellIO` over :class:`~sw.driver.MotionDriver`.

    Parameters
    ----------
    driver : MotionDriver
        Connected and configured (axes, enables, inputs) by the integrator.
    move_planner : MovePlanner
        ``planner(point_name, start_steps)`` → :class:`PlannedMove` (or an awaitable of one);
        e.g. a :class:`PointMovePlanner`.
    poll_s : float
        Poll period of every wait [s] (material, faults, end of motion).
    gripper_settle_s : float
        Time the gripper takes to close or open after ``OUTPUTS`` changes [s] (no feedback
        input exists); 0.2 s by default, a placeholder for the real gripper's figure.
    z_axis : int
        The vertical axis (for the z-limit fault causes).
    kick : bool
        Pet the watchdog on every fault poll: the fault watch runs in every state but Fault,
        so the heartbeat stops exactly when the supervisor stops watching.
    move_margin_s : float
        A move may take its planned time x 1.5 plus this before it is an error [s].

    Notes
    -----
    ``wait_material`` returns when the sensor's sticky event is set *or* its level is high
    (an item still waiting after a fault and restart has no new rising edge), and clears the
    event. ``faults`` is the acknowledgement: it pets the watchdog, writes 1 to every ``FAULT``
    bit and returns what stays set (sources still active); the supervisor calls it only from
    its reset. :meth:`latched_faults` reads without clearing.
    """

    def __init__(self, driver: MotionDriver, move_planner: MovePlanner, *, poll_s: float = 0.01,
                 gripper_settle_s: float = 0.2, z_axis: int = 2, kick: bool = True,
                 move_margin_s: float = 1.0,
                 ignored_faults: Sequence[str] = ("timing_wait",)) -> None:
        n = driver.regmap.axes
        if type(z_axis) is not int or not 0 <= z_axis < n:
            raise CellError(f"z axis must be an integer in 0..{n - 1}, not {z_axis!r}")
        unknown = [f for f in ignored_faults if f not in _SOURCE]
        if unknown:
            raise CellError(f"Ignored faults must be among {', '.join(_SOURCE)}, not {unknown!r}")
        self._driver = driver
        self._plan = move_planner
        self._poll = _positive("Poll period [s]", poll_s)
        self._settle = _positive("Gripper settle time [s]", gripper_settle_s, zero_ok=True)
        self._margin = _positive("Move margin [s]", move_margin_s, zero_ok=True)
        self._z = z_axis
        self._kick = kick
        self._ignored = tuple(ignored_faults)
        self.moves: list[tuple[str, PlannedMove]] = []
        """Every move streamed: (point name, the planned move), in order."""

    @property
    def _bus_sleep(self) -> Callable[[float], Awaitable[None]]:
        return self._driver.bus.sleep

    async def wait_material(self) -> None:
        """Return once an item is at the pick station (event or level), clearing the event."""
        d = self._driver
        while True:
            event = (await d.read("MATERIAL_EVENT"))["event"]
            if event or (await d.read("INPUTS"))["material"]:
                if event:
                    await d.write("MATERIAL_EVENT", event=1)
                return
            await self._bus_sleep(self._poll)

    async def move_to(self, point_name: str) -> None:
        """Plan from the current position, stream, wait for rest, check every axis' counter."""
        d = self._driver
        # A move cancelled by a fault may have left half a record: flush (harmless at rest).
        await d.abort()
        start = tuple(await d.positions())
        move = self._plan(point_name, start)
        if inspect.isawaitable(move):
            move = await move
        if not isinstance(move, PlannedMove):
            raise CellError(f"Move planner must return a PlannedMove, not {move!r}")
        self.moves.append((point_name, move))
        if move.words:
            try:
                await d.play(move.words, move.record_words, poll_s=self._poll, kick=self._kick)
                await d.wait_idle(1.5 * move.duration_s + self._margin, self._poll, self._kick)
            except DriverError:
                if await self._active(await d.faults()):
                    await self._defer_to_fault_watch()
                raise
        if await self._active(await d.faults()):
            await self._defer_to_fault_watch()
        end = tuple(await d.positions())
        if end != tuple(move.target_steps):
            raise CellError(f"Move to {point_name!r} ended at {list(end)} steps, planned "
                            f"{list(move.target_steps)}")

    async def _defer_to_fault_watch(self) -> None:
        # The supervisor's wait_fault reports the real cause within one poll and cancels us;
        # raising first would log ACTION_ERROR instead. Give up after a few polls if nobody is
        # watching (a direct caller).
        for _ in range(5):
            await self._bus_sleep(self._poll)
        faults = await self._active(await self._driver.faults())
        raise CellError(f"Fabric fault during the move: {', '.join(map(str, faults))}")

    async def set_gripper(self, closed: bool) -> None:
        """Drive ``OUTPUTS.gripper``, check it reads back, wait the settle time."""
        if not isinstance(closed, bool):
            raise CellError(f"Gripper state must be a bool, not {closed!r}")
        await self._driver.set_gripper(closed)
        got = (await self._driver.read("OUTPUTS"))["gripper"]
        if got != int(closed):
            raise CellError(f"OUTPUTS.gripper reads {got} after writing {int(closed)}")
        if self._settle:
            await self._bus_sleep(self._settle)

    async def _active(self, names: set[str]) -> list[Fault]:
        names = {n for n in names if n not in self._ignored}
        if not names:
            return []
        cause = await self._driver.fault_cause()
        status: dict[int, dict[str, int]] = {}
        if "limit" in names:
            for a in range(self._driver.regmap.axes):
                status[a] = await self._driver.read(f"AXIS{a}_AXIS_STATUS")
        return map_faults(names, cause, status, self._z, self._ignored)

    async def wait_fault(self) -> Fault:
        """Poll ``FAULT`` (petting the watchdog) until a bit is set; the most severe fault."""
        while True:
            if self._kick:
                await self._driver.kick()
            faults = await self._active(await self._driver.faults())
            if faults:
                return faults[0]
            await self._bus_sleep(self._poll)

    async def latched_faults(self) -> list[Fault]:
        """The set ``FAULT`` bits as faults, without clearing anything."""
        return await self._active(await self._driver.faults())

    async def faults(self) -> list[Fault]:
        """Acknowledge: kick, clear every ``FAULT`` bit (W1C), return the faults still set."""
        if self._kick:
            await self._driver.kick()
        return await self._active(await self._driver.clear_faults())

    async def stop_motion(self, mode: StopMode) -> None:
        """IMMEDIATE: ``CTRL.abort``. RAMP: ``CTRL.stop``, wait for rest, then flush."""
        d = self._driver
        if mode is StopMode.IMMEDIATE:
            await d.abort()
            return
        await d.stop()
        await d.wait_idle(60.0, self._poll, self._kick)
        await d.abort()  # at rest: drops a half-written record left by a cancelled stream


def __getattr__(name: str) -> object:
    # PointMovePlanner moved to sw.cell_moves, which imports CellError and PlannedMove from here:
    # resolving it on first use (PEP 562) keeps ``from sw.cell import PointMovePlanner`` working
    # without an import cycle.
    if name == "PointMovePlanner":
        from sw.cell_moves import PointMovePlanner

        return PointMovePlanner
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
