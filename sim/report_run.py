"""The demo report: what the pins did against the plan, as PNG plots, Markdown and one HTML page.

Everything is drawn from data the run recorded (the step log, the summary) and the plan; the
HTML page embeds its images, so it is a single self-contained file.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.analysis import ExecutionReport

__all__ = ["plot_comparison", "plot_execution", "write_report"]


def plot_execution(rep: ExecutionReport, names: Sequence[str], spu: np.ndarray,
                   vmax: np.ndarray, amax: np.ndarray, knot_times: np.ndarray,
                   out: Path) -> list[Path]:
    """Three figures: position (planned vs executed), velocity/acceleration vs limits, error."""
    s = rep.series
    t = s["t_s"]
    n = len(names)
    paths = []
    fig, axs = plt.subplots(n, 1, figsize=(10, 2.2 * n), sharex=True, squeeze=False)
    for a, name in enumerate(names):
        ax = axs[a, 0]
        ax.plot(t, s[f"{name}.planned"] / spu[a], lw=2.5, alpha=0.5, label="planned (float)")
        ax.plot(t, s[f"{name}.executed"] / spu[a], lw=0.9, label="executed (pin steps)")
        wp = np.interp(knot_times, t, s[f"{name}.executed"]) / spu[a]
        ax.plot(knot_times, wp, "o", ms=4, color="C3", label="taught point")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
    axs[0, 0].legend(loc="upper right", fontsize=8)
    axs[-1, 0].set_xlabel("time [s]")
    fig.suptitle("Position: planned trajectory vs steps counted on the step/dir pins")
    fig.tight_layout()
    paths.append(out / "position.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, axs = plt.subplots(n, 2, figsize=(12, 2.2 * n), sharex=True, squeeze=False)
    for a, name in enumerate(names):
        for col, (key, lim, unit) in enumerate((("velocity", vmax[a], "deg/s"),
                                                ("acceleration", amax[a], "deg/s²"))):
            ax = axs[a, col]
            ax.plot(t, s[f"{name}.{key}"] / spu[a], lw=1.0)
            for sign in (1, -1):
                ax.axhline(sign * lim, color="C3", ls="--", lw=0.8)
            ax.set_ylabel(f"{name} {key[:3]}. [{unit}]")
            ax.grid(alpha=0.3)
    for col in range(2):
        axs[-1, col].set_xlabel("time [s]")
    fig.suptitle(f"Executed velocity and acceleration from pulse timestamps "
                 f"({rep.window_s * 1e3:.0f} ms window) against the limits (dashed)")
    fig.tight_layout()
    paths.append(out / "velocity_acceleration.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # Executed steps are integers, the float curve is not: the error fills ±0.5 step by
    # construction, so draw its envelope (largest |error| per 50 ms) per axis, not every tick.
    fig, axs = plt.subplots(n, 1, figsize=(10, 1.6 * n + 0.6), sharex=True, squeeze=False)
    per = max(1, round(0.05 / max(float(t[1] - t[0]), 1e-12))) if t.size > 1 else 1
    for a, name in enumerate(names):
        err = np.abs(s[f"{name}.error"])
        k = err.size // per * per
        env = err[:k].reshape(-1, per).max(axis=1) if k else err
        te = t[:k].reshape(-1, per)[:, 0] if k else t
        ax = axs[a, 0]
        ax.plot(te, env, lw=0.9, color=f"C{a}")
        ax.axhline(1.0, color="C3", ls="--", lw=0.8)
        ax.axhline(0.5, color="0.5", ls=":", lw=0.8)
        ax.set_ylim(0, 1.1)
        ax.set_ylabel(f"{name} |err|")
        ax.grid(alpha=0.3)
    axs[-1, 0].set_xlabel("time [s]")
    fig.suptitle("|executed − float| [steps], largest per 50 ms (1 step dashed, ½ step dotted: "
                 "the rounding of a whole step)")
    fig.tight_layout()
    paths.append(out / "error_steps.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def plot_comparison(rows: list[dict[str, Any]], out: Path) -> Path:
    """Bar chart: total time per case (paper's stated, ours), grouped by joint / sync."""
    cases = list(dict.fromkeys(r["case"] for r in rows))
    labels = list(dict.fromkeys(r["label"] for r in rows))
    fig, ax = plt.subplots(figsize=(11, 4))
    w = 0.8 / len(labels)
    for i, lab in enumerate(labels):
        xs, ys, hatch = [], [], []
        for j, case in enumerate(cases):
            for r in rows:
                if r["case"] == case and r["label"] == lab:
                    xs.append(j + (i - (len(labels) - 1) / 2) * w)
                    ys.append(r["total_s"])
                    hatch.append("//" if not r["feasible"] else "")
        bars = ax.bar(xs, ys, w, label=lab)
        for b, h in zip(bars, hatch, strict=True):
            b.set_hatch(h)
    ax.set_xticks(range(len(cases)), cases)
    ax.set_ylabel("total time [s]")
    ax.set_title("Planners vs the paper's Table 3 (hatched: breaks the limits)")
    ax.legend(fontsize=7, ncol=3)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path = out / "planners.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def write_report(out: Path, title: str, sections: list[tuple[str, str, list[Path]]]) -> None:
    """``report.md`` and a self-contained ``report.html`` from (heading, markdown text, images)."""
    md = [f"# {title}", ""]
    body = [f"<h1>{html.escape(title)}</h1>"]
    for heading, text, images in sections:
        md += [f"## {heading}", "", text, ""]
        md += [f"![{p.stem}]({p.name})" for p in images] + [""]
        body.append(f"<h2>{html.escape(heading)}</h2>")
        body.append(_md_to_html(text))
        body += [_img(p) for p in images]
    (out / "report.md").write_text("\n".join(md))
    style = ("body{font-family:sans-serif;max-width:1200px;margin:2em auto;}"
             "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px;"
             "text-align:right}img{max-width:100%;display:block;margin:1em 0}"
             "pre{background:#f6f6f6;padding:8px}")
    (out / "report.html").write_text(
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
        f"<style>{style}</style></head><body>{''.join(body)}</body></html>\n")


def _md_to_html(text: str) -> str:
    """The small Markdown subset the report uses: pipe tables, code blocks, paragraphs."""
    out, table, code = [], [], None
    for line in [*text.splitlines(), ""]:
        if line.startswith("```"):
            if code is None:
                code = []
            else:
                out.append("<pre>" + html.escape("\n".join(code)) + "</pre>")
                code = None
            continue
        if code is not None:
            code.append(line)
            continue
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(set(c) <= set("-: ") for c in cells):
                table.append(cells)
            continue
        if table:
            head, *rows = table
            out.append("<table><tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in head)
                       + "</tr>" + "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>"
                                                             for c in r) + "</tr>" for r in rows)
                       + "</table>")
            table = []
        if line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    return "\n".join(out)
