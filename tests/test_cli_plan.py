"""``packmotion plan`` / ``paper``: JSON shape, per-axis layout, plots, exit 2 on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sim.cli import main
from tests.plan_case import T_STAR_AXIS, T_STAR_SYNC

REPO = Path(__file__).resolve().parent.parent


def _json(capsys, argv: list[str]) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_plan_json_sync(capsys) -> None:
    out = _json(capsys, ["plan", "--method", "optimal", "--json"])
    assert out["method"] == "optimal" and out["mode"] == "sync" and out["model"] == "bspline"
    assert out["job"].endswith("seed.toml")
    (res,) = out["results"]
    assert set(res) >= {"axes", "segment_s", "total_s", "feasible", "max_ratio", "lower_bound_s",
                        "evaluations", "wall_s"}
    assert res["axes"] == ["x", "y", "z", "r"] and len(res["segment_s"]) == 7
    assert res["feasible"] is True
    assert res["total_s"] <= 1.0005 * T_STAR_SYNC, res["total_s"]
    assert res["total_s"] >= res["lower_bound_s"]
    assert max(res["max_ratio"].values()) <= 1 + 1e-6, res["max_ratio"]


def test_plan_json_per_axis(capsys) -> None:
    out = _json(capsys, ["plan", "--method", "optimal", "--mode", "per-axis", "--json"])
    results = out["results"]
    assert [r["axes"] for r in results] == [["x"], ["y"], ["z"], ["r"]]
    for r, target in zip(results, T_STAR_AXIS, strict=False):
        assert r["total_s"] <= 1.0005 * target, (r["axes"], r["total_s"], target)


def test_plan_tick_alignment(capsys) -> None:
    out = _json(capsys, ["plan", "--method", "optimal", "--tick-hz", "250", "--json"])
    (res,) = out["results"]
    ticks = [h * 250 for h in res["segment_s"]]
    assert all(abs(t - round(t)) < 1e-6 for t in ticks), ticks
    assert res["feasible"] and res["total_s"] <= T_STAR_SYNC + 7 / 250 + 0.01, res["total_s"]


def test_plan_table_and_plots(capsys, tmp_path: Path) -> None:
    assert main(["plan", "--method", "baseline", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "baseline" in text and "x,y,z,r" in text
    png = tmp_path / "kinematics_baseline_sync.png"
    assert png.stat().st_size > 10_000, png
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_paper_json(capsys) -> None:
    out = _json(capsys, ["paper", "--json"])
    rows = {(r["axis"], r["method"]): r for r in out["rows"]}
    assert len(rows) == 9
    x1 = rows[("x", 1)]
    assert x1["row_sum_s"] == pytest.approx(14.495) and x1["sum_matches_stated"] is False
    assert rows[("y", 1)]["sum_matches_stated"] is True
    x3 = rows[("x", 3)]
    # 110 deg in 0.3512 s: 313 deg/s against 90
    assert x3["worst_avg_speed"] == pytest.approx(110 / 0.3512) and x3["worst_avg_segment"] == 6
    assert x3["feasible"] is False and x3["stated_below_bound"] is True
    assert all(not r["feasible"] for r in rows.values())


def test_bad_job_exits_2_with_message(capsys, tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    seed = (REPO / "sim/jobs/seed.toml").read_text()
    bad.write_text(seed.replace("max_jerk = 45", "max_jerk = -1"))
    assert main(["plan", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "axes[2].max_jerk" in err and "-1" in err, err
    with pytest.raises(SystemExit) as info:
        main(["plan", "--budget", "0"])
    assert info.value.code == 2
    assert "--budget" in capsys.readouterr().err


def test_console_script_exits_2_without_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "sim.cli", "plan", str(tmp_path / "nope.toml")],
        capture_output=True, text=True, cwd=REPO, timeout=60,
    )
    assert proc.returncode == 2, proc
    assert "Traceback" not in proc.stderr and "nope.toml" in proc.stderr, proc.stderr


def test_paper_table_text(capsys) -> None:
    assert main(["paper"]) == 0
    lines = capsys.readouterr().out.splitlines()
    x3 = next(line for line in lines if line.startswith("x    3"))
    # row sum 7.8112 against the stated 7.0012, infeasible, 313.2 deg/s in segment 6
    assert "7.8112" in x3 and "7.0012" in x3 and "313.2/90 (seg 6)" in x3, x3
    assert x3.split()[4] == "NO" and x3.split()[8] == "NO", x3  # sum mismatch, infeasible


def test_paper_needs_a_paper_section(capsys, tmp_path: Path) -> None:
    text = (REPO / "sim/jobs/seed.toml").read_text()
    job = tmp_path / "nopaper.toml"
    job.write_text(text[: text.index("[paper]")])
    assert main(["paper", str(job)]) == 2
    assert "no [paper] section" in capsys.readouterr().err


def test_plan_reports_the_jerk_bound(capsys) -> None:
    """The issue's 14.043 s (the slowest joint's own bound) beside a sync result, in JSON and
    in the table."""
    out = _json(capsys, ["plan", "--method", "optimal", "--json"])
    (res,) = out["results"]
    assert set(res["bounds_s"]) == {"distance", "reversal", "stop", "jerk"}, res["bounds_s"]
    assert res["bounds_s"]["jerk"] == pytest.approx(14.043, abs=5e-4), res["bounds_s"]
    assert res["lower_bound_s"] == pytest.approx(14.043, abs=5e-4), res
    assert res["bounds_s"]["reversal"] == pytest.approx(11.18, abs=0.01), res["bounds_s"]
    assert main(["plan", "--method", "optimal"]) == 0
    text = capsys.readouterr().out
    assert "jerk 14.0429" in text and "reversal 11.1807" in text, text


def test_compare_jerk_optimal_json_and_plot(capsys, tmp_path: Path) -> None:
    out = _json(capsys, ["plan", "--method", "optimal", "--compare-jerk-optimal", "--out",
                         str(tmp_path), "--json"])
    (spline,) = out["results"]
    assert out["compare"]["method"] == "jerk-optimal", out["compare"]
    (jerk,) = out["compare"]["results"]
    assert spline["feasible"] and jerk["feasible"], (spline, jerk)
    assert spline["total_s"] <= 1.0005 * T_STAR_SYNC, spline["total_s"]
    assert jerk["total_s"] <= 15.25, jerk["total_s"]  # the sync target (4 axes)
    for r in (spline, jerk):
        for name, bound in r["bounds_s"].items():
            assert r["total_s"] >= bound, (name, r["total_s"], bound)
    png = tmp_path / "compare_sync.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 50_000, png
    assert (tmp_path / "kinematics_optimal_sync.png").exists()


def test_compare_jerk_optimal_needs_a_compared_method(capsys) -> None:
    assert main(["plan", "--method", "baseline", "--compare-jerk-optimal"]) == 2
    err = capsys.readouterr().err
    assert "--compare-jerk-optimal" in err and "'baseline'" in err, err


def test_bench_beyond_one_case(tmp_path: Path) -> None:
    """``bench/beyond.py`` on z alone, through its subprocess worker: the row, the JSON file
    and the Markdown table, against the paper's and the issue's numbers."""
    from bench.beyond import run

    data = run(tmp_path, cases=("z",))
    saved = json.loads((tmp_path / "beyond.json").read_text())
    assert saved["rows"] == data["rows"] and not saved["failed"], saved
    (row,) = saved["rows"]
    assert row["axes"] == ["z"] and row["paper_method3_stated_s"] == 8.2976, row
    assert row["optimal"]["total_s"] <= 1.0005 * T_STAR_AXIS[2], row["optimal"]
    assert row["jerk-optimal"]["total_s"] <= 1.002 * 14.064, row["jerk-optimal"]
    assert row["optimal"]["feasible"] and row["jerk-optimal"]["feasible"], row
    assert row["bounds_s"]["jerk"] == pytest.approx(14.043, abs=5e-4), row["bounds_s"]
    for m in ("optimal", "jerk-optimal"):
        for name, bound in row["bounds_s"].items():
            assert row[m]["total_s"] >= bound, (m, name, row[m]["total_s"], bound)
    # the paper's stated method-3 total lies below the bound: no controller can reach it
    assert row["paper_method3_stated_s"] < row["lower_bound_s"], row


def test_bench_beyond_markdown_table() -> None:
    from bench.beyond import markdown_table

    row = {"case": "sync", "axes": ["x", "y", "z"], "paper_method3_stated_s": None,
           "optimal": {"total_s": 17.6, "feasible": True, "wall_s": 0.1},
           "jerk-optimal": {"total_s": 15.0, "feasible": False, "wall_s": 3.0},
           "bounds_s": {"distance": 5.0, "reversal": 11.0, "stop": 11.0, "jerk": 14.0},
           "lower_bound_s": 14.0}
    lines = markdown_table({"seed": 1, "rows": [row]}).splitlines()
    assert lines[0].startswith("| case | paper m3 stated | spline optimal | jerk-optimal"), lines
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[:5] == ["sync (x,y,z)", "–", "17.6000", "**15.0000**", "0.852"], cells
    assert cells[5:10] == ["5.0000", "11.0000", "11.0000", "14.0000", "1.000000"], cells
    assert cells[10] == "yes / NO", cells
