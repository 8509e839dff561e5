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


@pytest.mark.parametrize("seeds", ["0", "51"])
def test_seed_count_out_of_range_is_a_clear_error(tmp_path: Path, seeds: str,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--seeds", seeds, "--out", str(tmp_path / "out")]) == 2
    assert f"--seeds {seeds}: must be 1..50" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
