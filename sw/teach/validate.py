"""Teach data model: the taught point, the records read back from the store, their checks.

What a valid teach point, program name and axis list are (:class:`TeachPoint`,
:func:`check_name`, :func:`check_axes`, :func:`check_point_for_axes`), the values a read
returns (:class:`StoredPoint`, :class:`Program`, :class:`ProgramInfo`, :class:`RevisionInfo`),
the errors (:class:`TeachError` for bad input, :class:`TeachCorruption` for a stored row that
fails its check) and the row checksums (:func:`point_checksum`). Pure Python, no I/O: both the
SQLite store (:mod:`sw.teach.store`) and the JSON exchange (:mod:`sw.teach.exchange`) build on it.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "POINT_KINDS",
    "Program",
    "ProgramInfo",
    "RevisionInfo",
    "StoredPoint",
    "TeachCorruption",
    "TeachError",
    "TeachPoint",
    "check_axes",
    "check_index",
    "check_name",
    "check_note",
    "check_point_for_axes",
    "point_checksum",
    "program_checksum",
    "revision_checksum",
]

POINT_KINDS = ("stop", "via")
"""``stop``: the axes come to rest at the point; ``via``: the path passes through it moving."""

_MAX_AXES = 16
_MAX_STEPS = 2**31 - 1  # position counters are 32-bit signed in the fabric


class TeachError(ValueError):
    """Invalid teach input, unknown program or revision; nothing was written."""


@dataclass(frozen=True)
class TeachPoint:
    """One taught point, all axes.

    Attributes
    ----------
    steps : tuple[int, ...]
        Position of every axis [motor steps], within the 32-bit signed counter range.
    units : tuple[float, ...]
        The same position in job units (mm, degrees), finite; must round to ``steps``.
    kind : str
        ``"stop"`` (come to rest here) or ``"via"`` (pass through moving).
    label : str
        Optional name for the point (e.g. ``"pick"``), at most 100 characters.
    """

    steps: tuple[int, ...]
    units: tuple[float, ...]
    kind: str = "stop"
    label: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.steps, (list, tuple)) or not all(
                type(s) is int and -_MAX_STEPS - 1 <= s <= _MAX_STEPS for s in self.steps):
            raise TeachError(f"Point steps must be a sequence of integers in "
                             f"{-_MAX_STEPS - 1}..{_MAX_STEPS}, not {self.steps!r}")
        if not isinstance(self.units, (list, tuple)) or not all(
                type(u) in (int, float) and math.isfinite(u) for u in self.units):
            raise TeachError(f"Point units must be a sequence of finite numbers, "
                             f"not {self.units!r}")
        if len(self.steps) != len(self.units) or not 1 <= len(self.steps) <= _MAX_AXES:
            raise TeachError(f"Point steps and units must have the same length in "
                             f"1..{_MAX_AXES}, not {len(self.steps)} and {len(self.units)}")
        if self.kind not in POINT_KINDS:
            raise TeachError(f"Point kind must be one of {POINT_KINDS}, not {self.kind!r}")
        if not isinstance(self.label, str) or len(self.label) > 100:
            raise TeachError(f"Point label must be a string of at most 100 characters, "
                             f"not {self.label!r}")
        object.__setattr__(self, "steps", tuple(self.steps))
        object.__setattr__(self, "units", tuple(float(u) for u in self.units))

    @classmethod
    def from_steps(cls, steps: Sequence[int], steps_per_unit: Sequence[float],
                   kind: str = "stop", label: str = "") -> TeachPoint:
        """A point from counter readings [steps]; units = steps / steps_per_unit."""
        _, spu = check_axes([f"a{i}" for i in range(len(steps_per_unit))], steps_per_unit)
        if len(steps) != len(spu):
            raise TeachError(f"Point steps must have {len(spu)} axes, not {len(steps)}")
        return cls(tuple(steps), tuple(s / k for s, k in zip(steps, spu, strict=True)), kind,
                   label)

    @classmethod
    def from_units(cls, units: Sequence[float], steps_per_unit: Sequence[float],
                   kind: str = "stop", label: str = "") -> TeachPoint:
        """A point from job units; steps = round(units * steps_per_unit), ties to even."""
        _, spu = check_axes([f"a{i}" for i in range(len(steps_per_unit))], steps_per_unit)
        if len(units) != len(spu):
            raise TeachError(f"Point units must have {len(spu)} axes, not {len(units)}")
        for u in units:
            if type(u) not in (int, float) or not math.isfinite(u):
                raise TeachError(f"Point units must be finite numbers, not {u!r}")
        return cls(tuple(round(u * k) for u, k in zip(units, spu, strict=True)), tuple(units),
                   kind, label)


def check_name(name: object) -> str:
    """Validate a program name: 1..100 printable characters without surrounding spaces."""
    if (not isinstance(name, str) or not 1 <= len(name) <= 100 or name != name.strip()
            or not name.isprintable()):
        raise TeachError(f"Program name must be 1..100 printable characters without leading "
                         f"or trailing spaces, not {name!r}")
    return name


def check_axes(axis_names: object, steps_per_unit: object
               ) -> tuple[tuple[str, ...], tuple[float, ...]]:
    """Validate axis names (unique identifiers) and positive finite steps per unit."""
    if (not isinstance(axis_names, (list, tuple)) or not 1 <= len(axis_names) <= _MAX_AXES
            or not all(isinstance(a, str) and a.isidentifier() for a in axis_names)
            or len(set(axis_names)) != len(axis_names)):
        raise TeachError(f"Axis names must be 1..{_MAX_AXES} unique identifiers, "
                         f"not {axis_names!r}")
    if (not isinstance(steps_per_unit, (list, tuple)) or len(steps_per_unit) != len(axis_names)
            or not all(type(k) in (int, float) and math.isfinite(k) and k > 0
                       for k in steps_per_unit)):
        raise TeachError(f"Steps per unit must be {len(axis_names)} positive finite numbers "
                         f"(one per axis), not {steps_per_unit!r}")
    return tuple(axis_names), tuple(float(k) for k in steps_per_unit)


def check_point_for_axes(point: object, steps_per_unit: Sequence[float], field: str
                         ) -> TeachPoint:
    """Validate a point against a program: a TeachPoint, right axis count, units match steps."""
    if not isinstance(point, TeachPoint):
        raise TeachError(f"{field} must be a TeachPoint, not {point!r}")
    n = len(steps_per_unit)
    if len(point.steps) != n:
        raise TeachError(f"{field} must have {n} axes like its program, not "
                         f"{len(point.steps)} (steps {point.steps!r})")
    for a, (s, u, k) in enumerate(zip(point.steps, point.units, steps_per_unit, strict=True)):
        # Half a step plus rounding slack: units are derived from steps or steps rounded from
        # units, and either way they must describe the same position.
        if abs(u * k - s) > 0.5 + 1e-9 * max(1.0, abs(s)):
            raise TeachError(f"{field} axis {a}: units {u!r} is {u * k!r} steps at {k} "
                             f"steps/unit, which does not round to steps {s!r}")
    return point


def _digest(*fields: object) -> str:
    # allow_nan=False: validated data never holds NaN, and the encoding must be canonical JSON.
    text = json.dumps(list(fields), separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def point_checksum(program_id: int, revision: int, index: int, kind: str, label: str,
                   steps: Sequence[int], units: Sequence[float]) -> str:
    """SHA-256 (hex) of the canonical encoding of one point row.

    The encoding is the compact JSON array ``["point", program_id, revision, index, kind, label,
    steps, units]`` (floats in Python's shortest round-trip form), so a row moved to another
    program, revision or index fails its check as surely as a changed value.
    """
    return _digest("point", program_id, revision, index, kind, label, list(steps),
                   [float(u) for u in units])


def program_checksum(program_id: int, name: str, axes_json: str, created_s: float) -> str:
    """SHA-256 (hex) of a program row: ``["program", program_id, name, axes_json, created_s]``."""
    return _digest("program", program_id, name, axes_json, created_s)


def revision_checksum(program_id: int, revision: int, created_s: float, note: str,
                       n_points: int) -> str:
    """SHA-256 (hex) of a revision row: ``["revision", program_id, revision, created_s, note,
    n_points]``."""
    return _digest("revision", program_id, revision, created_s, note, n_points)


@dataclass(frozen=True)
class StoredPoint(TeachPoint):
    """A point as read back: the taught values plus where they live.

    Attributes
    ----------
    point_id : int
        Row id, unique in the database (each revision has its own rows).
    index : int
        Position in the program, 0-based.
    """

    point_id: int = 0
    index: int = 0


@dataclass(frozen=True)
class Program:
    """One revision of a program, verified on read.

    Attributes
    ----------
    program_id, name : int, str
    revision : int
        1-based; the highest is the current one.
    axis_names : tuple[str, ...]
    steps_per_unit : tuple[float, ...]
        Motor steps per job unit, per axis [steps / unit].
    created_s, revised_s : float
        Program creation and this revision's commit time [s since the Unix epoch].
    note : str
        What this revision changed.
    points : tuple[StoredPoint, ...]
    """

    program_id: int
    name: str
    revision: int
    axis_names: tuple[str, ...]
    steps_per_unit: tuple[float, ...]
    created_s: float
    revised_s: float
    note: str
    points: tuple[StoredPoint, ...]

    def teach_points(self) -> list[TeachPoint]:
        """The points without their storage identity, for building the next revision."""
        return [TeachPoint(p.steps, p.units, p.kind, p.label) for p in self.points]


@dataclass(frozen=True)
class ProgramInfo:
    """Summary of a stored program: name, id, current revision and its point count."""

    program_id: int
    name: str
    revision: int
    n_points: int
    created_s: float


@dataclass(frozen=True)
class RevisionInfo:
    """One entry of a program's history: revision number, commit time [s], note, point count."""

    revision: int
    created_s: float
    note: str
    n_points: int


class TeachCorruption(TeachError):
    """A stored row failed its checksum or structure check (edited or corrupted database)."""


def check_index(index: object, n: int, what: str) -> None:
    """Validate a point index into a list of ``n``; ``what`` names it in the error."""
    if type(index) is not int or not 0 <= index < n:
        allowed = f"0..{n - 1}" if n else "none (the program is empty)"
        raise TeachError(f"{what} must be an integer in {allowed}, not {index!r}")


def check_note(note: object) -> None:
    """Validate a revision note: a string of at most 1000 characters."""
    if not isinstance(note, str) or len(note) > 1000:
        raise TeachError(f"Note must be a string of at most 1000 characters, not {note!r}")
