"""Motion-core benchmark: co-simulation throughput with the host in the loop, the paper's
trajectory check, and the core's figures of merit at the hardware clock.

- The paper's job (points stored directly, no teaching) played back through the host driver on
  the golden model, on Icarus and on Verilator, at the co-simulation clock: simulated cycles,
  wall time, cycles per second, and the check's result (waypoints exact, |executed − float|).
- Velocity resolution and the fastest legal step rate at the hardware build's 50 MHz /
  ``tick_log2 = 10``, from the formats and the step timing (the step rate is measured on the
  RTL by ``tests/test_hdl_datapath.py::test_max_step_rate_all_axes``).
- Synthesis figures, if ``make synth`` has written ``build/synth/*.json``.
Writes ``build/bench/core.json``. Run alone with ``python -m bench core``.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

from bench import OUT_DIR, write_json
from sim.analysis import StepLog, compare_logs
from sim.commands import DEFAULT_JOB
from sim.commands.run import execute_job
from sim.fabric import COSIM, HARDWARE
from sw.formats import velocity_resolution_hz
from sw.job import load_job

__all__ = ["run"]


def run_paper_case(job: Any, fabric: str, work: Path) -> tuple[dict[str, Any], StepLog]:
    """The paper's job (points stored, not taught) on ``fabric``: summary and pin step log."""
    summary, _, _, log = execute_job(job, fabric, COSIM, work, teach=False, method="optimal",
                                     seed=1, poll_s=0.05)
    return summary, log


def run(out_dir: Path = OUT_DIR) -> dict[str, Any]:
    job = load_job(DEFAULT_JOB)
    rows = []
    logs = {}
    for fabric in ("model", "icarus", "verilator"):
        work = out_dir / f"core_{fabric}"
        if work.exists():
            shutil.rmtree(work)
        summary, logs[fabric] = run_paper_case(job, fabric, work)
        rows.append({
            "fabric": fabric, "clk_hz": COSIM.clk_hz, "tick_log2": COSIM.tick_log2,
            "simulated_cycles": summary["simulated_cycles"], "wall_s": summary["wall_s"],
            "cycles_per_s": round(summary["simulated_cycles"] / summary["wall_s"]),
            "simulated_s": round(summary["simulated_cycles"] / COSIM.clk_hz, 3),
            "records": summary["records"],
            "bus_transactions": summary["bus_transactions"],
            "max_waypoint_error_steps": summary["max_waypoint_error_steps"],
            "max_abs_error_steps": summary["max_abs_error_steps"],
            "faults": summary["faults"],
            "vs_model": None if fabric == "model" else compare_logs(logs[fabric], logs["model"]),
        })
    # The golden model with teaching by jogging: the whole `packmotion run --fabric model` job.
    work = out_dir / "core_model_teach"
    if work.exists():
        shutil.rmtree(work)
    t0, c0 = time.perf_counter(), time.process_time()
    taught, _, _, _ = execute_job(job, "model", COSIM, work, teach=True, method="optimal",
                                  seed=1, poll_s=0.05)
    model_teach = {"wall_s": round(time.perf_counter() - t0, 3),
                   "cpu_s": round(time.process_time() - c0, 3),
                   "simulated_cycles": taught["simulated_cycles"],
                   "max_waypoint_error_steps": taught["max_waypoint_error_steps"],
                   "faults": taught["faults"]}
    print(f"golden model, paper's job with teaching: {model_teach['wall_s']:.2f} s wall, "
          f"{model_teach['cpu_s']:.2f} s CPU, {model_teach['simulated_cycles']} cycles, "
          f"waypoint error {model_teach['max_waypoint_error_steps']}")
    figures = {
        "hardware_clk_hz": HARDWARE.clk_hz, "hardware_tick_log2": HARDWARE.tick_log2,
        "velocity_resolution_hz": velocity_resolution_hz(HARDWARE.clk_hz, HARDWARE.tick_log2),
        "max_step_rate_hz_min_timing": HARDWARE.clk_hz / 2,
        "max_step_rate_hz_default_timing": HARDWARE.max_step_rate_hz,
    }
    synth = {}
    for p in sorted((out_dir.parent / "synth").glob("*.json")):
        if "." in p.stem:  # the tools' own files: <target>.netlist.json, .stat.json, ...
            continue
        d = json.loads(p.read_text())
        synth[d["target"]] = {k: d.get(k) for k in (
            "luts", "ffs", "brams", "dsps", "logic_cells", "logic_cells_available", "fits",
            "fmax_mhz", "fmax_target_mhz", "params")}
    print(f"{'fabric':<10} {'cycles':>10} {'wall s':>8} {'cycles/s':>10} {'waypoint err':>13} "
          f"{'max|err| steps':>15} {'edges vs model (mismatches)':>28}")
    for r in rows:
        cmp = r["vs_model"]
        vs = "-" if cmp is None else f"{cmp['edges_compared']} ({cmp['mismatches']})"
        print(f"{r['fabric']:<10} {r['simulated_cycles']:>10} {r['wall_s']:>8.1f} "
              f"{r['cycles_per_s']:>10} {r['max_waypoint_error_steps']:>13} "
              f"{r['max_abs_error_steps']:>15.3f} {vs:>28}")
    print(f"velocity resolution at 50 MHz / tick 2^10: {figures['velocity_resolution_hz']:.4f} Hz;"
          f" step rate limit {figures['max_step_rate_hz_min_timing'] / 1e6:.1f} MHz (1+1 cycles), "
          f"{figures['max_step_rate_hz_default_timing'] / 1e6:.2f} MHz (10+10)")
    for t, d in synth.items():
        print(f"synth {t}: {d}")
    data = {"cosim": rows, "model_with_teaching": model_teach, "figures": figures,
            "synth": synth}
    write_json("core", data, out_dir)
    return data
