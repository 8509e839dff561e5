"""Durable teach storage: named programs of taught points in SQLite, every revision kept.

Durability contract
-------------------
The database runs in WAL mode with ``synchronous=FULL`` and foreign keys on. Every change is
one ``BEGIN IMMEDIATE`` ... ``COMMIT`` transaction, and a call returns (the point is
*acknowledged*) only after that commit, so a crash (power loss, ``kill -9``) at any moment
leaves either the whole change or none of it. Editing a program never rewrites a stored row: it
writes a new revision holding the program's complete point list (copy on write), so every
earlier revision stays readable. A program of n points edited n times holds O(n^2) rows, which
is fine for teach programs (tens to a few hundred points).

Integrity
---------
Each program, revision and point row carries a SHA-256 over a canonical JSON encoding of its
identity and values (for a point: program id, revision, index, kind, label, steps, units; see
:func:`point_checksum`). Every read verifies them, and a revision's declared point count and
contiguous indices, so an edited, corrupted or missing row raises :class:`TeachCorruption`
naming the program, revision and point.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sqlite3
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = [
    "DB_SCHEMA_VERSION",
    "EXPORT_SCHEMA_VERSION",
    "POINT_KINDS",
    "Program",
    "ProgramInfo",
    "RevisionInfo",
    "StoredPoint",
    "TeachCorruption",
    "TeachError",
    "TeachPoint",
    "TeachStore",
    "point_checksum",
]

DB_SCHEMA_VERSION = 1
"""Layout version of the SQLite tables, kept in table ``meta``."""

EXPORT_SCHEMA_VERSION = 1
"""Version of the JSON export document (field ``schema_version``)."""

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

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) STRICT;
CREATE TABLE IF NOT EXISTS program (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    axes TEXT NOT NULL,
    created_s REAL NOT NULL,
    checksum TEXT NOT NULL
) STRICT;
CREATE TABLE IF NOT EXISTS revision (
    program_id INTEGER NOT NULL REFERENCES program(id),
    revision INTEGER NOT NULL CHECK (revision >= 1),
    created_s REAL NOT NULL,
    note TEXT NOT NULL,
    n_points INTEGER NOT NULL CHECK (n_points >= 0),
    checksum TEXT NOT NULL,
    PRIMARY KEY (program_id, revision)
) STRICT;
CREATE TABLE IF NOT EXISTS point (
    id INTEGER PRIMARY KEY,
    program_id INTEGER NOT NULL,
    revision INTEGER NOT NULL,
    idx INTEGER NOT NULL CHECK (idx >= 0),
    kind TEXT NOT NULL CHECK (kind IN ('stop', 'via')),
    label TEXT NOT NULL,
    steps TEXT NOT NULL,
    units TEXT NOT NULL,
    checksum TEXT NOT NULL,
    UNIQUE (program_id, revision, idx),
    FOREIGN KEY (program_id, revision) REFERENCES revision(program_id, revision)
) STRICT;
"""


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


def _program_checksum(program_id: int, name: str, axes_json: str, created_s: float) -> str:
    return _digest("program", program_id, name, axes_json, created_s)


def _revision_checksum(program_id: int, revision: int, created_s: float, note: str,
                       n_points: int) -> str:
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


class TeachStore:
    """Teach programs in one SQLite file.

    Parameters
    ----------
    path : str or os.PathLike
        Database file; created with the current schema when missing.
    clock : callable, optional
        Returns the time [s since the Unix epoch] stamped on programs and revisions.

    All methods are synchronous; each write is one transaction that has committed when the call
    returns. Invalid input raises :class:`TeachError` before anything is written.
    """

    def __init__(self, path: str | os.PathLike[str], clock: Callable[[], float] = time.time
                 ) -> None:
        self._clock = clock
        self._path = os.fspath(path)
        # isolation_level=None: we issue BEGIN/COMMIT ourselves, so the commit point is explicit.
        self._db = sqlite3.connect(self._path, isolation_level=None, timeout=30.0)
        try:
            mode = self._db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            if mode != "wal" and self._path != ":memory:":
                # e.g. a file system without shared memory: the durability contract needs WAL.
                raise TeachError(f"Database {self._path} must support WAL journaling; SQLite "
                                 f"kept journal_mode {mode!r}")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("PRAGMA foreign_keys=ON")
            with self._txn():
                for stmt in _SCHEMA.split(";"):
                    if stmt.strip():
                        self._db.execute(stmt)
                row = self._db.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
                if row is None:
                    self._db.execute("INSERT INTO meta VALUES ('schema', ?)",
                                     (str(DB_SCHEMA_VERSION),))
                elif row[0] != str(DB_SCHEMA_VERSION):
                    raise TeachError(f"Database schema version must be {DB_SCHEMA_VERSION}, "
                                     f"not {row[0]!r} (file {self._path})")
        except BaseException:
            self._db.close()
            raise

    # -- plumbing ---------------------------------------------------------------------------
    def close(self) -> None:
        """Close the connection (committed data is already durable)."""
        self._db.close()

    def __enter__(self) -> TeachStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def _txn(self) -> Iterator[None]:
        # IMMEDIATE takes the write lock up front, so a concurrent writer waits instead of
        # failing half way through a read-modify-write.
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")

    def connection(self) -> sqlite3.Connection:
        """The underlying connection, for diagnostics (``PRAGMA integrity_check``) and tests."""
        return self._db

    # -- reading ----------------------------------------------------------------------------
    def programs(self) -> list[ProgramInfo]:
        """Every program with its current revision, ordered by name.

        A summary from the revision rows, not checksum-verified; :meth:`load` verifies.
        """
        rows = self._db.execute(
            "SELECT p.id, p.name, p.created_s, r.revision, r.n_points FROM program p "
            "JOIN revision r ON r.program_id = p.id AND r.revision = "
            "(SELECT MAX(revision) FROM revision WHERE program_id = p.id) ORDER BY p.name"
        ).fetchall()
        return [ProgramInfo(pid, name, rev, n, created) for pid, name, created, rev, n in rows]

    def revisions(self, name: str) -> list[RevisionInfo]:
        """A program's whole history, oldest first (each revision row verified)."""
        pid, _, _, _ = self._program_row(name)
        rows = self._db.execute(
            "SELECT revision, created_s, note, n_points, checksum FROM revision "
            "WHERE program_id = ? ORDER BY revision", (pid,)).fetchall()
        for rev, created, note, n, checksum in rows:
            if checksum != _revision_checksum(pid, rev, created, note, n):
                raise TeachCorruption(f"Program {name!r} revision {rev}: revision row checksum "
                                      f"mismatch (row edited or corrupted)")
        return [RevisionInfo(rev, created, note, n) for rev, created, note, n, _ in rows]

    def load(self, name: str, revision: int | None = None) -> Program:
        """Read one revision of a program (the current one by default), verifying every row.

        Raises
        ------
        TeachError
            Unknown program or revision.
        TeachCorruption
            A row failed its checksum, or points are missing or out of order.
        """
        pid, axis_names, spu, created = self._program_row(name)
        if revision is None:
            row = self._db.execute("SELECT MAX(revision) FROM revision WHERE program_id = ?",
                                   (pid,)).fetchone()
            if row[0] is None:
                raise TeachCorruption(f"Program {name!r} has no revision rows")
            revision = row[0]
        elif type(revision) is not int or revision < 1:
            raise TeachError(f"Revision must be a positive integer, not {revision!r}")
        rrow = self._db.execute(
            "SELECT created_s, note, n_points, checksum FROM revision "
            "WHERE program_id = ? AND revision = ?", (pid, revision)).fetchone()
        if rrow is None:
            last = self._db.execute("SELECT MAX(revision) FROM revision WHERE program_id = ?",
                                    (pid,)).fetchone()[0]
            raise TeachError(f"Revision of program {name!r} must be in 1..{last}, "
                             f"not {revision!r}")
        rcreated, note, n_points, rsum = rrow
        if rsum != _revision_checksum(pid, revision, rcreated, note, n_points):
            raise TeachCorruption(f"Program {name!r} revision {revision}: revision row checksum "
                                  f"mismatch (row edited or corrupted)")
        rows = self._db.execute(
            "SELECT id, idx, kind, label, steps, units, checksum FROM point "
            "WHERE program_id = ? AND revision = ? ORDER BY idx", (pid, revision)).fetchall()
        points = [self._check_point(name, pid, revision, row, len(axis_names), k)
                  for k, row in enumerate(rows)]
        if len(points) != n_points:
            raise TeachCorruption(f"Program {name!r} revision {revision}: {len(points)} point "
                                  f"rows stored, revision row declares {n_points}")
        return Program(pid, name, revision, axis_names, spu, created, rcreated, note,
                       tuple(points))

    def _program_row(self, name: str) -> tuple[int, tuple[str, ...], tuple[float, ...], float]:
        check_name(name)
        row = self._db.execute("SELECT id, axes, created_s, checksum FROM program WHERE name = ?",
                               (name,)).fetchone()
        if row is None:
            known = [r[0] for r in self._db.execute("SELECT name FROM program ORDER BY name")]
            raise TeachError(f"Program {name!r} is not in the store; stored programs: {known}")
        pid, axes_json, created, checksum = row
        if checksum != _program_checksum(pid, name, axes_json, created):
            raise TeachCorruption(f"Program {name!r}: program row checksum mismatch "
                                  f"(row edited or corrupted)")
        axes = json.loads(axes_json)
        return pid, tuple(a[0] for a in axes), tuple(float(a[1]) for a in axes), created

    @staticmethod
    def _check_point(name: str, pid: int, revision: int, row: tuple, n_axes: int,
                     expected_index: int) -> StoredPoint:
        point_id, idx, kind, label, steps_json, units_json, checksum = row
        where = f"Program {name!r} revision {revision} point {idx}"
        if idx != expected_index:
            raise TeachCorruption(f"Program {name!r} revision {revision}: point {expected_index} "
                                  f"is missing (next stored index is {idx})")
        try:
            steps, units = json.loads(steps_json), json.loads(units_json)
            ok = checksum == point_checksum(pid, revision, idx, kind, label, steps, units)
        except (ValueError, TypeError):
            ok = False
        if not ok:
            raise TeachCorruption(f"{where} (row id {point_id}): checksum mismatch "
                                  f"(row edited or corrupted)")
        if len(steps) != n_axes or len(units) != n_axes:
            raise TeachCorruption(f"{where}: {len(steps)} axes stored, program has {n_axes}")
        return StoredPoint(tuple(steps), tuple(float(u) for u in units), kind, label,
                           point_id=point_id, index=idx)

    def verify(self) -> int:
        """Check the whole file: SQLite integrity, foreign keys and every revision's checksums.

        Returns the number of point rows verified; raises :class:`TeachCorruption` otherwise.
        """
        result = self._db.execute("PRAGMA integrity_check").fetchall()
        if result != [("ok",)]:
            raise TeachCorruption(f"SQLite integrity_check failed: {result[:5]}")
        bad = self._db.execute("PRAGMA foreign_key_check").fetchall()
        if bad:
            raise TeachCorruption(f"Foreign key check failed: {bad[:5]}")
        n = 0
        for info in self.programs():
            for rev in self.revisions(info.name):
                n += len(self.load(info.name, rev.revision).points)
        stray = self._db.execute("SELECT COUNT(*) FROM point").fetchone()[0]
        if stray != n:
            raise TeachCorruption(f"{stray} point rows stored, {n} belong to revisions")
        return n

    # -- writing ----------------------------------------------------------------------------
    def create_program(self, name: str, axis_names: Sequence[str],
                       steps_per_unit: Sequence[float], points: Sequence[TeachPoint] = (),
                       note: str = "created") -> Program:
        """Create a program; its revision 1 holds ``points`` (often none yet)."""
        check_name(name)
        names, spu = check_axes(axis_names, steps_per_unit)
        pts = [check_point_for_axes(p, spu, f"points[{i}]") for i, p in enumerate(points)]
        _check_note(note)
        with self._txn():
            if self._db.execute("SELECT 1 FROM program WHERE name = ?", (name,)).fetchone():
                raise TeachError(f"Program name {name!r} is already taken; choose another name")
            pid = self._insert_program(name, names, spu, self._clock())
            self._insert_revision(pid, 1, self._clock(), note, pts)
        return self.load(name)

    def set_points(self, name: str, points: Sequence[TeachPoint], note: str) -> Program:
        """Write a new revision holding exactly ``points``; the earlier revisions stay."""
        return self._revise(name, lambda _old: list(points), note)

    def append_point(self, name: str, point: TeachPoint, note: str = "append") -> Program:
        """New revision with ``point`` added at the end. The new point is ``points[-1]``."""
        return self._revise(name, lambda old: [*old, point], note)

    def insert_point(self, name: str, index: int, point: TeachPoint,
                     note: str = "insert") -> Program:
        """New revision with ``point`` inserted before ``index`` (0..n; n appends)."""
        def change(old: list[TeachPoint]) -> list[TeachPoint]:
            _check_index(index, len(old) + 1, "Insert index")
            return [*old[:index], point, *old[index:]]
        return self._revise(name, change, note)

    def replace_point(self, name: str, index: int, point: TeachPoint,
                      note: str = "edit") -> Program:
        """New revision with point ``index`` replaced (edit or re-teach)."""
        def change(old: list[TeachPoint]) -> list[TeachPoint]:
            _check_index(index, len(old), "Point index")
            return [*old[:index], point, *old[index + 1:]]
        return self._revise(name, change, note)

    def delete_point(self, name: str, index: int, note: str = "delete") -> Program:
        """New revision without point ``index``."""
        def change(old: list[TeachPoint]) -> list[TeachPoint]:
            _check_index(index, len(old), "Point index")
            return [*old[:index], *old[index + 1:]]
        return self._revise(name, change, note)

    def move_point(self, name: str, from_index: int, to_index: int,
                   note: str = "reorder") -> Program:
        """New revision with point ``from_index`` moved so that it ends up at ``to_index``."""
        def change(old: list[TeachPoint]) -> list[TeachPoint]:
            _check_index(from_index, len(old), "Source index")
            _check_index(to_index, len(old), "Destination index")
            new = list(old)
            new.insert(to_index, new.pop(from_index))
            return new
        return self._revise(name, change, note)

    def _revise(self, name: str, change: Callable[[list[TeachPoint]], list[TeachPoint]],
                note: str) -> Program:
        _check_note(note)
        with self._txn():
            # Read inside the write transaction: the copy is built from the verified latest
            # revision, never from a stale one another writer has superseded.
            old = self.load(name)
            new = change(old.teach_points())
            pts = [check_point_for_axes(p, old.steps_per_unit, f"points[{i}]")
                   for i, p in enumerate(new)]
            self._insert_revision(old.program_id, old.revision + 1, self._clock(), note, pts)
        return self.load(name)

    def _insert_program(self, name: str, axis_names: tuple[str, ...],
                        spu: tuple[float, ...], created_s: float) -> int:
        axes_json = json.dumps([[n, s] for n, s in zip(axis_names, spu, strict=True)],
                               separators=(",", ":"), allow_nan=False)
        cur = self._db.execute("INSERT INTO program (name, axes, created_s, checksum) "
                               "VALUES (?, ?, ?, '')", (name, axes_json, created_s))
        pid = cur.lastrowid
        assert pid is not None
        self._db.execute("UPDATE program SET checksum = ? WHERE id = ?",
                         (_program_checksum(pid, name, axes_json, created_s), pid))
        return pid

    def _insert_revision(self, pid: int, revision: int, created_s: float, note: str,
                         points: Sequence[TeachPoint]) -> None:
        self._db.execute(
            "INSERT INTO revision VALUES (?, ?, ?, ?, ?, ?)",
            (pid, revision, created_s, note, len(points),
             _revision_checksum(pid, revision, created_s, note, len(points))))
        self._db.executemany(
            "INSERT INTO point (program_id, revision, idx, kind, label, steps, units, checksum) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            [(pid, revision, i, p.kind, p.label, json.dumps(list(p.steps)),
              json.dumps(list(p.units), allow_nan=False),
              point_checksum(pid, revision, i, p.kind, p.label, p.steps, p.units))
             for i, p in enumerate(points)])

    # -- export / import ---------------------------------------------------------------------
    def export_json(self, names: Sequence[str] | None = None) -> str:
        """JSON document of the named programs (all by default) with their whole history."""
        return _export_document(self, names)

    def import_json(self, text: str) -> list[str]:
        """Import a document from :meth:`export_json`; all or nothing. Returns program names."""
        programs = _parse_document(text)
        with self._txn():
            for prog in programs:
                if self._db.execute("SELECT 1 FROM program WHERE name = ?",
                                    (prog.name,)).fetchone():
                    raise TeachError(f"programs[].name {prog.name!r} is already in the store; "
                                     f"rename or delete it before importing")
            for prog in programs:
                pid = self._insert_program(prog.name, prog.axis_names, prog.steps_per_unit,
                                           prog.created_s)
                for rev in prog.revisions:
                    self._insert_revision(pid, rev.revision, rev.created_s, rev.note, rev.points)
        return [p.name for p in programs]


def _check_index(index: object, n: int, what: str) -> None:
    if type(index) is not int or not 0 <= index < n:
        allowed = f"0..{n - 1}" if n else "none (the program is empty)"
        raise TeachError(f"{what} must be an integer in {allowed}, not {index!r}")


def _check_note(note: object) -> None:
    if not isinstance(note, str) or len(note) > 1000:
        raise TeachError(f"Note must be a string of at most 1000 characters, not {note!r}")


# -- JSON exchange ------------------------------------------------------------------------------
@dataclass(frozen=True)
class _ImportRevision:
    revision: int
    created_s: float
    note: str
    points: tuple[TeachPoint, ...]


@dataclass(frozen=True)
class _ImportProgram:
    name: str
    axis_names: tuple[str, ...]
    steps_per_unit: tuple[float, ...]
    created_s: float
    revisions: tuple[_ImportRevision, ...]


def _export_document(store: TeachStore, names: Sequence[str] | None) -> str:
    chosen = [p.name for p in store.programs()] if names is None else list(names)
    programs = []
    for name in chosen:
        history = store.revisions(name)
        first = store.load(name, history[0].revision)
        revisions = []
        for info in history:
            prog = store.load(name, info.revision)
            revisions.append({
                "revision": prog.revision, "created_s": prog.revised_s, "note": prog.note,
                "points": [{"kind": p.kind, "label": p.label, "steps": list(p.steps),
                            "units": list(p.units)} for p in prog.points]})
        programs.append({
            "name": name, "created_s": first.created_s,
            "axes": [{"name": a, "steps_per_unit": k}
                     for a, k in zip(first.axis_names, first.steps_per_unit, strict=True)],
            "revisions": revisions})
    doc = {"format": _FORMAT, "schema_version": EXPORT_SCHEMA_VERSION, "programs": programs}
    return json.dumps(doc, indent=1, allow_nan=False)


_FORMAT = "packmotion-teach"


def _fields(obj: object, where: str, keys: set[str]) -> dict:
    if not isinstance(obj, dict) or set(obj) != keys:
        got = sorted(obj) if isinstance(obj, dict) else type(obj).__name__
        raise TeachError(f"{where} must be an object with exactly the fields {sorted(keys)}, "
                         f"not {got!r}")
    return obj


def _time(value: object, where: str) -> float:
    if type(value) not in (int, float) or not math.isfinite(value) or value < 0:
        raise TeachError(f"{where} must be a finite non-negative time [s], not {value!r}")
    return float(value)


def _parse_document(text: str) -> list[_ImportProgram]:
    """Validate an export document completely; raise TeachError at the first problem."""
    if not isinstance(text, str):
        raise TeachError(f"Import document must be a JSON string, not {type(text).__name__}")
    try:
        # parse_constant rejects NaN / Infinity, which Python's json accepts by default.
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise TeachError(f"Import document is not valid JSON: {exc}") from None
    doc = _fields(doc, "Import document", {"format", "schema_version", "programs"})
    if doc["format"] != _FORMAT:
        raise TeachError(f"format must be {_FORMAT!r}, not {doc['format']!r}")
    if type(doc["schema_version"]) is not int or doc["schema_version"] != EXPORT_SCHEMA_VERSION:
        raise TeachError(f"schema_version must be {EXPORT_SCHEMA_VERSION}, "
                         f"not {doc['schema_version']!r}")
    if not isinstance(doc["programs"], list):
        raise TeachError(f"programs must be a list, not {doc['programs']!r}")
    out: list[_ImportProgram] = []
    for i, prog in enumerate(doc["programs"]):
        where = f"programs[{i}]"
        prog = _fields(prog, where, {"name", "created_s", "axes", "revisions"})
        try:
            name = check_name(prog["name"])
        except TeachError as exc:
            raise TeachError(f"{where}.name: {exc}") from None
        if any(p.name == name for p in out):
            raise TeachError(f"{where}.name {name!r} appears twice in the document")
        if not isinstance(prog["axes"], list):
            raise TeachError(f"{where}.axes must be a list, not {prog['axes']!r}")
        axes = [_fields(a, f"{where}.axes[{k}]", {"name", "steps_per_unit"})
                for k, a in enumerate(prog["axes"])]
        try:
            names, spu = check_axes([a["name"] for a in axes], [a["steps_per_unit"] for a in axes])
        except TeachError as exc:
            raise TeachError(f"{where}.axes: {exc}") from None
        revs = prog["revisions"]
        if not isinstance(revs, list) or not revs:
            raise TeachError(f"{where}.revisions must be a non-empty list, not {revs!r}")
        parsed = []
        for r, rev in enumerate(revs):
            rw = f"{where}.revisions[{r}]"
            rev = _fields(rev, rw, {"revision", "created_s", "note", "points"})
            if type(rev["revision"]) is not int or rev["revision"] != r + 1:
                raise TeachError(f"{rw}.revision must be {r + 1} (revisions are numbered "
                                 f"1, 2, ... in order), not {rev['revision']!r}")
            try:
                _check_note(rev["note"])
            except TeachError as exc:
                raise TeachError(f"{rw}.note: {exc}") from None
            if not isinstance(rev["points"], list):
                raise TeachError(f"{rw}.points must be a list, not {rev['points']!r}")
            pts = []
            for k, pt in enumerate(rev["points"]):
                pw = f"{rw}.points[{k}]"
                pt = _fields(pt, pw, {"kind", "label", "steps", "units"})
                try:
                    point = TeachPoint(pt["steps"], pt["units"], pt["kind"], pt["label"])
                except TeachError as exc:
                    raise TeachError(f"{pw}: {exc}") from None
                pts.append(check_point_for_axes(point, spu, pw))
            parsed.append(_ImportRevision(r + 1, _time(rev["created_s"], f"{rw}.created_s"),
                                          rev["note"], tuple(pts)))
        out.append(_ImportProgram(name, names, spu, _time(prog["created_s"], f"{where}.created_s"),
                                  tuple(parsed)))
    return out


def _reject_constant(name: str) -> None:
    raise TeachError(f"Import document holds {name}; only finite numbers are allowed")
