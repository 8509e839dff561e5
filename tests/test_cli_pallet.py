"""``packmotion pallet`` and sw.pallet_job: per-box cycles planned with baseline and optimal,
limits and travel held, the pattern from defaults / a [pallet] file / options, exit 2 on bad
input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.cli import main
from sw.bounds import rest_to_rest_vaj
from sw.job import load_job
from sw.pallet import PalletError
from sw.pallet_job import cycle_moves, load_pallet_table, pallet_for_job, position_range
from sw.trajectory import PiecewiseCubic

REPO = Path(__file__).resolve().parent.parent
SEED = REPO / "sim" / "jobs" / "seed.toml"
SMALL = ["--rows", "2", "--columns", "1", "--layers", "2", "--box-size", "40", "20", "25"]


def _json(capsys: pytest.CaptureFixture[str], argv: list[str]) -> dict:
    assert main(["pallet", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_small_pattern_every_box_within_limits_and_optimal_never_slower(capsys) -> None:
    out = _json(capsys, [*SMALL, "--gripper-s", "0.25"])
    assert out["n_boxes"] == 4 and set(out["methods"]) == {"baseline", "optimal"}, out.keys()
    seed = load_job(SEED)
    z = seed.axes[2]
    # The first move is z straight down by the approach height (50): never faster than the
    # rest-to-rest bound of the z axis alone.
    t_min = rest_to_rest_vaj(50.0, z.max_velocity, z.max_acceleration, z.max_jerk)
    for m, res in out["methods"].items():
        boxes = res["boxes"]
        assert [b["box"] for b in boxes] == [0, 1, 2, 3], boxes
        for b in boxes:
            assert b["feasible"] and max(b["max_ratio"].values()) <= 1 + 1e-6, (m, b)
            assert len(b["move_s"]) == 3 and b["move_s"][0] >= t_min - 1e-9, (m, b, t_min)
            assert b["cycle_s"] == pytest.approx(sum(b["move_s"]) + 0.5, abs=1e-9), (m, b)
        assert len({b["move_s"][0] for b in boxes}) == 1, f"{m}: pick moves differ: {boxes}"
        total = sum(b["cycle_s"] for b in boxes)
        assert res["boxes_per_hour"] == pytest.approx(3600 * 4 / total, rel=1e-12), res
    for base, opt in zip(out["methods"]["baseline"]["boxes"], out["methods"]["optimal"]["boxes"],
                         strict=True):
        assert opt["cycle_s"] <= base["cycle_s"] + 1e-6, (base, opt)


def test_segments_are_whole_ticks_and_the_gripper_adds_two_actions(capsys) -> None:
    a = _json(capsys, [*SMALL, "--tick-hz", "1000", "--gripper-s", "0", "--methods", "baseline"])
    b = _json(capsys, [*SMALL, "--tick-hz", "1000", "--gripper-s", "1.5",
                       "--methods", "baseline"])
    for x, y in zip(a["methods"]["baseline"]["boxes"], b["methods"]["baseline"]["boxes"],
                    strict=True):
        ticks = [s * 1000 for s in x["move_s"]]
        assert all(abs(t - round(t)) < 1e-6 for t in ticks), ticks
        assert y["cycle_s"] - x["cycle_s"] == pytest.approx(3.0, abs=1e-9), (x, y)


def test_default_pattern_table(capsys) -> None:
    assert main(["pallet"]) == 0
    text = capsys.readouterr().out
    assert "4 rows x 3 columns x 2 layers = 24 boxes" in text, text
    lines = text.splitlines()
    assert len([ln for ln in lines if ln.split() and ln.split()[0].isdigit()]) == 24, text
    summary = {ln.split()[0]: float(ln.split()[3]) for ln in lines
               if ln.split() and ln.split()[0] in ("baseline", "optimal")}
    assert summary["optimal"] > summary["baseline"] > 0, summary
    assert "throughput optimal vs baseline: +" in text, text


def test_pattern_file_then_options(capsys, tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_text("[pallet]\nrows = 1\ncolumns = 2\nlayers = 1\nbox_size = [40, 30, 25]\n"
                 "gap = 5.0\n")
    out = _json(capsys, ["--pattern", str(f), "--methods", "baseline"])
    assert out["n_boxes"] == 2 and out["pattern"]["gap"] == 5.0, out["pattern"]
    out = _json(capsys, ["--pattern", str(f), "--layers", "3", "--methods", "baseline"])
    assert out["n_boxes"] == 6 and out["pattern"]["columns"] == 2, out["pattern"]


def _fails(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    try:
        code = main(["pallet", *argv])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    assert code == 2, argv
    return capsys.readouterr().err


@pytest.mark.parametrize(("argv", "needle"), [
    (["--rows", "0"], "argument --rows: must be an integer in 1..1000, not '0'"),
    (["--layers", "two"], "argument --layers: must be an integer in 1..1000, not 'two'"),
    (["--box-size", "40", "-1", "25"], "argument --box-size: must be a positive number"),
    (["--gripper-s", "-0.1"], "argument --gripper-s: must be a non-negative number"),
    (["--methods", "baseline,fast"], "argument --methods: must be a comma-separated list"),
    (["--approach-height", "20"], "--approach-height: Approach height must exceed the box "
                                  "height 25.0"),
    (["--pick", "500", "0", "0", "0"], "--pick, --approach-height: Box 0 (layer 0, row 0, "
                                       "column 0) pick waypoint: x = 500.0 is outside the "
                                       "travel range -180.0..180.0"),
    (["--origin", "100", "-60", "-100"], "--origin, --box-size, --rows, --columns, --layers, "
                                         "--approach-height: Box 2 "),
])
def test_bad_arguments_exit_2_naming_the_argument(capsys, argv: list[str], needle: str) -> None:
    err = _fails(capsys, argv)
    assert needle in err and "Traceback" not in err, err


def test_bad_pattern_file_and_job(capsys, tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_text("[pallet]\nrows = 2\nlayer = 3\n")
    err = _fails(capsys, ["--pattern", str(f)])
    assert "pallet.layer is not a pallet key" in err, err
    f.write_text("[job]\nname = 'x'\n")
    assert "must hold exactly one [pallet] table" in _fails(capsys, ["--pattern", str(f)])
    err = _fails(capsys, ["--pattern", str(tmp_path / "missing.toml")])
    assert "cannot read the pallet file" in err, err
    err = _fails(capsys, [str(tmp_path / "nojob.toml")])
    assert "cannot read the job file" in err, err


def test_subprocess_exit_status_and_no_traceback() -> None:
    r = subprocess.run([sys.executable, "-m", "sim.cli", "pallet", "--columns", "-3"],
                       capture_output=True, text=True, cwd=REPO, timeout=120)
    assert r.returncode == 2 and "--columns" in r.stderr and "Traceback" not in r.stderr, r


def test_pallet_for_job_refuses_other_axes_and_keys() -> None:
    seed = load_job(SEED)
    with pytest.raises(PalletError, match="height is not a pallet key"):
        pallet_for_job(seed, {"height": 3})
    renamed = type(seed)(seed.name, seed.source, "", tuple(reversed(seed.axes)), seed.program)
    with pytest.raises(PalletError, match=r"needs the axes \['x', 'y', 'z', 'r'\]"):
        pallet_for_job(renamed)


def test_cycle_moves_follow_the_pattern_waypoints() -> None:
    p = pallet_for_job(load_job(SEED), {"rows": 1, "columns": 1, "layers": 1})
    (down, carry, back) = cycle_moves(p, 0)
    # By hand from the defaults: pick (-120, 0, 0, 0), approach 50, box 40 x 30 x 25 on the
    # corner (20, -60, -100): centre (40, -45), top z -75.
    assert down[0].tolist() == [[-120, 0, 50, 0], [-120, 0, 0, 0]] and down[1] == ("stop",) * 2
    assert carry[0].tolist() == [[-120, 0, 0, 0], [-120, 0, 50, 0], [40, -45, -25, 0],
                                 [40, -45, -75, 0]], carry[0]
    assert carry[1] == ("stop", "via", "via", "stop")
    assert back[0].tolist() == [[40, -45, -75, 0], [40, -45, -25, 0], [-120, 0, 50, 0]]


def test_position_range_is_exact_against_dense_sampling() -> None:
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(3)
    breaks = np.array([0.0, 0.7, 1.5, 2.0, 2.2, 3.0])
    spline = CubicSpline(breaks, rng.normal(size=(6, 2)))  # continuous, interior extrema
    traj = PiecewiseCubic(breaks, spline.c, breaks)
    lo, hi = position_range(traj)
    t = np.linspace(0, 3.0, 300_001)
    p = np.asarray(traj.evaluate(t, 0))
    assert np.all(lo <= p.min(axis=0) + 1e-12) and np.all(hi >= p.max(axis=0) - 1e-12), (lo, hi)
    assert np.allclose(lo, p.min(axis=0), atol=1e-8) and np.allclose(hi, p.max(axis=0),
                                                                      atol=1e-8), (lo, hi)


def test_load_pallet_table_keeps_values_for_the_pattern(tmp_path: Path) -> None:
    f = tmp_path / "p.toml"
    f.write_text("[pallet]\nrows = 3\npick = [-100, 10, 0, 0]\nrotate_alternate_layers = false\n")
    assert load_pallet_table(f) == {"rows": 3, "pick": (-100, 10, 0, 0),
                                    "rotate_alternate_layers": False}
