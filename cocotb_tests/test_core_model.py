"""pytest wrapper: the MotionCore RTL against the full-core golden model, edge- and read-exact
(Icarus by default, ``SIM=verilator`` too), at three parameter settings: the third builds the
area-first blocks (``area_first=1``, the iCE40 build's), which must keep every cycle of the
same model."""

from __future__ import annotations

import json

import pytest

from hdl.top import MotionCore
from sim.runner import BUILD_ROOT, run_cocotb, simulator

SETTINGS = [
    # clk_hz, tick_log2, fifo_depth, segments, position jumps (pulse-timing waits), area_first
    (1_000_000, 6, 32, 200, False, 0),
    (1_000_000, 5, 16, 200, True, 0),
    (1_000_000, 7, 16, 100, True, 1),  # 2**7 > 4 axes * 16 sequential ramp cycles
]


def _run(name: str, clk_hz: int, tick_log2: int, fifo_depth: int, env: dict[str, str],
         area_first: int = 0, **kwargs: object) -> None:
    """The core at one setting against ``cocotb_tests.core_model_tb`` on the Verilog clock."""
    core = MotionCore(clk_hz=clk_hz, tick_log2=tick_log2, fifo_depth=fifo_depth,
                      area_first=area_first)
    run_cocotb(
        name, core, "cocotb_tests.core_model_tb", hdl_clock_ns=round(1e9 / clk_hz),
        extra_env={"PM_CLK_HZ": str(clk_hz), "PM_TICK_LOG2": str(tick_log2),
                   "PM_FIFO_DEPTH": str(fifo_depth), "PM_AREA_FIRST": str(area_first), **env},
        **kwargs,
    )


@pytest.mark.parametrize(("clk_hz", "tick_log2", "fifo_depth", "segments", "jumps", "area_first"),
                         SETTINGS)
def test_core_model(clk_hz: int, tick_log2: int, fifo_depth: int, segments: int,
                    jumps: bool, area_first: int) -> None:
    name = f"core_model_t{tick_log2}_f{fifo_depth}_j{int(jumps)}" + ("_area" if area_first else "")
    figures = BUILD_ROOT / f"{name}_{simulator()}.json"
    figures.unlink(missing_ok=True)
    _run(name, clk_hz, tick_log2, fifo_depth,
         {"PM_N_SEGMENTS": str(segments), "PM_JUMPS": str(int(jumps)),
          "PM_FIGURES": str(figures)}, area_first=area_first)
    got = json.loads(figures.read_text())
    print(f"RTL vs model: {got}")
    assert got["edge_mismatches"] == 0 and got["read_mismatches"] == 0, got
    assert got["edges_compared"] > 1000, got


def test_bus_timing_on_verilator() -> None:
    """The bus timing test on Verilator too, on the Verilog clock wrapper: there cocotb sees
    each edge after the registers have moved, and a slave whose handshake relies on the other
    order hangs (a skid-buffered slave did, while every Icarus test passed)."""
    _run("core_model_bus_timing", *SETTINGS[0][:3], {}, testcase="bus_timing", sim="verilator")
