"""The run report: plots and a self-contained HTML page from a model run of the paper's job."""

from __future__ import annotations

from pathlib import Path

from sim.commands import DEFAULT_JOB
from sim.commands.run import execute_job, verdict
from sim.fabric import COSIM
from sim.report_run import plot_comparison, plot_execution, write_report
from sw.job import load_job


def test_run_report_on_the_model(tmp_path: Path) -> None:
    job = load_job(DEFAULT_JOB)
    summary, plan, rep, _ = execute_job(job, "model", COSIM, tmp_path / "run", teach=False,
                                        method="optimal", seed=1, poll_s=0.05)
    assert verdict(summary) == 0, summary
    images = plot_execution(rep, job.axis_names, plan.steps_per_unit, job.vmax, job.amax,
                            plan.result.trajectory.knot_times, tmp_path)
    images.append(plot_comparison([
        {"case": "sync", "label": "optimal", "total_s": plan.result.total_s, "feasible": True},
        {"case": "sync", "label": "paper", "total_s": 7.0, "feasible": False}], tmp_path))
    for p in images:
        assert p.exists() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p
    write_report(tmp_path, "t", [("Execution", "| a | b |\n|---|---|\n| 1 | 2 |", images)])
    page = (tmp_path / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(images), "images not embedded"
    assert "<table>" in page and "<td>1</td>" in page, "table not rendered"
    assert (tmp_path / "report.md").read_text().count("![") == len(images)
