"""Writer process for the kill -9 harness (``tests/test_teach_kill9.py``): appends points forever.

Usage: ``python tests/teach_writer.py DB {safe,unsafe}``.

It prints ``ready`` once the store is open, then for every point ``ack <point_id> <program>
<revision> <index>`` — in ``safe`` mode only after :meth:`TeachStore.append_point` has returned
(its transaction committed). Every point's values are a pure function of (program, index)
(:func:`expected_steps`), so the harness can check a point it never saw acknowledged.

``unsafe`` is the deliberately broken control: ``synchronous=OFF``, the point written in two
transactions (revision row first, point row second) and acknowledged between them, i.e. before
the point's own commit. The harness must catch it.
"""

from __future__ import annotations

import json
import sys

from sw.teach.store import TeachPoint, TeachStore
from sw.teach.validate import point_checksum, revision_checksum

__all__ = ["AXES", "POINTS_PER_PROGRAM", "SPU", "expected_steps", "program_name"]

AXES = ("x", "y", "z", "r")
SPU = (80.0, 80.0, 400.0, 10.0)
POINTS_PER_PROGRAM = 6
"""A new program is started after this many points, so revisions stay short."""


def program_name(k: int) -> str:
    return f"kill9-{k:05d}"


def expected_steps(name: str, index: int) -> tuple[int, ...]:
    """The steps the writer stores at ``index`` of program ``name`` [steps]."""
    k = int(name.rsplit("-", 1)[1])
    return (index * 1009 + k, -index * 7 - k, (index * 13 + k) % 5000, (k * 31 + index) % 3600)


def _current_program(store: TeachStore) -> tuple[str, int]:
    """Name of the program to append to and its current point count (creates one if full)."""
    # The newest program by id, not store.programs(): that lists them all and would make each
    # append O(programs) over a 1,000-kill campaign.
    row = store.connection().execute(
        "SELECT id, name FROM program ORDER BY id DESC LIMIT 1").fetchone()
    if row is not None:
        n = len(store.load(row[1]).points)
        if n < POINTS_PER_PROGRAM:
            return row[1], n
    name = program_name(0 if row is None else row[0])
    store.create_program(name, AXES, SPU)
    return name, 0


def run_safe(path: str) -> None:
    store = TeachStore(path)
    print("ready", flush=True)
    name, n = _current_program(store)
    while True:
        if n >= POINTS_PER_PROGRAM:
            name, n = _current_program(store)
        point = TeachPoint.from_steps(expected_steps(name, n), SPU)
        prog = store.append_point(name, point)
        stored = prog.points[-1]
        # The acknowledgement: printed only after append_point returned, i.e. after COMMIT.
        print(f"ack {stored.point_id} {name} {prog.revision} {stored.index}", flush=True)
        n = len(prog.points)


def run_unsafe(path: str) -> None:
    store = TeachStore(path)
    db = store.connection()
    db.execute("PRAGMA synchronous=OFF")
    print("ready", flush=True)
    while True:
        # Raw reads without checksum checks: the control must keep writing even after it has
        # left a broken revision behind.
        row = db.execute("SELECT p.id, p.name, MAX(r.revision) FROM program p JOIN revision r "
                         "ON r.program_id = p.id GROUP BY p.id ORDER BY p.id DESC LIMIT 1"
                         ).fetchone()
        if row is not None and db.execute(
                "SELECT COUNT(*) FROM point WHERE program_id = ? AND revision = ?",
                (row[0], row[2])).fetchone()[0] < POINTS_PER_PROGRAM:
            pid, name, rev = row
        else:
            name = program_name(0 if row is None else row[0])
            pid, rev = store.create_program(name, AXES, SPU).program_id, 1
        old = db.execute("SELECT kind, label, steps, units FROM point WHERE program_id = ? AND "
                         "revision = ? ORDER BY idx", (pid, rev)).fetchall()
        n, new_rev = len(old), rev + 1
        point = TeachPoint.from_steps(expected_steps(name, n), SPU)
        # Transaction 1: the revision row (declaring n + 1 points) and the copied old points.
        db.execute("BEGIN IMMEDIATE")
        db.execute("INSERT INTO revision VALUES (?, ?, 0.0, 'append', ?, ?)",
                   (pid, new_rev, n + 1, revision_checksum(pid, new_rev, 0.0, "append", n + 1)))
        rows = [(pid, new_rev, i, kind, label, steps, units,
                 point_checksum(pid, new_rev, i, kind, label, json.loads(steps),
                                json.loads(units)))
                for i, (kind, label, steps, units) in enumerate(old)]
        db.executemany(_INSERT, rows)
        point_id = db.execute("SELECT COALESCE(MAX(id), 0) + 1 FROM point").fetchone()[0]
        db.execute("COMMIT")
        # WRONG ON PURPOSE: acknowledged before the point's own transaction has committed.
        print(f"ack {point_id} {name} {new_rev} {n}", flush=True)
        db.execute("BEGIN IMMEDIATE")
        db.execute(_INSERT, (pid, new_rev, n, point.kind, point.label,
                             json.dumps(list(point.steps)), json.dumps(list(point.units)),
                             point_checksum(pid, new_rev, n, point.kind, point.label,
                                            point.steps, point.units)))
        db.execute("COMMIT")


_INSERT = ("INSERT INTO point (program_id, revision, idx, kind, label, steps, units, checksum) "
           "VALUES (?, ?, ?, ?, ?, ?, ?, ?)")


if __name__ == "__main__":
    db_path, mode = sys.argv[1], sys.argv[2]
    {"safe": run_safe, "unsafe": run_unsafe}[mode](db_path)
