"""The committed generated register docs must equal what ``sim.gen_regmap`` produces now."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from sim.gen_regmap import OUTPUTS, main, render
from sw.regmap import REGMAP

DOCS = Path(__file__).resolve().parent.parent / "docs"


@pytest.mark.parametrize("name", OUTPUTS)
def test_generated_file_is_fresh(name: str) -> None:
    path = DOCS / name
    assert path.exists(), f"{path} missing: run `make regmap` and commit it"
    assert path.read_text() == render()[name], f"{path} is stale: run `make regmap` and commit"


def test_check_mode_reports_stale_and_fresh(tmp_path: Path) -> None:
    assert main(["--out", str(tmp_path), "--check"]) == 1, "empty folder must count as stale"
    assert main(["--out", str(tmp_path)]) == 0
    assert main(["--out", str(tmp_path), "--check"]) == 0
    (tmp_path / "regmap.md").write_text("edited by hand\n")
    assert main(["--out", str(tmp_path), "--check"]) == 1


def test_json_round_trips_the_map() -> None:
    data = json.loads(render()["regmap.json"])
    assert len(data["registers"]) == len(REGMAP)
    by_name = {r["name"]: r for r in data["registers"]}
    assert by_name["ID"]["reset"] == 0x504B4D43
    assert by_name["AXIS2_STEP_LEN"]["offset"] == 0x100 + 2 * 0x80 + 0x0C
    assert {w["name"] for w in data["wide"]} >= {"TICKS", "AXIS3_VEL"}


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_c_header_compiles_and_agrees_with_the_map(tmp_path: Path) -> None:
    header = tmp_path / "packmotion_regs.h"
    header.write_text(render()["packmotion_regs.h"])
    checks = {
        "PKM_ID_RESET": REGMAP.by_name("ID").reset,
        "PKM_FAULT_OFFSET": REGMAP.by_name("FAULT").offset,
        "PKM_AXIS_POS(3)": REGMAP.by_name("AXIS3_POS").offset,
        "PKM_AXIS_VEL_HI(1)": REGMAP.by_name("AXIS1_VEL_HI").offset,
        "PKM_AXIS_DIR_HOLD_RESET": 20,
        "PKM_INPUTS_LIMIT_MAX_MASK": REGMAP.by_name("INPUTS").field("limit_max").mask,
        "PKM_STATUS_STATE_STOPPING": 3,
        "PKM_GET(0x30u, PKM_STATUS_FIFO_FULL)": 0,
        "PKM_SET(PKM_CTRL_ABORT, 1)": 4,
    }
    body = "\n".join(f'printf("%lu\\n", (unsigned long)({expr}));' for expr in checks)
    src = tmp_path / "check.c"
    src.write_text(f'#include <stdio.h>\n#include "packmotion_regs.h"\n'
                   f"int main(void) {{ {body} return 0; }}\n")
    exe = tmp_path / "check"
    subprocess.run(["cc", "-Wall", "-Werror", "-o", str(exe), str(src)], check=True)
    got = [int(line) for line in subprocess.run([str(exe)], capture_output=True, text=True,
                                                check=True).stdout.split()]
    wrong = {e: (g, w) for (e, w), g in zip(checks.items(), got, strict=True) if g != w}
    assert not wrong, f"C header disagrees (got, want): {wrong}"
