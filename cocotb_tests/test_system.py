"""pytest wrapper: the ARM-side code against the whole MotionCore RTL in a simulated cell."""

from __future__ import annotations

from pathlib import Path

import pytest

from hdl.top import MotionCore
from sim.fabric import COSIM
from sim.runner import BUILD_ROOT, run_cocotb

#: The cocotb tests of ``cocotb_tests.system_tb``, one pytest test (and build) each, so that
#: ``pytest -n`` runs them side by side.
SYSTEM_CASES = ["shortened_paper_job_end_to_end", "work_cycle_with_sensor_and_gripper",
                "z_overtravel_trips_its_limit_switch"]


@pytest.mark.parametrize("case", SYSTEM_CASES)
def test_system(case: str) -> None:
    core = MotionCore(**COSIM.core_params())
    run_cocotb(f"system_{case}", core, "cocotb_tests.system_tb", toplevel="motion_core",
               hdl_clock_ns=COSIM.period_ns, testcase=case,
               extra_env={"PM_SYSTEM_OUT": str(BUILD_ROOT / f"system_{case}" / "out")})


def test_system_cases_listed() -> None:
    """Every cocotb test of the system testbench is in ``SYSTEM_CASES`` (none left unrun)."""
    import ast

    tree = ast.parse((Path(__file__).parent / "system_tb.py").read_text())
    found = [f.name for f in tree.body if isinstance(f, ast.AsyncFunctionDef)
             and any(ast.unparse(d) == "cocotb.test()" for d in f.decorator_list)]
    assert found == SYSTEM_CASES, found


def test_paper_case_rtl_matches_model_edge_for_edge() -> None:
    """The paper's whole synchronised optimum, streamed by the same host session into the RTL
    (Icarus) and into the golden model: every step edge of every axis at the same cycle with
    the same direction, every waypoint exact on the pins, |executed - float| < 1 step."""
    from bench.core import run_paper_case
    from sim.analysis import compare_logs
    from sim.commands import DEFAULT_JOB
    from sw.job import load_job

    job = load_job(DEFAULT_JOB)
    out = BUILD_ROOT / "system" / "paper_case"
    rtl, rtl_log = run_paper_case(job, "icarus", out / "icarus")
    model, model_log = run_paper_case(job, "model", out / "model")
    cmp = compare_logs(rtl_log, model_log)
    assert cmp["edges_compared"] > 100_000 and cmp["mismatches"] == 0, cmp
    for s in (rtl, model):
        assert s["max_waypoint_error_steps"] == 0, s["axes"]
        assert s["max_abs_error_steps"] < 1.0, s["max_abs_error_steps"]
        assert not s["faults"], s["faults"]
