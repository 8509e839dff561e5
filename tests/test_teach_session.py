"""Teach session: jog, read positions, record / re-teach / edit / reorder / delete points."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Coroutine
from pathlib import Path
from typing import Any

import pytest

from sw.teach import JogAxes, TeachError, TeachSession, TeachStore

AXES = ["x", "y", "z", "r"]
SPU = [80.0, 80.0, 400.0, 10.0]


class FakeAxes:
    """Position counters that integrate the jog velocities when the test advances time."""

    def __init__(self, n: int = 4) -> None:
        self.pos = [0] * n
        self.vel = [0.0] * n
        self.calls: list[tuple] = []
        self.readout: list | None = None

    async def jog(self, axis: int, velocity_steps_s: float) -> None:
        self.calls.append(("jog", axis, velocity_steps_s))
        self.vel[axis] = velocity_steps_s

    async def stop(self, axis: int) -> None:
        self.calls.append(("stop", axis))
        self.vel[axis] = 0.0

    async def position_steps(self) -> list[int]:
        return list(self.pos) if self.readout is None else self.readout

    def advance(self, dt_s: float) -> None:
        self.pos = [p + round(v * dt_s) for p, v in zip(self.pos, self.vel, strict=True)]


def run(coro: Coroutine[Any, Any, None]) -> None:
    asyncio.run(coro)


@pytest.fixture
def setup(tmp_path: Path):
    store = TeachStore(tmp_path / "teach.db")
    store.create_program("tray", AXES, SPU)
    axes = FakeAxes()
    assert isinstance(axes, JogAxes)
    yield store, axes, TeachSession(store, "tray", axes, max_jog_steps_s=[8000, 8000, 4000, 900])
    store.close()


def test_jog_and_record_points(setup, tmp_path: Path) -> None:
    _store, axes, s = setup

    async def body() -> None:
        await s.jog(0, 4000.0)
        await s.jog(2, -2000)
        assert s.jogging == {0, 2}
        axes.advance(0.5)
        await s.stop(0)
        await s.stop(2)
        p0 = await s.record(label="pick")
        assert p0.steps == (2000, 0, -1000, 0) and p0.units == (25.0, 0.0, -2.5, 0.0), p0
        await s.jog(3, 900)
        axes.advance(0.1)
        await s.stop_all()
        p1 = await s.record(kind="via")
        assert p1.steps == (2000, 0, -1000, 90) and p1.index == 1 and p1.kind == "via"
        assert axes.calls[-4:] == [("stop", 0), ("stop", 1), ("stop", 2), ("stop", 3)]

    run(body())
    # committed: a second connection sees both points as revision 3 (1 = created)
    with TeachStore(tmp_path / "teach.db") as other:
        prog = other.load("tray")
        assert prog.revision == 3 and [p.label for p in prog.points] == ["pick", ""]


def test_record_refused_while_jogging(setup) -> None:
    store, _axes, s = setup

    async def body() -> None:
        await s.jog(1, 100.0)
        with pytest.raises(TeachError, match=r"Cannot record while axes \[1\] are jogging"):
            await s.record()
        assert store.load("tray").revision == 1

    run(body())


@pytest.mark.parametrize(("axis", "v", "message"), [
    (4, 10.0, r"Axis must be an integer in 0\.\.3, not 4"),
    (True, 10.0, r"Axis must be an integer in 0\.\.3, not True"),
    (0, 0.0, r"Jog velocity of axis 0 must be a nonzero number in -8000\.0\.\.8000\.0"),
    (2, 4000.5, r"in -4000\.0\.\.4000\.0 steps/s .*not 4000\.5"),
    (3, math.nan, "not nan"),
])
def test_jog_validation(setup, axis, v, message) -> None:
    _, axes, s = setup

    async def body() -> None:
        with pytest.raises(TeachError, match=message):
            await s.jog(axis, v)
        assert axes.calls == [] and s.jogging == frozenset()

    run(body())


def test_reteach_edit_move_delete_each_make_a_revision(setup) -> None:
    store, axes, s = setup

    async def body() -> None:
        for x in (100, 200, 300):
            axes.pos = [x, 0, 0, 0]
            await s.record(label=f"p{x}")                   # revisions 2, 3, 4
        axes.pos = [250, 5, 6, 7]
        p = await s.reteach(1)                              # 5
        assert (p.steps, p.label, p.kind) == ((250, 5, 6, 7), "p200", "stop")
        e = s.edit(2, kind="via", label="top")              # 6
        assert (e.steps, e.kind, e.label) == ((300, 0, 0, 0), "via", "top")
        e = s.edit(0, steps=[80, 80, 400, 10])              # 7
        assert e.units == (1.0, 1.0, 1.0, 1.0)
        s.move(2, 0)                                        # 8
        axes.pos = [1, 2, 3, 4]
        q = await s.insert_here(1, label="new")             # 9
        assert q.index == 1 and q.steps == (1, 2, 3, 4)
        s.delete(3)                                         # 10
        prog = s.program
        assert prog.revision == 10
        assert [p.label for p in prog.points] == ["top", "new", "p100"], prog.points
        assert [p.steps[0] for p in store.load("tray", 4).points] == [100, 200, 300]
        assert store.load("tray", 5).points[1].steps == (250, 5, 6, 7)
        assert [h.note for h in store.revisions("tray")][4:] == [
            "re-teach 1", "edit 2", "edit 0", "move 2 to 0", "insert at 1", "delete 3"]

    run(body())


def test_bad_readout_and_indices(setup) -> None:
    store, axes, s = setup

    async def body() -> None:
        axes.readout = [1, 2, 3]
        with pytest.raises(TeachError, match=r"Position readout must be 4 integers \[steps\], "
                                             r"not \[1, 2, 3\]"):
            await s.record()
        axes.readout = [1, 2, 3, 4.0]
        with pytest.raises(TeachError, match="Position readout must be 4 integers"):
            await s.record()
        axes.readout = None
        with pytest.raises(TeachError, match=r"Point index must be an integer in none"):
            await s.reteach(0)
        await s.record()
        with pytest.raises(TeachError, match=r"Point index must be an integer in 0\.\.0, not 1"):
            s.edit(1, kind="via")
        with pytest.raises(TeachError, match="Point kind must be one of"):
            s.edit(0, kind="hold")
        with pytest.raises(TeachError, match="Point kind must be one of"):
            await s.record(kind="hold")
        assert store.load("tray").revision == 2

    run(body())


def test_construction_validation(tmp_path: Path) -> None:
    with TeachStore(tmp_path / "t.db") as store:
        with pytest.raises(TeachError, match="'none' is not in the store"):
            TeachSession(store, "none", FakeAxes(), 100.0)
        store.create_program("p", AXES, SPU)
        with pytest.raises(TeachError, match=r"Max jog speed must be a positive finite number "
                                             r"or 4 of them"):
            TeachSession(store, "p", FakeAxes(), [1.0, 2.0])
        with pytest.raises(TeachError, match="Max jog speed"):
            TeachSession(store, "p", FakeAxes(), -1.0)
        assert TeachSession(store, "p", FakeAxes(), 50).program.revision == 1
