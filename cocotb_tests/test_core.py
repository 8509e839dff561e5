"""pytest wrapper: the whole MotionCore under cocotb (Icarus by default, SIM=verilator too)."""

from __future__ import annotations

import pytest

from hdl.top import MotionCore
from sim.runner import run_cocotb


@pytest.mark.parametrize(("clk_hz", "tick_log2", "fifo_depth"), [(1_000_000, 6, 32)])
def test_core(clk_hz: int, tick_log2: int, fifo_depth: int) -> None:
    core = MotionCore(clk_hz=clk_hz, tick_log2=tick_log2, fifo_depth=fifo_depth)
    run_cocotb(
        f"core_t{tick_log2}_f{fifo_depth}", core, "cocotb_tests.core_tb",
        hdl_clock_ns=round(1e9 / clk_hz),
        extra_env={"PM_CLK_HZ": str(clk_hz), "PM_TICK_LOG2": str(tick_log2),
                   "PM_FIFO_DEPTH": str(fifo_depth)},
    )
