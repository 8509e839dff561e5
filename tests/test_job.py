"""The job format: the paper's case loads as published; bad input names file, field and value."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from sw.job import JobError, load_job, parse_job
from sw.plan.optimal import plan_optimal
from sw.plan.problem import PlanProblem
from tests.plan_case import AMAX, JMAX, T_STAR_SYNC, VMAX, WAYPOINTS_DEG

SEED = Path(__file__).resolve().parent.parent / "sim" / "jobs" / "seed.toml"


def test_seed_job_has_the_papers_data() -> None:
    job = load_job(SEED)
    assert job.axis_names == ["x", "y", "z", "r"]
    assert np.array_equal(job.program.waypoints[:, :3], WAYPOINTS_DEG)
    assert np.array_equal(job.vmax[:3], VMAX)
    assert np.array_equal(job.amax[:3], AMAX)
    assert np.array_equal(job.jmax[:3], JMAX)
    assert [a.steps_per_unit for a in job.axes[:3]] == [100, 100, 100]
    assert job.program.kinds == ("stop",) + ("via",) * 6 + ("stop",)
    assert all(a.unit == "deg" for a in job.axes)
    assert len(job.paper) == 9
    stated = {(r.axis, r.method): r.stated_total_s for r in job.paper}
    assert stated[("x", 1)] == 14.095 and stated[("x", 3)] == 7.0012 and stated[("z", 3)] == 8.2976
    x1 = next(r for r in job.paper if (r.axis, r.method) == ("x", 1))
    assert math.fsum(x1.segment_s) == pytest.approx(14.495)  # the paper's own sum is wrong


def test_rotation_axis_does_not_bind() -> None:
    job = load_job(SEED)
    q = job.program.waypoints
    p4 = PlanProblem(q, job.vmax, job.amax, job.jmax)
    p3 = PlanProblem(q[:, :3], job.vmax[:3], job.amax[:3], job.jmax[:3])
    h4 = plan_optimal(p4).durations
    h3 = plan_optimal(p3).durations
    t4 = float(p4.feasible_total(h4[None])[0])
    t3 = float(p3.feasible_total(h3[None])[0])
    assert t4 == pytest.approx(t3, rel=1e-6), (t4, t3)
    assert t4 == pytest.approx(T_STAR_SYNC, abs=1e-4), t4
    h = h4 * p4.scale(h4[None])[0]
    r_axis = p4.ratios(h[None])[0, 3]
    assert r_axis.max() < 0.5, f"r ratios at the optimum {r_axis}"


def _seed_data() -> dict:
    return tomllib.loads(SEED.read_text())


def _mutated(mutate) -> dict:
    data = _seed_data()
    mutate(data)
    return data


def _set(path: list, value):
    def mutate(d):
        for p in path[:-1]:
            d = d[p]
        d[path[-1]] = value

    return mutate


def _delete(path: list):
    def mutate(d):
        for p in path[:-1]:
            d = d[p]
        del d[path[-1]]

    return mutate


BAD_CASES = [
    # (mutation, field named in the message, fragment of the value / allowed part)
    (_set(["axes", 1, "max_velocity"], float("nan")), "axes[1].max_velocity", "nan"),
    (_set(["axes", 0, "max_jerk"], float("inf")), "axes[0].max_jerk", "inf"),
    (_set(["axes", 2, "max_acceleration"], 0), "axes[2].max_acceleration", "positive"),
    (_set(["axes", 2, "max_acceleration"], -3.0), "axes[2].max_acceleration", "-3.0"),
    (_set(["axes", 0, "steps_per_unit"], "100"), "axes[0].steps_per_unit", "'100'"),
    (_set(["axes", 0, "max_velocity"], True), "axes[0].max_velocity", "True"),
    (_set(["waypoints", 3, "z"], float("nan")), "waypoints[3].z", "nan"),
    (_set(["waypoints", 3, "z"], 400.0), "waypoints[3].z", "travel range"),
    (_set(["waypoints", 2, "kind"], "pause"), "waypoints[2].kind", "stop, via"),
    (_set(["waypoints", 0, "kind"], "via"), "waypoints[0].kind", "'via'"),
    (_delete(["waypoints", 5, "y"]), "waypoints[5].y", "missing"),
    (_set(["waypoints", 5, "w"], 1.0), "waypoints[5].w", "unknown key"),
    (_set(["axes", 1, "colour"], "red"), "axes[1].colour", "unknown key"),
    (_set(["planner", "method"], "annealing"), "planner.method", "'annealing'"),
    (_set(["planner", "budget"], 0), "planner.budget", "integer ≥ 1"),
    (_set(["planner", "seed"], 1.5), "planner.seed", "1.5"),
    (_set(["planner", "mode"], "async"), "planner.mode", "sync, per-axis"),
    (_set(["waypoints"], [{"x": 0, "y": 0, "z": 0, "r": 0}]), "waypoints", "at least 2"),
    (_set(["axes", 3, "name"], "x"), "axes[3].name", "unique"),
    (_set(["axes", 0, "travel_max"], -500), "axes[0].travel_max", "greater than travel_min"),
    (_set(["extra"], 1), "extra", "unknown key"),
    (_set(["paper", "times", 0, "segment_s"], [1.0, 2.0]), "paper.times[0].segment_s", "7"),
]


@pytest.mark.parametrize(("mutate", "fld", "fragment"), BAD_CASES,
                         ids=[c[1] + ":" + c[2] for c in BAD_CASES])
def test_bad_input_names_file_field_value(mutate, fld: str, fragment: str) -> None:
    with pytest.raises(JobError) as info:
        parse_job(_mutated(mutate), "jobs/bad.toml")
    msg = str(info.value)
    assert msg.startswith("jobs/bad.toml: "), msg
    assert fld in msg, f"field {fld!r} not in {msg!r}"
    assert fragment in msg, f"{fragment!r} not in {msg!r}"


def test_unreadable_and_invalid_toml(tmp_path: Path) -> None:
    with pytest.raises(JobError, match="cannot read"):
        load_job(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[axes]\nname = 'x'\n")
    with pytest.raises(JobError, match=r"bad\.toml: not valid TOML"):
        load_job(bad)
    nan_file = tmp_path / "nan.toml"
    nan_file.write_text(SEED.read_text().replace("max_velocity = 85", "max_velocity = nan"))
    with pytest.raises(JobError, match=r"nan\.toml: axes\[1\]\.max_velocity must be a finite"):
        load_job(nan_file)


def test_defaults_and_kinds() -> None:
    data = _seed_data()
    del data["planner"]
    data["waypoints"][3]["kind"] = "stop"
    del data["waypoints"][0]["kind"]
    job = parse_job(data, "x.toml")
    assert job.planner.method == "optimal" and job.planner.budget == 20000
    assert job.program.kinds[0] == "stop" and job.program.kinds[3] == "stop"
    assert job.program.kinds[1] == "via"


def test_a_program_that_never_moves_is_refused() -> None:
    data = _seed_data()
    for point in data["waypoints"]:
        point.update(x=1.0, y=2.0, z=3.0, r=4.0)
    with pytest.raises(JobError, match=r"still\.toml: waypoints must be a program that moves"):
        parse_job(data, "still.toml")


def test_per_axis_skips_an_axis_that_never_moves() -> None:
    from sw.plan.run import problems_for

    data = _seed_data()
    for point in data["waypoints"]:
        point["r"] = 5.0
    job = parse_job(data, "fixed_r.toml")
    names = [p.axis_names for p in problems_for(job, "per-axis", "bspline", None)]
    assert names == [["x"], ["y"], ["z"]], names
