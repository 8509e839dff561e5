"""cocotb test: the `packmotion run` session on the RTL.

Reads its job from the JSON file named by ``$PM_RUN_SPEC`` (written by
:func:`sim.cosim.launch.run_rtl`), runs :func:`sim.session.run_session` over cocotbext-axi with
a pin monitor on every axis, and writes ``session.json`` and ``steps.npz`` into the spec's
output folder. Progress (simulated time) goes to stderr.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import cocotb
import numpy as np
from cocotb.triggers import ClockCycles, RisingEdge, Timer
from cocotb.utils import get_sim_time

from sim.cocotb_bus import CocotbAxiLiteBus
from sim.fabric import FabricConfig
from sim.pins import StepMonitor
from sim.session import run_session
from sw.job import load_job


async def _progress(expected_s: float) -> None:
    t0 = time.perf_counter()
    while True:
        await Timer(1, unit="sec")
        now = get_sim_time("sec")
        print(f"\rco-simulation: {now:6.1f} s simulated of ~{expected_s:.0f} s "
              f"({time.perf_counter() - t0:5.0f} s wall)", end="", file=sys.stderr, flush=True)


@cocotb.test()
async def run_job(dut: Any) -> None:
    spec = json.loads(Path(os.environ["PM_RUN_SPEC"]).read_text())
    fabric = FabricConfig(**spec["fabric"])
    job = load_job(spec["job"])
    out = Path(spec["out"])
    axes = len(job.axes)
    dut.rst.value = 1
    dut.estop_n.value = 1
    for name in ("limit_min", "limit_max", "alarm"):
        getattr(dut, name).value = (1 << axes) - 1
    dut.material.value = 0
    for name in ("awvalid", "wvalid", "arvalid", "bready", "rready"):
        getattr(dut, f"s_axil_{name}").value = 0
    await ClockCycles(dut.clk, 4)
    dut.rst.value = 0
    await RisingEdge(dut.clk)
    pins = StepMonitor(dut, axes, fabric.period_ns, origin_ns=get_sim_time("ns"))
    pins.start()
    bus = CocotbAxiLiteBus(dut, dut.clk, dut.rst)
    task = cocotb.start_soon(_progress(spec.get("expected_s", 0.0)))
    result = await run_session(bus, job, fabric, out / "teach.sqlite", teach=spec["teach"],
                               method=spec["method"], seed=spec["seed"],
                               poll_s=spec["poll_s"], log=lambda s: dut._log.info(s))
    task.cancel()
    print(file=sys.stderr)
    pins.stop()
    summary = result.summary()
    summary["simulated_cycles"] = pins.cycle_now()
    summary["bus_transactions"] = {"reads": bus.reads, "writes": bus.writes}
    (out / "session.json").write_text(json.dumps(summary, indent=2) + "\n")
    np.savez_compressed(
        out / "steps.npz",
        **{f"rises{a}": np.asarray(t.rises, dtype=np.int64) for a, t in enumerate(pins.traces)},
        **{f"falls{a}": np.asarray(t.falls, dtype=np.int64) for a, t in enumerate(pins.traces)},
        **{f"dirs{a}": np.asarray(t.dir_at_rise, dtype=np.int8) for a, t in enumerate(pins.traces)},
        **{f"dirchg{a}": np.asarray(t.dir_changes, dtype=np.int64).reshape(-1, 2)
           for a, t in enumerate(pins.traces)},
    )
