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
