"""pytest wrapper: the ARM-side code against the whole MotionCore RTL in a simulated cell."""

from __future__ import annotations

from hdl.top import MotionCore
from sim.fabric import COSIM
from sim.runner import BUILD_ROOT, run_cocotb


def test_system() -> None:
    core = MotionCore(**COSIM.core_params())
    run_cocotb("system", core, "cocotb_tests.system_tb", toplevel="motion_core",
               hdl_clock_ns=COSIM.period_ns,
               extra_env={"PM_SYSTEM_OUT": str(BUILD_ROOT / "system" / "out")})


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
