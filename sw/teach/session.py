"""Teach mode: jog the axes, read their positions, record them as the points of a program.

The session talks to the motion system only through :class:`JogAxes` (the integrator binds it to
the fabric's ramp generator and position counters) and writes through
:class:`~sw.teach.store.TeachStore`, so every recorded or edited point is a committed revision
when the call returns.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from sw.teach.store import POINT_KINDS, Program, StoredPoint, TeachError, TeachPoint, TeachStore

__all__ = ["JogAxes", "TeachSession"]


@runtime_checkable
class JogAxes(Protocol):
    """What teach mode needs from the motion system.

    ``jog`` starts (or changes) a constant-velocity jog of one axis [steps/s, signed] through
    the fabric's ramp generator; ``stop`` ramps that axis to rest and returns once it is at
    rest; ``position_steps`` reads every axis' position counter [steps].
    """

    async def jog(self, axis: int, velocity_steps_s: float) -> None: ...

    async def stop(self, axis: int) -> None: ...

    async def position_steps(self) -> list[int]: ...


class TeachSession:
    """Jog and record into one stored program.

    Parameters
    ----------
    store : TeachStore
    program : str
        Name of an existing program (create it with :meth:`TeachStore.create_program`).
    axes : JogAxes
    max_jog_steps_s : float or sequence of float
        Largest jog speed magnitude per axis [steps/s] (one number for all axes).

    Recording refuses while an axis is jogging: a point taken on the move is not where the
    axis will stop.
    """

    def __init__(self, store: TeachStore, program: str, axes: JogAxes,
                 max_jog_steps_s: float | Sequence[float]) -> None:
        self._store = store
        self._name = program
        self._axes = axes
        prog = store.load(program)
        n = len(prog.axis_names)
        limits = ([max_jog_steps_s] * n if isinstance(max_jog_steps_s, (int, float))
                  else list(max_jog_steps_s))
        if len(limits) != n or not all(
                type(v) in (int, float) and math.isfinite(v) and v > 0 for v in limits):
            raise TeachError(f"Max jog speed must be a positive finite number or {n} of them "
                             f"[steps/s], not {max_jog_steps_s!r}")
        self._max = tuple(float(v) for v in limits)
        self._jogging: set[int] = set()

    @property
    def program(self) -> Program:
        """The program's current revision (read and verified from the store)."""
        return self._store.load(self._name)

    @property
    def jogging(self) -> frozenset[int]:
        """Axes currently jogging (started and not stopped through this session)."""
        return frozenset(self._jogging)

    def _check_axis(self, axis: object) -> int:
        n = len(self._max)
        if type(axis) is not int or not 0 <= axis < n:
            raise TeachError(f"Axis must be an integer in 0..{n - 1}, not {axis!r}")
        return axis

    async def jog(self, axis: int, velocity_steps_s: float) -> None:
        """Jog ``axis`` at ``velocity_steps_s`` [steps/s]; nonzero, within the axis' limit."""
        self._check_axis(axis)
        vmax = self._max[axis]
        if (type(velocity_steps_s) not in (int, float) or not math.isfinite(velocity_steps_s)
                or velocity_steps_s == 0 or abs(velocity_steps_s) > vmax):
            raise TeachError(f"Jog velocity of axis {axis} must be a nonzero number in "
                             f"-{vmax}..{vmax} steps/s (use stop() to stop), "
                             f"not {velocity_steps_s!r}")
        self._jogging.add(axis)
        await self._axes.jog(axis, float(velocity_steps_s))

    async def stop(self, axis: int) -> None:
        """Ramp ``axis`` to rest."""
        self._check_axis(axis)
        await self._axes.stop(axis)
        self._jogging.discard(axis)

    async def stop_all(self) -> None:
        """Ramp every axis to rest (each one, jogging or not: the cheap, safe choice)."""
        for axis in range(len(self._max)):
            await self.stop(axis)

    async def position_steps(self) -> tuple[int, ...]:
        """Every axis' position [steps], validated (integers, one per program axis)."""
        pos = await self._axes.position_steps()
        n = len(self._max)
        if len(pos) != n or not all(type(p) is int for p in pos):
            raise TeachError(f"Position readout must be {n} integers [steps], not {pos!r}")
        return tuple(pos)

    async def _here(self, kind: str, label: str) -> TeachPoint:
        if self._jogging:
            raise TeachError(f"Cannot record while axes {sorted(self._jogging)} are jogging; "
                             f"stop them first")
        if kind not in POINT_KINDS:
            raise TeachError(f"Point kind must be one of {POINT_KINDS}, not {kind!r}")
        steps = await self.position_steps()
        return TeachPoint.from_steps(steps, self._store.load(self._name).steps_per_unit,
                                     kind, label)

    async def record(self, kind: str = "stop", label: str = "") -> StoredPoint:
        """Append the current position as the next point; returns it once committed."""
        point = await self._here(kind, label)
        prog = self._store.append_point(self._name, point, note=f"record {label or kind}")
        return prog.points[-1]

    async def insert_here(self, index: int, kind: str = "stop", label: str = "") -> StoredPoint:
        """Insert the current position before point ``index``."""
        point = await self._here(kind, label)
        prog = self._store.insert_point(self._name, index, point, note=f"insert at {index}")
        return prog.points[index]

    async def reteach(self, index: int) -> StoredPoint:
        """Replace point ``index``'s position by the current one, keeping its kind and label."""
        old = self._point(index)
        point = await self._here(old.kind, old.label)
        prog = self._store.replace_point(self._name, index, point, note=f"re-teach {index}")
        return prog.points[index]

    def edit(self, index: int, *, kind: str | None = None, label: str | None = None,
             steps: Sequence[int] | None = None) -> StoredPoint:
        """Change point ``index``'s kind, label or position [steps] (units follow steps)."""
        old = self._point(index)
        spu = self._store.load(self._name).steps_per_unit
        point = TeachPoint.from_steps(list(old.steps) if steps is None else list(steps), spu,
                                      old.kind if kind is None else kind,
                                      old.label if label is None else label)
        prog = self._store.replace_point(self._name, index, point, note=f"edit {index}")
        return prog.points[index]

    def move(self, from_index: int, to_index: int) -> Program:
        """Reorder: point ``from_index`` ends up at ``to_index``."""
        return self._store.move_point(self._name, from_index, to_index,
                                      note=f"move {from_index} to {to_index}")

    def delete(self, index: int) -> Program:
        """Remove point ``index``."""
        return self._store.delete_point(self._name, index, note=f"delete {index}")

    def _point(self, index: object) -> StoredPoint:
        points = self._store.load(self._name).points
        if type(index) is not int or not 0 <= index < len(points):
            allowed = f"0..{len(points) - 1}" if points else "none (the program is empty)"
            raise TeachError(f"Point index must be an integer in {allowed}, not {index!r}")
        return points[index]
