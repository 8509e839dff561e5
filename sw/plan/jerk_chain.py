"""Chained time-optimal jerk-limited motions (ruckig) and their exact cubic pieces.

A *chain* is one state-to-state motion per pair of consecutive waypoints: segment ``k`` starts
at waypoint ``k`` with velocity/acceleration ``(vel[k], acc[k])`` and ends at waypoint ``k + 1``
with ``(vel[k + 1], acc[k + 1])``. Each motion is ruckig's time-optimal one under the per-axis
velocity, acceleration and jerk limits; with several axes, ruckig's time synchronisation makes
every axis arrive at the same instant, so the waypoint times are common to all axes.

Ruckig's profiles are piecewise constant jerk: per axis 7 phases with a known jerk and the
exact (p, v, a) at every phase boundary (``Trajectory.profiles``). This module turns them into
:class:`~sw.trajectory.PiecewiseCubic` pieces *from the profile data*, not by fitting samples:
the breaks of a segment are the union of all axes' phase boundaries, each piece takes the jerk
of the phase it lies in, and (p, v, a) are integrated forward from the segment's start state,
so every segment is C2 by construction. Ruckig meets the target position only to its own
precision (~1e-9 here), so that end miss is spread linearly over the segment: the waypoint is
then hit to rounding and the velocity shifts by miss / duration (~1e-10 unit/s). The tests
check both against ruckig's ``at_time`` samples, :func:`sw.check.continuity_jumps` and
:func:`sw.check.waypoint_error`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ruckig import (
    DurationDiscretization,
    InputParameter,
    Result,
    Ruckig,
    RuckigError,
    Trajectory,
)

from sw.trajectory import PiecewiseCubic

__all__ = ["ChainResult", "SegmentSolver", "build_chain", "project_state", "state_valid"]

_MARGIN = 1e-12
"""Relative margin kept from the limits when projecting states, so rounding never makes
ruckig reject a state that sits exactly on a limit."""

_MERGE_S = 1e-12
"""Phase boundaries of different axes closer than this [s] are one break (no sliver pieces)."""


def state_valid(v: np.ndarray, a: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                jmax: np.ndarray) -> np.ndarray:
    """Whether a pass-through state (v, a) can be entered and left within the limits.

    Arriving with acceleration ``a`` means the velocity was ``v - a|a|/(2 jmax)`` when the
    acceleration was last zero, leaving means it will be ``v + a|a|/(2 jmax)``; both must stay
    within ±vmax, which is ``|v| + a²/(2 jmax) ≤ vmax``, and ``|a| ≤ amax``.
    """
    return (np.abs(a) <= amax) & (np.abs(v) + a * a / (2.0 * jmax) <= vmax)


def project_state(v: np.ndarray, a: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                  jmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The nearest valid state (clip a, then v) with a tiny margin; see :func:`state_valid`."""
    a_cap = np.minimum(amax, np.sqrt(2.0 * jmax * vmax)) * (1.0 - _MARGIN)
    a = np.clip(a, -a_cap, a_cap)
    v_cap = (vmax - a * a / (2.0 * jmax)) * (1.0 - _MARGIN)
    return np.clip(v, -v_cap, v_cap), a


class SegmentSolver:
    """Time-optimal state-to-state motions of ``n_axes`` axes at once, by ruckig.

    Parameters
    ----------
    vmax, amax, jmax : ndarray, shape (n_axes,)
        Limits [unit/s], [unit/s²], [unit/s³], positive.
    tick_hz : float, optional
        When given, every motion's duration is a whole number of ticks (ruckig's discrete
        duration mode with ``delta_time = 1 / tick_hz``).

    Attributes
    ----------
    solves : int
        Ruckig calculations done so far (the planner's evaluation count).
    degenerate : int
        Requests refused because ruckig 0.19.4 crashes on them (see :meth:`solve_to`).
    """

    def __init__(self, vmax: np.ndarray, amax: np.ndarray, jmax: np.ndarray,
                 tick_hz: float | None = None) -> None:
        self.n_axes = int(np.size(vmax))
        self.tick_hz = tick_hz
        if tick_hz is None:
            self._ruckig = Ruckig(self.n_axes)
        else:
            self._ruckig = Ruckig(self.n_axes, 1.0 / tick_hz)
        self._traj = Trajectory(self.n_axes)
        inp = InputParameter(self.n_axes)
        inp.max_velocity = [float(x) for x in vmax]
        inp.max_acceleration = [float(x) for x in amax]
        inp.max_jerk = [float(x) for x in jmax]
        if tick_hz is not None:
            inp.duration_discretization = DurationDiscretization.Discrete
        self._inp = inp
        self._start: tuple[list[float], list[float], list[float]] = ([], [], [])
        # Tolerances of the degenerate-input guard in solve_to (far wider than the ~1e-15
        # relative band in which ruckig was seen to crash).
        self._tol_p = [1e-9 * max(1.0, float(v)) for v in vmax]
        self._tol_v = [1e-9 * float(v) for v in vmax]
        self._tol_a = [1e-9 * float(a) for a in amax]
        self.solves = 0
        self.degenerate = 0

    def solve(self, p0: list[float], v0: list[float], a0: list[float], p1: list[float],
              v1: list[float], a1: list[float]) -> float:
        """Duration [s] of the time-optimal motion, ``inf`` when none exists within the limits.

        After a finite result, :attr:`trajectory` holds the motion (until the next call).
        """
        self.set_start(p0, v0, a0)
        return self.solve_to(p1, v1, a1)

    def set_start(self, p0: list[float], v0: list[float], a0: list[float]) -> None:
        """Set the start state for the following :meth:`solve_to` calls."""
        self._start = (p0, v0, a0)
        inp = self._inp
        inp.current_position = p0
        inp.current_velocity = v0
        inp.current_acceleration = a0

    def solve_to(self, p1: list[float], v1: list[float], a1: list[float]) -> float:
        """Like :meth:`solve`, from the state last given to :meth:`set_start`.

        Setting the start once for many targets saves half of the (Python-side) input copying,
        which is most of a solve's cost.
        """
        inp = self._inp
        p0, v0, a0 = self._start
        for i in range(self.n_axes):
            if (abs(p1[i] - p0[i]) <= self._tol_p[i] and abs(a1[i] - a0[i]) <= self._tol_a[i]
                    and abs(v1[i] + v0[i]) <= self._tol_v[i] and abs(a0[i]) > self._tol_a[i]):
                # Back where it started with the velocity reversed under a constant
                # acceleration: ruckig 0.19.4 crashes (SIGSEGV) on exactly this degenerate
                # motion, so it is reported as unavailable; the search simply avoids it.
                self.degenerate += 1
                return math.inf
        inp.target_position = p1
        inp.target_velocity = v1
        inp.target_acceleration = a1
        self.solves += 1
        try:
            result = self._ruckig.calculate(inp, self._traj)
        except RuckigError:  # the state is out of reach within the limits
            return math.inf
        if result != Result.Working:
            return math.inf
        return float(self._traj.duration)

    @property
    def trajectory(self) -> Trajectory:
        """The ruckig trajectory of the last successful :meth:`solve`."""
        return self._traj


def _segment_pieces(traj: Trajectory, n_axes: int) -> tuple[np.ndarray, np.ndarray]:
    """Cubic pieces of one ruckig motion: (breaks (m + 1,) from 0 [s], coeffs (4, m, n_axes))."""
    profiles = traj.profiles[0]  # one section: no intermediate positions are used
    phases = []  # per axis: (phase start times, durations, jerks, p, v, a at phase starts)
    for prof in profiles:
        if prof.brake.duration > 0.0 or prof.accel.duration > 0.0:
            # Only for states outside the limits, which project_state rules out.
            raise RuntimeError("ruckig used a brake/accel pre-profile; a via state is invalid")
        t = np.asarray(prof.t, dtype=float)
        start = np.concatenate([[0.0], np.cumsum(t)[:-1]])
        phases.append((start, t, np.asarray(prof.j, float), np.asarray(prof.p[:-1], float),
                       np.asarray(prof.v[:-1], float), np.asarray(prof.a[:-1], float)))
    duration = float(traj.duration)
    cuts = np.concatenate([[0.0, duration]]
                          + [st[t > 0] for st, t, *_ in phases])
    cuts = np.unique(np.clip(cuts, 0.0, duration))
    keep = np.concatenate([[True], np.diff(cuts) > _MERGE_S])
    cuts = cuts[keep]
    if duration - cuts[-1] > _MERGE_S:
        cuts = np.append(cuts, duration)
    else:
        cuts[-1] = duration
    widths, mids = np.diff(cuts), 0.5 * (cuts[:-1] + cuts[1:])
    coeffs = np.empty((4, widths.size, n_axes))
    for ax, (st, _t, j, p, v, a) in enumerate(phases):
        # The jerk of each piece: that of the last phase starting at or before its midpoint (an
        # empty phase starts where the next one does, so "last" skips it).
        jerk = j[np.searchsorted(st, mids, side="right") - 1]
        # Integrate forward from the segment's start state, so the pieces are continuous by
        # construction (ruckig's own boundary values agree only to its ~1e-9 precision).
        pp, vv, aa = p[0], v[0], a[0]
        for m, (w, jj) in enumerate(zip(widths, jerk, strict=True)):
            coeffs[:, m, ax] = (jj / 6.0, aa / 2.0, vv, pp)
            pp += ((jj / 6.0 * w + aa / 2.0) * w + vv) * w
            vv += (jj / 2.0 * w + aa) * w
            aa += jj * w
        # Spread the end miss (≤ ruckig's precision) linearly over the segment: the waypoint
        # is then hit exactly, at the cost of a velocity offset of miss / duration (~1e-9).
        miss = pp - profiles[ax].pf
        coeffs[3, :, ax] -= miss * cuts[:-1] / duration
        coeffs[2, :, ax] -= miss / duration
    return cuts, coeffs


@dataclass(frozen=True)
class ChainResult:
    """A chain of motions as one trajectory.

    Attributes
    ----------
    trajectory : PiecewiseCubic
        All segments' cubic pieces; ``knot_times`` are the waypoint times [s].
    durations : ndarray, shape (n_waypoints - 1,)
        Segment durations [s] (zero for a segment where nothing moves).
    """

    trajectory: PiecewiseCubic
    durations: np.ndarray


def build_chain(waypoints: np.ndarray, vel: np.ndarray, acc: np.ndarray,
                solver: SegmentSolver) -> ChainResult:
    """Solve every segment of a chain and assemble the exact cubic pieces.

    Parameters
    ----------
    waypoints : ndarray, shape (n_waypoints, n_axes)
        Positions [unit].
    vel, acc : ndarray, shape (n_waypoints, n_axes)
        Pass-through velocity [unit/s] and acceleration [unit/s²] at each waypoint (valid states,
        rest at the ends).
    solver : SegmentSolver
        With the limits (and the tick, if the waypoint times must be whole ticks).

    Raises
    ------
    ValueError
        If a segment has no motion within the limits, or nothing moves at all.
    """
    q = np.asarray(waypoints, dtype=float)
    breaks: list[np.ndarray] = []
    pieces: list[np.ndarray] = []
    durations = np.zeros(q.shape[0] - 1)
    tick_hz = solver.tick_hz
    t0 = 0.0
    ticks = 0
    knots = [0.0]
    for k in range(q.shape[0] - 1):
        d = solver.solve(q[k].tolist(), vel[k].tolist(), acc[k].tolist(), q[k + 1].tolist(),
                         vel[k + 1].tolist(), acc[k + 1].tolist())
        if not math.isfinite(d):
            raise ValueError(f"Segment {k} (waypoint {k} to {k + 1}) has no motion within the "
                             f"limits from v={vel[k]!r}, a={acc[k]!r} to v={vel[k + 1]!r}, "
                             f"a={acc[k + 1]!r}")
        durations[k] = d
        if d > 0.0:
            cuts, coeffs = _segment_pieces(solver.trajectory, q.shape[1])
            if tick_hz is not None:
                # Knot times as exact tick counts, so rounding never drifts off the tick grid.
                n = round(d * tick_hz)
                if abs(d * tick_hz - n) > 1e-6 * max(n, 1):
                    raise RuntimeError(f"Segment {k} lasts {d!r} s, not whole {tick_hz} Hz ticks")
                ticks += n
                t1 = ticks / tick_hz
                cuts = cuts * ((t1 - t0) / d)  # rescale ~1e-16 so the end lands on the tick
                durations[k] = t1 - t0
            else:
                t1 = t0 + d
            breaks.append(t0 + cuts[:-1])
            pieces.append(coeffs)
            t0 = t1
        knots.append(t0)
    if not pieces:
        raise ValueError("Nothing moves: every waypoint equals the previous one")
    all_breaks = np.concatenate([*breaks, [t0]])
    return ChainResult(
        trajectory=PiecewiseCubic(all_breaks, np.concatenate(pieces, axis=1), np.array(knots)),
        durations=durations,
    )
