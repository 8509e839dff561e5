"""``sim.runner.for_simulation``: Yosys Verilog whose combinational blocks all run at time 0."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from amaranth import Module, Mux, Signal
from amaranth.back import verilog
from amaranth.lib import wiring
from amaranth.lib.wiring import Out

from sim.runner import for_simulation


class _RegisterMux(wiring.Component):
    """A multiplexer whose select and data are registers that keep their initial values: no
    input of its ``always @*`` block ever changes."""

    def __init__(self) -> None:
        super().__init__({"o": Out(8)})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        sel, a, b = Signal(init=1), Signal(8, init=0x5A), Signal(8, init=0x33)
        m.d.sync += [sel.eq(sel), a.eq(a), b.eq(b)]
        with m.If(sel):
            m.d.comb += self.o.eq(a)
        with m.Else():
            m.d.comb += self.o.eq(Mux(a[0], b, a))
        return m


_TB = """
module tb;
  reg clk = 0, rst = 0;
  wire [7:0] o;
  top dut(.clk(clk), .rst(rst), .o(o));
  initial begin
    #1 clk = 1; #1 clk = 0; #1 clk = 1; #1 clk = 0;
    $display("%b", o);
    $finish;
  end
endmodule
"""


def _icarus(tmp_path: Path, text: str) -> str:
    (tmp_path / "top.v").write_text(text)
    (tmp_path / "tb.v").write_text(_TB)
    subprocess.run(["iverilog", "-g2012", "-o", "tb.vvp", "tb.v", "top.v"], cwd=tmp_path,
                   check=True, capture_output=True)
    run = subprocess.run(["vvp", "-n", "tb.vvp"], cwd=tmp_path, check=True,
                         capture_output=True, text=True)
    return run.stdout.split()[0]


@pytest.mark.skipif(shutil.which("iverilog") is None, reason="Icarus Verilog not installed")
def test_blocks_whose_inputs_never_change_still_drive_their_outputs(tmp_path: Path) -> None:
    text = verilog.convert(_RegisterMux(), name="top", emit_src=False)
    assert "dump_module" in text  # the trigger Yosys relies on is there
    # as Yosys writes it, Icarus in SystemVerilog mode never runs the block: o stays X
    assert _icarus(tmp_path, text) == "x" * 8
    assert _icarus(tmp_path, for_simulation(text)) == f"{0x5A:08b}"
