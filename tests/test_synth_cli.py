"""``python -m sim.synth`` argument errors (the synthesis itself runs in ``make synth``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.synth import main


def test_missing_verilog_file_is_a_clear_error(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "motion_core.v"
    assert main(["--verilog", str(missing), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"--verilog {missing}: no such file" in err
    assert not (tmp_path / "out").exists()  # nothing written


@pytest.mark.parametrize(("flag", "value", "allowed"), [
    ("--seeds", "0", "1..50"), ("--seeds", "51", "1..50"),
    ("--jobs", "0", "1..64"), ("--jobs", "65", "1..64"),
    ("--pnr-minutes", "0", "0.1..1440"), ("--pnr-minutes", "2000", "0.1..1440"),
])
def test_count_out_of_range_is_a_clear_error(tmp_path: Path, flag: str, value: str, allowed: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main([flag, value, "--out", str(tmp_path / "out")]) == 2
    assert f"{flag} {value}: must be {allowed}" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
