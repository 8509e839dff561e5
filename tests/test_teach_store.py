"""Teach storage: round trip, revisions, export/import, checksum detection, atomic rejection."""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
from pathlib import Path

import pytest

from sw.teach.store import (
    EXPORT_SCHEMA_VERSION,
    TeachCorruption,
    TeachError,
    TeachPoint,
    TeachStore,
    point_checksum,
)

AXES = ["x", "y", "z", "r"]
SPU = [80.0, 80.0, 400.0, 10.0]  # steps per mm, mm, mm, degree


class Clock:
    """Deterministic timestamps [s] so stored times can be compared exactly."""

    def __init__(self) -> None:
        self.t = 1_700_000_000.0

    def __call__(self) -> float:
        self.t += 1.5
        return self.t


def pt(x: int, y: int, z: int, r: int, kind: str = "stop", label: str = "") -> TeachPoint:
    return TeachPoint.from_steps([x, y, z, r], SPU, kind, label)


@pytest.fixture
def store(tmp_path: Path) -> TeachStore:
    s = TeachStore(tmp_path / "teach.db", clock=Clock())
    yield s
    s.close()


def snapshot(s: TeachStore) -> dict[str, list[tuple]]:
    db = s.connection()
    return {t: db.execute(f"SELECT * FROM {t} ORDER BY 1, 2").fetchall()
            for t in ("meta", "program", "revision", "point")}


def steps_of(prog) -> list[tuple[int, ...]]:
    return [p.steps for p in prog.points]


def test_pragmas_are_durable(store: TeachStore) -> None:
    db = store.connection()
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert db.execute("PRAGMA synchronous").fetchone()[0] == 2, "synchronous must be FULL (2)"
    assert db.execute("PRAGMA foreign_keys").fetchone()[0] == 1


def test_round_trip_survives_reopen(tmp_path: Path) -> None:
    path = tmp_path / "teach.db"
    with TeachStore(path, clock=Clock()) as s:
        s.create_program("tray", AXES, SPU)
        s.append_point("tray", pt(0, 0, 8000, 0, label="home"))
        s.append_point("tray", pt(-1234, 56789, 1, -900, kind="via"))
        s.append_point("tray", TeachPoint([7, 8, 9, 10], [0.0875, 0.1, 0.0225, 1.0], "stop"))
    with TeachStore(path) as s:
        prog = s.load("tray")
    assert prog.revision == 4, prog
    assert prog.axis_names == tuple(AXES) and prog.steps_per_unit == tuple(SPU)
    assert steps_of(prog) == [(0, 0, 8000, 0), (-1234, 56789, 1, -900), (7, 8, 9, 10)]
    assert [p.kind for p in prog.points] == ["stop", "via", "stop"]
    assert prog.points[0].label == "home"
    # units are steps / steps_per_unit, stored and read back bit-exactly
    assert prog.points[1].units == (-1234 / 80, 56789 / 80, 1 / 400, -90.0), prog.points[1]
    assert prog.points[2].units == (0.0875, 0.1, 0.0225, 1.0)
    assert [p.index for p in prog.points] == [0, 1, 2]
    assert prog.created_s == 1_700_000_001.5 and prog.revised_s > prog.created_s


def test_every_edit_is_a_new_revision_and_old_ones_stay(store: TeachStore) -> None:
    store.create_program("p", AXES, SPU)
    a, b, c, d = pt(1, 0, 0, 0), pt(2, 0, 0, 0), pt(3, 0, 0, 0), pt(4, 0, 0, 0)
    for p in (a, b, c):
        store.append_point("p", p)                                   # revisions 2, 3, 4
    store.insert_point("p", 1, d)                                    # 5: a d b c
    store.replace_point("p", 0, pt(9, 9, 9, 9, kind="via"))          # 6: a' d b c
    store.delete_point("p", 2)                                       # 7: a' d c
    store.move_point("p", 0, 2)                                      # 8: d c a'
    expected = {
        1: [], 2: [1], 3: [1, 2], 4: [1, 2, 3], 5: [1, 4, 2, 3], 6: [9, 4, 2, 3],
        7: [9, 4, 3], 8: [4, 3, 9],
    }
    for rev, xs in expected.items():
        got = [p.steps[0] for p in store.load("p", rev).points]
        assert got == xs, f"revision {rev}: x steps {got}, expected {xs}"
    history = store.revisions("p")
    assert [h.revision for h in history] == list(range(1, 9))
    assert [h.note for h in history] == ["created", "append", "append", "append", "insert",
                                         "edit", "delete", "reorder"]
    assert [h.n_points for h in history] == [0, 1, 2, 3, 4, 4, 3, 3]
    assert store.load("p").revision == 8
    assert store.load("p", 6).points[0].kind == "via"
    assert store.verify() == sum(len(v) for v in expected.values())


def test_program_listing_and_unknown_names(store: TeachStore) -> None:
    store.create_program("b", AXES, SPU, [pt(1, 2, 3, 4)])
    store.create_program("a", ["x"], [1.0])
    infos = store.programs()
    assert [(i.name, i.revision, i.n_points) for i in infos] == [("a", 1, 0), ("b", 1, 1)]
    with pytest.raises(TeachError, match=r"Program 'nope' is not in the store.*\['a', 'b'\]"):
        store.load("nope")
    with pytest.raises(TeachError, match=r"Revision of program 'b' must be in 1\.\.1, not 5"):
        store.load("b", 5)
    with pytest.raises(TeachError, match="already taken"):
        store.create_program("b", AXES, SPU)


BAD_CALLS = [
    ("NaN units", lambda s: s.append_point("p", TeachPoint([1, 2, 3, 4],
                                                           [math.nan, 0, 0, 0])),
     "finite numbers"),
    ("float steps", lambda s: s.append_point("p", TeachPoint([1.0, 2, 3, 4], [0, 0, 0, 0])),
     "integers"),
    ("bool steps", lambda s: s.append_point("p", TeachPoint([True, 2, 3, 4], [0, 0, 0, 0])),
     "integers"),
    ("axis count", lambda s: s.append_point("p", TeachPoint([1, 2, 3], [0, 0, 0])),
     "must have 4 axes like its program, not 3"),
    ("units disagree", lambda s: s.append_point("p", TeachPoint([80, 0, 0, 0], [2.0, 0, 0, 0])),
     r"axis 0: units 2\.0 is 160\.0 steps"),
    ("kind", lambda s: s.append_point("p", TeachPoint([0, 0, 0, 0], [0, 0, 0, 0], "pause")),
     r"kind must be one of \('stop', 'via'\), not 'pause'"),
    ("not a point", lambda s: s.append_point("p", [1, 2, 3, 4]), "must be a TeachPoint"),
    ("unknown program", lambda s: s.append_point("q", pt(0, 0, 0, 0)), "'q' is not in the"),
    ("index", lambda s: s.replace_point("p", 2, pt(0, 0, 0, 0)),
     r"Point index must be an integer in 0\.\.1, not 2"),
    ("delete index", lambda s: s.delete_point("p", -1), r"in 0\.\.1, not -1"),
    ("move index", lambda s: s.move_point("p", 0, 7), r"Destination index .* not 7"),
    ("name", lambda s: s.create_program(" p", AXES, SPU), "Program name must be"),
    ("axes", lambda s: s.create_program("n", ["x", "x"], [1, 1]), "unique identifiers"),
    ("spu", lambda s: s.create_program("n", ["x"], [0.0]), "positive finite"),
    ("revision", lambda s: s.load("p", 0), "Revision must be a positive integer, not 0"),
    ("huge steps", lambda s: s.append_point("p", TeachPoint([2**31, 0, 0, 0], [0, 0, 0, 0])),
     "integers in"),
]


@pytest.mark.parametrize(("what", "call", "message"), BAD_CALLS, ids=[b[0] for b in BAD_CALLS])
def test_bad_input_is_named_and_leaves_db_unchanged(store: TeachStore, what, call,
                                                    message) -> None:
    store.create_program("p", AXES, SPU, [pt(1, 2, 3, 4), pt(5, 6, 7, 8)])
    before = snapshot(store)
    with pytest.raises(TeachError, match=message):
        call(store)
    assert snapshot(store) == before, f"{what}: the database changed"
    assert store.verify() == 2


def corrupt(store: TeachStore, sql: str, *args: object) -> None:
    store.connection().execute(sql, args)


@pytest.mark.parametrize(("sql", "message"), [
    ("UPDATE point SET steps = '[1,2,3,5]' WHERE revision = 3 AND idx = 0",
     r"Program 'p' revision 3 point 0 \(row id \d+\): checksum mismatch"),
    ("UPDATE point SET units = '[0.0125,0.025,0.0075,0.4]' WHERE revision = 3 AND idx = 1",
     r"Program 'p' revision 3 point 1 .*checksum mismatch"),
    ("UPDATE point SET kind = 'via' WHERE revision = 3 AND idx = 1",
     r"revision 3 point 1 .*checksum mismatch"),
    ("UPDATE point SET steps = 'garbage' WHERE revision = 3 AND idx = 1",
     r"revision 3 point 1 .*checksum mismatch"),
    ("UPDATE point SET idx = 5 WHERE revision = 3 AND idx = 1",
     r"revision 3: point 1 is missing"),
    ("DELETE FROM point WHERE revision = 3 AND idx = 1",
     r"revision 3: 1 point rows stored, revision row declares 2"),
    ("UPDATE revision SET note = 'forged' WHERE revision = 3",
     r"Program 'p' revision 3: revision row checksum mismatch"),
    ("UPDATE program SET axes = '[[\"x\",1.0],[\"y\",80.0],[\"z\",400.0],[\"r\",10.0]]'",
     r"Program 'p': program row checksum mismatch"),
])
def test_edited_row_is_detected_by_checksum(store: TeachStore, sql: str, message: str) -> None:
    store.create_program("p", AXES, SPU)
    store.append_point("p", pt(1, 2, 3, 4))
    store.append_point("p", pt(5, 6, 7, 8))
    assert store.load("p").revision == 3
    corrupt(store, sql)
    with pytest.raises(TeachCorruption, match=message):
        store.load("p", 3)
    with pytest.raises(TeachCorruption):
        store.verify()


def test_swapped_rows_are_detected(store: TeachStore) -> None:
    """Moving a valid row to another index must fail: the index is inside the checksum."""
    store.create_program("p", AXES, SPU, [pt(1, 2, 3, 4), pt(5, 6, 7, 8)])
    corrupt(store, "UPDATE point SET idx = 10 WHERE idx = 0")
    corrupt(store, "UPDATE point SET idx = 0 WHERE idx = 1")
    corrupt(store, "UPDATE point SET idx = 1 WHERE idx = 10")
    with pytest.raises(TeachCorruption, match=r"revision 1 point 0 .*checksum mismatch"):
        store.load("p")


def test_checksum_is_sha256_of_the_documented_encoding(store: TeachStore) -> None:
    store.create_program("p", AXES, SPU, [pt(80, 0, 400, 10, kind="via", label="a")])
    row = store.connection().execute("SELECT program_id, checksum FROM point").fetchone()
    text = f'["point",{row[0]},1,0,"via","a",[80,0,400,10],[1.0,0.0,1.0,1.0]]'
    assert row[1] == hashlib.sha256(text.encode()).hexdigest()
    assert row[1] == point_checksum(row[0], 1, 0, "via", "a", [80, 0, 400, 10], [1, 0, 1, 1])


def test_export_import_round_trip_keeps_history(store: TeachStore, tmp_path: Path) -> None:
    store.create_program("p", AXES, SPU)
    store.append_point("p", pt(1, 2, 3, 4, label="pick"))
    store.append_point("p", pt(-5, 6, 7, 8, kind="via"))
    store.move_point("p", 1, 0)
    store.create_program("q", ["x"], [2.0], [TeachPoint.from_units([1.25], [2.0])])
    text = store.export_json()
    doc = json.loads(text)
    assert doc["schema_version"] == EXPORT_SCHEMA_VERSION and doc["format"] == "packmotion-teach"
    with TeachStore(tmp_path / "other.db") as other:
        assert other.import_json(text) == ["p", "q"]
        for name, revs in (("p", 4), ("q", 1)):
            for r in range(1, revs + 1):
                a, b = store.load(name, r), other.load(name, r)
                assert (a.teach_points(), a.note, a.revised_s, a.created_s) == (
                    b.teach_points(), b.note, b.revised_s, b.created_s), (name, r)
        assert other.load("q").points[0].steps == (2,)   # round(1.25 * 2.0) = 2 (ties to even)
        assert other.verify() == 0 + 1 + 2 + 2 + 1


def _doc(store: TeachStore) -> dict:
    store.create_program("p", AXES, SPU, [pt(1, 2, 3, 4)])
    store.create_program("q", AXES, SPU, [pt(5, 6, 7, 8)])
    return json.loads(store.export_json())


def _bad(doc: dict, path: list, value: object) -> str:
    d = json.loads(json.dumps(doc))
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return json.dumps(d)


BAD_DOCS = [
    (["schema_version"], 2, "schema_version must be 1, not 2"),
    (["schema_version"], "1", "schema_version must be 1, not '1'"),
    (["format"], "csv", "format must be 'packmotion-teach'"),
    (["programs", 1, "revisions", 0, "points", 0, "steps"], [1, 2, 3],
     r"programs\[1\]\.revisions\[0\]\.points\[0\]: Point steps and units must have the "
     r"same length"),
    (["programs", 1, "revisions", 0, "points", 0, "steps"], [1, 2, 3, "4"],
     r"programs\[1\]\.revisions\[0\]\.points\[0\]: Point steps must be"),
    (["programs", 1, "revisions", 0, "points", 0, "kind"], "jump",
     r"points\[0\]: Point kind must be one of"),
    (["programs", 1, "revisions", 0, "revision"], 3, r"revisions\[0\]\.revision must be 1"),
    (["programs", 1, "axes", 0, "steps_per_unit"], -1, r"programs\[1\]\.axes: Steps per unit"),
    (["programs", 1, "name"], "p", r"programs\[1\]\.name 'p' appears twice"),
    (["programs", 1, "created_s"], None, r"programs\[1\]\.created_s must be a finite"),
    (["programs", 1, "extra"], 0, r"programs\[1\] must be an object with exactly the fields"),
]


@pytest.mark.parametrize(("path", "value", "message"), BAD_DOCS,
                         ids=[".".join(map(str, b[0])) + "=" + repr(b[1]) for b in BAD_DOCS])
def test_import_validates_everything_and_writes_nothing(store: TeachStore, tmp_path: Path,
                                                        path, value, message) -> None:
    text = _bad(_doc(store), path, value)
    with TeachStore(tmp_path / "target.db") as target:
        target.create_program("keep", ["x"], [1.0], [TeachPoint([3], [3.0])])
        before = snapshot(target)
        with pytest.raises(TeachError, match=message):
            target.import_json(text)
        assert snapshot(target) == before


def test_import_rejects_nan_and_name_clash_atomically(store: TeachStore, tmp_path: Path) -> None:
    text = json.dumps(_doc(store))
    nan_text = text.replace('"steps_per_unit": 80.0', '"steps_per_unit": NaN', 1)
    assert nan_text != text
    with TeachStore(tmp_path / "t.db") as target:
        with pytest.raises(TeachError, match="holds NaN"):
            target.import_json(nan_text)
        with pytest.raises(TeachError, match="not valid JSON"):
            target.import_json("{")
        target.create_program("q", ["x"], [1.0])
        before = snapshot(target)
        # 'p' is new, 'q' clashes: neither may be written
        with pytest.raises(TeachError, match=r"programs\[\]\.name 'q' is already in the store"):
            target.import_json(text)
        assert snapshot(target) == before
        assert [i.name for i in target.programs()] == ["q"]


def test_wrong_database_schema_version_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "t.db"
    TeachStore(path).close()
    db = sqlite3.connect(path)
    db.execute("UPDATE meta SET value = '7' WHERE key = 'schema'")
    db.commit()
    db.close()
    with pytest.raises(TeachError, match=r"Database schema version must be 1, not '7'"):
        TeachStore(path)


def test_from_units_rounds_and_validates() -> None:
    p = TeachPoint.from_units([1.006, -2.5, 0.0, 45.0], SPU, "via")
    assert p.steps == (80, -200, 0, 450), p.steps       # 80.48 -> 80, -200, 0, 450
    with pytest.raises(TeachError, match="must have 4 axes, not 3"):
        TeachPoint.from_units([1.0, 2.0, 3.0], SPU)
    with pytest.raises(TeachError, match="finite numbers, not inf"):
        TeachPoint.from_units([math.inf, 0, 0, 0], SPU)
