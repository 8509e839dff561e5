"""pytest wrappers of the reliability suite (issue 5, items 1–9) on the whole MotionCore RTL.

Default counts keep ``make test`` short; ``--run-slow`` (``make test-long``) runs the full
counts (>= 100 E-stop moments, >= 10^4 fuzz transactions). Each run leaves ``figures.json`` in
its build folder; :func:`run_reliability` returns it (the bench uses the same function).
"""

from __future__ import annotations

import json
from typing import Any

import pytest

from hdl.top import MotionCore
from sim.runner import run_cocotb

CLK_HZ, TICK_LOG2, FIFO_DEPTH = 1_000_000, 6, 16

DEFAULT = {"PM_WDT_N": 3, "PM_ESTOP_N": 12, "PM_ALARM_N": 4, "PM_FUZZ_N": 1500}
LONG = {"PM_WDT_N": 10, "PM_ESTOP_N": 120, "PM_ALARM_N": 16, "PM_FUZZ_N": 12000}


def run_reliability(topic: str, counts: dict[str, int], seed: int = 1,
                    testcase: str | None = None) -> dict[str, Any]:
    """Run ``cocotb_tests.reliability_<topic>_tb`` on a fresh MotionCore; return its figures."""
    core = MotionCore(clk_hz=CLK_HZ, tick_log2=TICK_LOG2, fifo_depth=FIFO_DEPTH)
    env = {k: str(v) for k, v in counts.items()}
    env.update(PM_CLK_HZ=str(CLK_HZ), PM_TICK_LOG2=str(TICK_LOG2),
               PM_FIFO_DEPTH=str(FIFO_DEPTH), PM_SEED=str(seed))
    suffix = "_long" if counts is LONG else ""
    build = run_cocotb(f"reliability_{topic}{suffix}_s{seed}", core,
                       f"cocotb_tests.reliability_{topic}_tb", hdl_clock_ns=round(1e9 / CLK_HZ),
                       testcase=testcase, extra_env=env, seed=seed)
    path = build / "figures.json"
    return json.loads(path.read_text()) if path.exists() else {}


def _check(figures: dict[str, Any]) -> None:
    bad = {k: v for k, v in figures.items() if v.get("violations", 0)}
    assert not bad, f"violations reported: {bad}"


@pytest.mark.parametrize("topic", ["faults", "values", "fuzz"])
def test_reliability(topic: str) -> None:
    _check(run_reliability(topic, DEFAULT))


@pytest.mark.slow
@pytest.mark.parametrize("topic", ["faults", "values", "fuzz"])
def test_reliability_long(topic: str) -> None:
    _check(run_reliability(topic, LONG, seed=2))
