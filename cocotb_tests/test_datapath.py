"""pytest entry for the motion datapath cocotb testbench (``cocotb_tests.datapath_tb``).

Runs at two (tick_log2, fifo_depth) settings to show the design is generic in both; the slow
variant streams more segments.
"""

from __future__ import annotations

import pytest

from hdl.datapath import MotionDatapath
from sim.runner import run_cocotb

SETTINGS = [(6, 16), (5, 4)]


@pytest.mark.parametrize(("tick_log2", "depth"), SETTINGS)
def test_datapath_cocotb(tick_log2: int, depth: int) -> None:
    run_cocotb(
        f"datapath_t{tick_log2}_d{depth}",
        MotionDatapath(axes=4, tick_log2=tick_log2, fifo_depth=depth),
        "cocotb_tests.datapath_tb",
        extra_env={"AXES": "4", "TICK_LOG2": str(tick_log2), "FIFO_DEPTH": str(depth),
                   "N_SEGMENTS": "200", "DP_SEED": str(tick_log2 * 100 + depth)},
    )


@pytest.mark.slow
def test_datapath_cocotb_long() -> None:
    run_cocotb(
        "datapath_long",
        MotionDatapath(axes=4, tick_log2=6, fifo_depth=32),
        "cocotb_tests.datapath_tb",
        testcase="random_segments_exact",
        extra_env={"AXES": "4", "TICK_LOG2": "6", "FIFO_DEPTH": "32", "N_SEGMENTS": "2000",
                   "DP_SEED": "99"},
    )
