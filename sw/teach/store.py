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

Layout
------
This module holds the SQLite schema and :class:`TeachStore` with its transactions. The point
and record types, their validation and the checksums are in :mod:`sw.teach.validate`; the JSON
export format is in :mod:`sw.teach.exchange`. Their public names are re-exported here, so
``from sw.teach.store import TeachPoint, TeachError, ...`` keeps working.
"""

from __future__ import annotations

import json
import os
import sqlite3
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from sw.teach.exchange import EXPORT_SCHEMA_VERSION, export_document, parse_document
from sw.teach.validate import (
    POINT_KINDS,
    Program,
    ProgramInfo,
    RevisionInfo,
    StoredPoint,
    TeachCorruption,
    TeachError,
    TeachPoint,
    check_axes,
    check_index,
    check_name,
    check_note,
    check_point_for_axes,
    point_checksum,
    program_checksum,
    revision_checksum,
)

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
            if checksum != revision_checksum(pid, rev, created, note, n):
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
        if rsum != revision_checksum(pid, revision, rcreated, note, n_points):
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
        if checksum != program_checksum(pid, name, axes_json, created):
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
        check_note(note)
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
            check_index(index, len(old) + 1, "Insert index")
            return [*old[:index], point, *old[index:]]
        return self._revise(name, change, note)

    def replace_point(self, name: str, index: int, point: TeachPoint,
                      note: str = "edit") -> Program:
        """New revision with point ``index`` replaced (edit or re-teach)."""
        def change(old: list[TeachPoint]) -> list[TeachPoint]:
            check_index(index, len(old), "Point index")
            return [*old[:index], point, *old[index + 1:]]
        return self._revise(name, change, note)

    def delete_point(self, name: str, index: int, note: str = "delete") -> Program:
        """New revision without point ``index``."""
        def change(old: list[TeachPoint]) -> list[TeachPoint]:
            check_index(index, len(old), "Point index")
            return [*old[:index], *old[index + 1:]]
        return self._revise(name, change, note)

    def move_point(self, name: str, from_index: int, to_index: int,
                   note: str = "reorder") -> Program:
        """New revision with point ``from_index`` moved so that it ends up at ``to_index``."""
        def change(old: list[TeachPoint]) -> list[TeachPoint]:
            check_index(from_index, len(old), "Source index")
            check_index(to_index, len(old), "Destination index")
            new = list(old)
            new.insert(to_index, new.pop(from_index))
            return new
        return self._revise(name, change, note)

    def _revise(self, name: str, change: Callable[[list[TeachPoint]], list[TeachPoint]],
                note: str) -> Program:
        check_note(note)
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
                         (program_checksum(pid, name, axes_json, created_s), pid))
        return pid

    def _insert_revision(self, pid: int, revision: int, created_s: float, note: str,
                         points: Sequence[TeachPoint]) -> None:
        self._db.execute(
            "INSERT INTO revision VALUES (?, ?, ?, ?, ?, ?)",
            (pid, revision, created_s, note, len(points),
             revision_checksum(pid, revision, created_s, note, len(points))))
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
        return export_document(self, names)

    def import_json(self, text: str) -> list[str]:
        """Import a document from :meth:`export_json`; all or nothing. Returns program names."""
        programs = parse_document(text)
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
