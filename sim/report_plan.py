"""PNG plots of planning results: kinematics per axis with limits, spline against jerk-optimal
side by side, and convergence curves.

matplotlib runs on the non-interactive Agg backend, so plots work without a display.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sw.plan.result import PlanResult

__all__ = ["plot_comparison", "plot_convergence", "plot_kinematics", "write_comparison",
           "write_plan_report"]

_QUANTITIES = (("position", ""), ("velocity", "/s"), ("acceleration", "/s²"), ("jerk", "/s³"))


def plot_kinematics(
    result: PlanResult,
    waypoints: np.ndarray,
    limits: np.ndarray,
    units: Sequence[str],
    path: Path,
    title: str = "",
    samples: int = 2000,
) -> Path:
    """Position, velocity, acceleration and jerk of every axis of ``result``, one column per axis.

    Parameters
    ----------
    result : PlanResult
    waypoints : ndarray, shape (n_points, n_axes)
        The waypoints of the axes in ``result`` [unit], drawn as markers at the knot times.
    limits : ndarray, shape (n_axes, 3)
        vmax, amax, jmax per axis, drawn as ± dashed lines.
    units : sequence of str
        Axis units, for the labels.
    path : Path
        Output PNG.
    samples : int
        Plot resolution (the checker never samples; the plot does).
    """
    traj = result.trajectory
    t = np.linspace(0.0, traj.duration, samples)
    t[-1] = np.nextafter(traj.duration, 0.0)  # PPoly without extrapolation is NaN at the end
    n_ax = traj.n_axes
    fig, axs = plt.subplots(4, n_ax, figsize=(3.2 * n_ax + 1, 9), sharex=True, squeeze=False)
    for d, (qty, suffix) in enumerate(_QUANTITIES):
        values = traj.evaluate(t, d)
        for a in range(n_ax):
            ax = axs[d, a]
            ax.plot(t, values[:, a], lw=1.2)
            if d == 0:
                ax.plot(traj.knot_times, waypoints[:, a], "o", ms=4, color="C3", label="waypoint")
                ax.set_title(f"{result.axes[a]} [{units[a]}]")
            else:
                lim = limits[a, d - 1]
                ax.axhline(lim, ls="--", color="C3", lw=0.8)
                ax.axhline(-lim, ls="--", color="C3", lw=0.8)
            for kt in traj.knot_times:
                ax.axvline(kt, color="0.85", lw=0.6, zorder=0)
            if a == 0:
                ax.set_ylabel(f"{qty} [{units[a]}{suffix}]")
            if d == 3:
                ax.set_xlabel("t [s]")
    fig.suptitle(title or f"{result.method} ({result.mode}, {result.model}): "
                 f"T = {result.total_s:.4f} s")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _samples(traj, samples: int) -> np.ndarray:
    t = np.linspace(0.0, traj.duration, samples)
    t[-1] = np.nextafter(traj.duration, 0.0)  # PPoly without extrapolation is NaN at the end
    return t


def plot_comparison(
    results: Sequence[PlanResult],
    waypoints: np.ndarray,
    limits: np.ndarray,
    units: Sequence[str],
    path: Path,
    title: str = "",
    samples: int = 3000,
) -> Path:
    """Several results over the same axes on one time axis: p / v / a / j rows, one column per
    axis, one colour per result, ± limits dashed, each result's waypoint times marked.

    Meant for the spline ``optimal`` against ``jerk-optimal`` (``packmotion plan
    --compare-jerk-optimal``): the jerk-optimal profile rides its limits for longer and ends
    earlier; the legend gives each total and the ratio between them.

    Parameters
    ----------
    results : sequence of PlanResult
        Results covering the same axes, in the same order.
    waypoints : ndarray, shape (n_points, n_axes)
        Waypoints [unit] of those axes.
    limits : ndarray, shape (n_axes, 3)
        vmax, amax, jmax per axis.
    units : sequence of str
        Axis units, for the labels.
    path : Path
        Output PNG.
    """
    axes_names = list(results[0].axes)
    for r in results[1:]:
        if list(r.axes) != axes_names:
            raise ValueError(f"Results to compare must cover the same axes, not {axes_names!r} "
                             f"and {list(r.axes)!r}")
    n_ax = len(axes_names)
    # one axis alone (per-axis mode) still gets room for the title and the legend
    fig, axs = plt.subplots(4, n_ax, figsize=(max(3.6 * n_ax + 1.2, 8.0), 10), sharex=True,
                            squeeze=False)
    colours = ("C0", "C1", "C2", "C4")
    for k, r in enumerate(results):
        traj = r.trajectory
        t = _samples(traj, samples)
        c = colours[k % len(colours)]
        label = f"{r.method} ({r.model}): {r.total_s:.3f} s"
        for d in range(4):
            values = traj.evaluate(t, d)
            for a in range(n_ax):
                ax = axs[d, a]
                ax.plot(t, values[:, a], lw=1.1, color=c, label=label if (d, a) == (0, 0) else None)
                if d == 0:
                    ax.plot(traj.knot_times, waypoints[:, a], "o", ms=3.5, color=c,
                            mfc="white" if k else c)
                # waypoint times of each result, as ticks along the bottom of every panel
                ax.plot(traj.knot_times, np.zeros_like(traj.knot_times), "|", ms=6, color=c,
                        transform=ax.get_xaxis_transform())
    bound = max(r.lower_bound_s for r in results)
    for a in range(n_ax):
        for d in range(4):
            axs[d, a].axvline(bound, color="0.4", ls=":", lw=1.0)
        axs[0, a].set_title(f"{axes_names[a]} [{units[a]}]")
        for d in range(1, 4):
            lim = limits[a, d - 1]
            for sign in (1, -1):
                axs[d, a].axhline(sign * lim, ls="--", color="C3", lw=0.8)
            axs[d, a].set_ylim(-1.15 * lim, 1.15 * lim)
        axs[3, a].set_xlabel("t [s]")
    for d, (qty, suffix) in enumerate(_QUANTITIES):
        axs[d, 0].set_ylabel(f"{qty} [{units[0]}{suffix}]")
    for ax in axs.ravel():
        ax.grid(True, color="0.92", lw=0.5)
    handles, labels = axs[0, 0].get_legend_handles_labels()
    handles.append(plt.Line2D([], [], ls="--", color="C3", lw=0.8))
    labels.append("± limit")
    handles.append(plt.Line2D([], [], ls=":", color="0.4", lw=1.0))
    labels.append(f"lower bound {bound:.3f} s")
    fig.legend(handles, labels, loc="upper center", ncol=len(labels) if n_ax > 2 else 2,
               fontsize=9,
               bbox_to_anchor=(0.5, 0.955), frameon=False)
    if not title:
        mode = results[0].mode
        mode = mode if mode == "sync" else f"{mode} {axes_names[0]}"
        title = f"{mode}: " + " vs ".join(f"{r.method} {r.total_s:.3f} s" for r in results)
        if len(results) == 2 and results[0].total_s > 0:
            title += f" ({results[1].total_s / results[0].total_s:.1%})"
    fig.suptitle(title, y=0.99)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_comparison(
    spline: Sequence[PlanResult],
    jerk: Sequence[PlanResult],
    waypoints: np.ndarray,
    limits: np.ndarray,
    axis_names: Sequence[str],
    units: Sequence[str],
    out: Path,
) -> list[Path]:
    """One side-by-side PNG per pair of results covering the same axes (sync: one; per-axis:
    one per axis): ``compare_<mode>[_<axis>].png``. Returns the paths."""
    index = {name: i for i, name in enumerate(axis_names)}
    by_axes = {tuple(r.axes): r for r in jerk}
    paths = []
    for r in spline:
        other = by_axes.get(tuple(r.axes))
        if other is None:
            continue
        cols = [index[a] for a in r.axes]
        stem = r.mode if r.mode == "sync" else f"{r.mode}_{r.axes[0]}"
        paths.append(plot_comparison([r, other], waypoints[:, cols], limits[cols],
                                     [units[c] for c in cols], out / f"compare_{stem}.png"))
    return paths


def plot_convergence(
    histories: Mapping[str, Sequence[tuple[float, float]]],
    path: Path,
    reference_s: float | None = None,
    title: str = "convergence",
) -> Path:
    """Best and mean total per generation, one colour per method (``histories``: name → history).

    ``reference_s`` (e.g. the optimum T*) is drawn as a dashed line.
    """
    fig, ax = plt.subplots(figsize=(7, 4.5))
    firsts, lows = [], []
    for k, (name, hist) in enumerate(histories.items()):
        if not hist:
            continue
        h = np.asarray(hist, dtype=float)
        gen = np.arange(h.shape[0])
        ax.plot(gen, h[:, 0], color=f"C{k}", lw=1.5, label=f"{name} best")
        mean = np.where(np.isfinite(h[:, 1]), h[:, 1], np.nan)
        ax.plot(gen, mean, color=f"C{k}", lw=0.8, ls=":", label=f"{name} mean")
        finite = h[np.isfinite(h[:, 0]), 0]  # no feasible individual yet: inf
        if finite.size:
            firsts.append(float(finite[0]))
            lows.append(float(finite.min()))
    if firsts:
        # the means of restarting GAs spike far above; keep the best curves readable
        low = min([*lows, reference_s or np.inf])
        ax.set_ylim(0.98 * low, 1.1 * max(firsts))
    if reference_s is not None:
        ax.axhline(reference_s, color="k", ls="--", lw=0.8, label=f"T* = {reference_s:.4f} s")
    ax.set_xlabel("generation / iteration")
    ax.set_ylabel("total T [s]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_plan_report(
    results: Sequence[PlanResult],
    waypoints: np.ndarray,
    limits: np.ndarray,
    axis_names: Sequence[str],
    units: Sequence[str],
    out: Path,
) -> list[Path]:
    """Kinematics PNG per result and one convergence PNG per method/mode; returns the paths.

    ``waypoints`` (n_points, n_axes) and ``limits`` (n_axes, 3) cover every axis of the job;
    each result picks its own axes by name.
    """
    paths = []
    index = {name: i for i, name in enumerate(axis_names)}
    for r in results:
        cols = [index[a] for a in r.axes]
        stem = f"{r.method}_{r.mode}" + ("" if r.mode == "sync" else f"_{r.axes[0]}")
        paths.append(plot_kinematics(r, waypoints[:, cols], limits[cols],
                                     [units[c] for c in cols], out / f"kinematics_{stem}.png"))
    hist = {f"{r.method} {','.join(r.axes)}": r.history for r in results if len(r.history) > 1}
    if hist:
        r0 = results[0]
        paths.append(plot_convergence(hist, out / f"convergence_{r0.method}_{r0.mode}.png",
                                      title=f"{r0.method} ({r0.mode})"))
    return paths
