"""``python -m sim.probe``: one block's area and timing, inputs really driven, bad specs refused."""

from __future__ import annotations

import re

import pytest
from amaranth.back import verilog

from sim.probe import ProbeWrapper, build_component, main


def test_every_input_of_the_block_is_driven_by_the_shift_register() -> None:
    dut = build_component("hdl.stepgen:StepGen()")
    w = ProbeWrapper(dut)
    text = verilog.convert(w, ports=[w.si, w.so], name="probe", emit_src=False)
    # an undriven input would be tied to a constant inside the DUT module
    tied = re.findall(r"assign (cmd|step_len|step_space|dir_setup|dir_hold|block) = \d+'[dh]0;",
                      text)
    assert not tied, f"inputs tied to 0: {tied}"
    assert "in_cmd" in text and "in_block" in text


@pytest.mark.parametrize(("spec", "message"), [
    ("StepGen()", "Block must look like 'hdl.stepgen:StepGen()', not 'StepGen()'"),
    ("hdl.nothing:X()", "Block module 'hdl.nothing' cannot be imported"),
    ("hdl.stepgen:Module()", "Block class must be a wiring.Component in hdl.stepgen"),
    ("hdl.inputs:InputConditioner(99)", "Block arguments '99' are not accepted"),
    ("hdl.inputs:InputConditioner(__import__('os'))", "are not accepted"),
])
def test_bad_block_specs_exit_2_naming_the_problem(spec, message, capsys) -> None:
    assert main([spec, "--no-ecp5"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err


def test_ice40_counts_of_a_small_block(tmp_path, capsys) -> None:
    assert main(["hdl.watchdog:Watchdog()", "--no-ecp5", "--ice40", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    m = re.search(r"iCE40 HX8K: (\d+) SB_LUT4, (\d+) FF, (\d+) SB_CARRY, (\d+) logic cells", out)
    assert m, out
    luts, ffs, _, cells = map(int, m.groups())
    # the watchdog has a counter and a compare: some tens of LUTs, its FFs plus the chain's
    assert 10 < luts < 500 and ffs > 32 and cells >= max(luts, ffs), out
