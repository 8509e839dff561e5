"""Reliability, host side (issue 5, items 11 and 13).

Item 11, corrupt or unsafe programs are refused before any motion with an error naming the
point and the field: bit flips in the teach store (every field of every point row, and raw
bytes of the file), NaN / fractional / out-of-travel points (``sw.playback.validate_points``),
wrong schema versions (database and export document), bad job limits (``sw.job``), limits the
hardware cannot execute (``sw.driver`` at configuration), an infeasible plan (``prepare``).

Item 13, hypothesis properties: random segment streams through the golden datapath model
never violate step length / space / direction setup / hold (checked here from the model's
edges, independently of its code); random waypoint sets never give a plan reported
feasible that breaks a limit or misses a waypoint when sampled densely.
"""

from __future__ import annotations

import asyncio
import copy
import itertools
import json
import math
import sqlite3
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.model.datapath import DatapathModel
from sw.driver import CoreInfo, DriverError, MotionDriver
from sw.formats import ACC_FRAC, D1, D2, P0, VMAX, record_words
from sw.job import JobError, parse_job
from sw.plan.run import plan_job
from sw.playback import PlaybackError, axis_configs, validate_points
from sw.segments import SegmentRecord, pack
from sw.teach.store import TeachCorruption, TeachError, TeachPoint, TeachStore

REPO = Path(__file__).resolve().parent.parent
SEED_DOC = tomllib.loads((REPO / "sim" / "jobs" / "seed.toml").read_text())
SPU = [100.0, 100.0, 100.0, 200.0]


def _job(**changes: object):
    doc = copy.deepcopy(SEED_DOC)
    for key, value in changes.items():
        section, i, fld = key.split("__")
        doc[section][int(i)][fld] = value
    return parse_job(doc, "seed-variant.toml")


# --- item 11: teach store corruption -------------------------------------------------------

def _store(tmp_path: Path, n: int = 6) -> Path:
    path = tmp_path / "teach.db"
    with TeachStore(path) as s:
        s.create_program("pal", ["x", "y", "z", "r"], SPU)
        pts = [TeachPoint.from_steps([100 * i, -50 * i, 30 * i, 7 * i], SPU,
                                     "via" if 0 < i < n - 1 else "stop", f"p{i}")
               for i in range(n)]
        s.set_points("pal", pts, "taught")
    return path


@pytest.mark.parametrize("column", ["steps", "units", "kind", "label", "idx"])
@pytest.mark.parametrize("index", [0, 3, 5])
def test_edited_point_row_is_refused_naming_the_point(tmp_path: Path, column: str,
                                                     index: int) -> None:
    path = _store(tmp_path)
    db = sqlite3.connect(path)
    row = db.execute(f"SELECT id, {column} FROM point WHERE idx = ?", (index,)).fetchone()
    new = {"steps": lambda v: v.replace("0", "1", 1) if "0" in v else v + " ",
           "units": lambda v: v.replace(".", "5.", 1) if "." in v else v.replace("0", "2", 1),
           "kind": lambda v: "stop" if v == "via" else "via",
           "label": lambda v: v + "x",
           "idx": lambda v: v + 10}[column](row[1])
    db.execute(f"UPDATE point SET {column} = ? WHERE id = ?", (new, row[0]))
    db.commit()
    db.close()
    with TeachStore(path) as s, pytest.raises(TeachCorruption) as exc:
        s.load("pal")
    assert f"point {index}" in str(exc.value), str(exc.value)


def test_raw_byte_flips_never_load_silently(tmp_path: Path) -> None:
    """Flip one bit at 60 seeded offsets of the file: either the store refuses it (a checksum,
    schema or SQLite error) or the program loads identical to what was taught."""
    path = _store(tmp_path)
    with TeachStore(path) as s:
        good = [(p.steps, p.units, p.kind, p.label) for p in s.load("pal").points]
    raw = path.read_bytes()
    rng = np.random.default_rng(11)
    refused = 0
    for off in rng.integers(0, len(raw), 60):
        bad = bytearray(raw)
        bad[off] ^= 1 << int(rng.integers(0, 8))
        p = tmp_path / f"flip{off}.db"
        p.write_bytes(bad)
        try:
            with TeachStore(p) as s:
                s.verify()
                got = [(q.steps, q.units, q.kind, q.label) for q in s.load("pal").points]
        except (TeachError, sqlite3.DatabaseError):
            refused += 1
            continue
        assert got == good, f"bit flip at byte {off} loaded a different program"
    assert refused > 0, "no flip was detected: the test could not fail"


def test_wrong_schema_versions_refused(tmp_path: Path) -> None:
    path = _store(tmp_path)
    db = sqlite3.connect(path)
    db.execute("UPDATE meta SET value = '999' WHERE key = 'schema'")
    db.commit()
    db.close()
    with pytest.raises(TeachError, match="schema version must be"):
        TeachStore(path)
    other = tmp_path / "other"
    other.mkdir()
    with TeachStore(_store(other)) as s:
        doc = json.loads(s.export_json())
    doc["schema_version"] = 99
    with TeachStore(tmp_path / "c.db") as s, pytest.raises(TeachError, match="schema_version"):
        s.import_json(json.dumps(doc))


# --- item 11: bad points and limits at playback --------------------------------------------

@pytest.mark.parametrize(("value", "match"), [
    (math.nan, "points[2].y must be a whole number of steps, not nan"),
    (math.inf, "points[2].y must be a whole number of steps"),
    (12.5, "points[2].y must be a whole number of steps, not 12.5"),
    (10**6, "points[2].y = 1000000 steps (10000 deg) is outside the travel -180..180 deg"),
])
def test_bad_points_refused_naming_point_and_field(value: float, match: str) -> None:
    pts = np.array([[0, 0, 0, 0], [100, 200, 300, 0], [0, 0, 0, 0]], dtype=object)
    pts[2, 1] = value
    with pytest.raises(PlaybackError) as exc:
        validate_points(_job(), pts)
    assert match in str(exc.value), str(exc.value)


@pytest.mark.parametrize(("field", "value", "match"), [
    ("max_velocity", math.nan, "axes[1].max_velocity"),
    ("max_acceleration", -3.0, "axes[1].max_acceleration"),
    ("max_jerk", 0, "axes[1].max_jerk"),
    ("steps_per_unit", 0, "axes[1].steps_per_unit"),
])
def test_bad_job_limits_refused_naming_the_field(field: str, value: float, match: str) -> None:
    with pytest.raises(JobError, match=match.replace("[", r"\[").replace("]", r"\]")):
        _job(**{f"axes__1__{field}": value})


def test_limits_beyond_the_hardware_refused_at_configuration() -> None:
    """A velocity limit the core's VMAX format cannot hold stops configuration with an error
    naming the axis (no register was changed for that axis' limits)."""
    job = _job(axes__0__max_velocity=1e9)
    cfgs = axis_configs(job, {"step_len": 2, "step_space": 2, "dir_setup": 2, "dir_hold": 2})
    writes = []

    class Bus:
        async def read(self, addr: int) -> int:
            return 0

        async def write(self, addr: int, value: int) -> None:
            writes.append(addr)

        async def sleep(self, s: float) -> None:
            return None

    drv = MotionDriver(Bus())
    drv.info = CoreInfo(4, 50_000_000, 10, 256, (0, 1))
    with pytest.raises(DriverError, match=r"axes\[0\]\.max_rate_steps_s"):
        asyncio.run(drv.configure_axis(0, cfgs[0]))
    vmax0 = drv.regmap.by_name("AXIS0_VMAX").offset
    assert vmax0 not in writes


def test_velocity_beyond_the_pulse_timing_rate_refused() -> None:
    """50 kHz clock, 10 + 10 cycle pulses: at most 2,500 steps/s. A job allowing 90 deg/s at
    100 steps/deg (9,000 steps/s) must be refused before motion."""
    cfgs = axis_configs(_job(), {"step_len": 10, "step_space": 10, "dir_setup": 2,
                                 "dir_hold": 2})

    class Bus:
        async def read(self, addr: int) -> int:
            return 0

        async def write(self, addr: int, value: int) -> None:
            return None

        async def sleep(self, s: float) -> None:
            return None

    drv = MotionDriver(Bus())
    drv.info = CoreInfo(4, 50_000, 4, 256, (0, 1))
    with pytest.raises((DriverError, PlaybackError), match="step"):
        asyncio.run(drv.configure_axis(0, cfgs[0]))


def test_infeasible_paper_plan_is_reported_infeasible() -> None:
    """The paper's literal segment times are not C2 continuous: the checker must call them
    infeasible, which ``prepare`` turns into a refusal before motion."""
    results = plan_job(_job(), "baseline", "per-axis", show_progress=False)
    assert results, "no result"
    for r in results:
        if not r.continuous:
            assert not r.feasible, f"{r.axes}: discontinuous plan reported feasible"


# --- item 13: properties -------------------------------------------------------------------

AX, TL2 = 2, 5
T = 1 << TL2


@st.composite
def segment_streams(draw: st.DrawFn) -> tuple[dict[str, int], list[SegmentRecord]]:
    timing = {k: draw(st.integers(1, 5)) for k in ("step_len", "step_space", "dir_setup",
                                                  "dir_hold")}
    vlim = 1.5 * T / (timing["step_len"] + timing["step_space"])  # beyond the timing rate too
    n = draw(st.integers(1, 8))
    acc = [1 << (ACC_FRAC - 1)] * AX
    vel = [0.0] * AX
    recs = []
    for i in range(n):
        nt = draw(st.sampled_from([1, 2, 3, 5, 8, 13]))
        p0, d1, d2 = [], [], []
        for a in range(AX):
            v1 = draw(st.floats(-vlim, vlim, allow_nan=False))
            accel = max(-7.9, min(7.9, (v1 - vel[a]) / nt))  # inside the d2 format
            p0.append(acc[a] >> (ACC_FRAC - P0.frac))
            d1.append(D1.to_int(vel[a] + accel / 2))
            d2.append(D2.to_int(accel))
        rec = SegmentRecord(nt, i == n - 1, tuple(p0), tuple(d1), tuple(d2), (0,) * AX)
        for a in range(AX):
            acc[a] = ((rec.p0[a] << (ACC_FRAC - P0.frac)) + nt * (rec.d1[a] << 12)
                      + nt * (nt - 1) // 2 * (rec.d2[a] << 6))
            vel[a] = ((rec.d1[a] << 12) + (nt - 0.5) * (rec.d2[a] << 6)) / 2**ACC_FRAC
        recs.append(rec)
    return timing, recs


def timing_violations(rises: list[int], dirs: list[tuple[int, int]],
                      t: dict[str, int]) -> list[str]:
    """Independent check of one axis' edges (pulses are exactly step_len high)."""
    bad = []
    for r0, r1 in itertools.pairwise(rises):
        if r1 - r0 < t["step_len"] + t["step_space"]:
            bad.append(f"rises {r0}, {r1}: period < {t['step_len'] + t['step_space']}")
    for c, _ in dirs:
        before = [r for r in rises if r <= c]
        if before and c - (before[-1] + t["step_len"]) < t["dir_hold"]:
            bad.append(f"dir change {c}: hold {c - before[-1] - t['step_len']}")
        after = [r for r in rises if r > c]
        if after and after[0] - c < t["dir_setup"]:
            bad.append(f"dir change {c}: setup {after[0] - c}")
    return bad


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(segment_streams())
def test_model_random_streams_never_violate_timing(case) -> None:
    timing, recs = case
    m = DatapathModel(AX, TL2, 16)
    for a in range(AX):
        for k, v in timing.items():
            m.set_param(0, k, v, a)
        m.set_param(0, "vmax", VMAX.to_int(T / 2), a)
    c = m.push_records(1, pack(recs))
    m.strobe(c + 1, "start")
    ticks = sum(r.n_ticks for r in recs)
    m.run_until(c + (ticks + 8) * T + 40 * ticks * T)  # room for the timing-limited tail
    assert record_words(AX) * len(recs) == len(pack(recs))
    for a in range(AX):
        bad = timing_violations(m.step_edges(a), m.dir_edges(a), timing)
        assert not bad, f"axis {a}, timing {timing}: {bad[:4]}"


@settings(max_examples=12, deadline=None)
@given(st.lists(st.tuples(*[st.integers(-150, 150)] * 3, st.integers(-90, 90)),
                min_size=2, max_size=5, unique=True))
def test_random_waypoints_feasible_plans_hold_every_limit(points) -> None:
    doc = copy.deepcopy(SEED_DOC)
    doc.pop("paper", None)
    doc["waypoints"] = [{"x": x, "y": y, "z": z, "r": r} for x, y, z, r in points]
    doc["waypoints"][0]["kind"] = doc["waypoints"][-1]["kind"] = "stop"
    job = parse_job(doc, "random.toml")
    (res,) = plan_job(job, "optimal", "sync", show_progress=False)
    if not res.feasible:
        return
    tr = res.trajectory
    t = np.linspace(tr.breaks[0], tr.breaks[-1], 4001)
    for d, lim in ((1, job.vmax), (2, job.amax), (3, job.jmax)):
        peak = np.max(np.abs(tr.evaluate(t, d)), axis=0)
        assert np.all(peak <= lim * (1 + 1e-6) + 1e-9), (
            f"derivative {d}: peaks {peak} vs limits {lim}, points {points}")
    hit = tr.evaluate(tr.knot_times)
    err = np.max(np.abs(hit - np.asarray(points, dtype=float)))
    assert err < 1e-6, f"waypoint miss {err}, points {points}"
