"""Named-point moves for the cell: :class:`PointMovePlanner`, a ready-made ``move_planner``.

:class:`sw.cell.DriverCell` asks its ``move_planner`` for a :class:`sw.cell.PlannedMove` to a
named point from the current counter readings; this one plans a rest-to-rest move with the
duration planners (:mod:`sw.plan`), aligns it to the interpolator tick and quantises it into
segment records (:mod:`sw.segments`). It also stays importable as ``sw.cell.PointMovePlanner``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from sw.cell import CellError, PlannedMove, _positive

__all__ = ["PointMovePlanner"]


class PointMovePlanner:
    """A ``move_planner``: rest-to-rest moves to named points, planned and quantised.

    Parameters
    ----------
    points : mapping str -> sequence of float
        Point name → position per axis [axis unit].
    vmax, amax, jmax : sequence of float
        Per-axis limits [unit/s], [unit/s²], [unit/s³].
    steps_per_unit : sequence of float
        Motor steps per axis unit.
    tick_hz : float
        The core's interpolator tick rate [Hz] (``driver.info.tick_hz``).
    method : str
        Duration planner (:data:`sw.plan.PLANNERS`), ``optimal`` by default.
    """

    def __init__(self, points: Mapping[str, Sequence[float]], vmax: Sequence[float],
                 amax: Sequence[float], jmax: Sequence[float], steps_per_unit: Sequence[float],
                 tick_hz: float, method: str = "optimal") -> None:
        self._spu = np.asarray(steps_per_unit, dtype=float)
        n = self._spu.shape[0]
        self._points = {}
        for name, pos in points.items():
            p = np.asarray(pos, dtype=float)
            if p.shape != (n,) or not np.all(np.isfinite(p)):
                raise CellError(f"Point {name!r} must be {n} finite numbers, not {pos!r}")
            self._points[name] = p
        self._lim = tuple(np.asarray(v, dtype=float) for v in (vmax, amax, jmax))
        self._tick_hz = _positive("Tick rate [Hz]", tick_hz)
        self._method = method

    def __call__(self, point_name: str, start_steps: tuple[int, ...]) -> PlannedMove:
        from sw.formats import record_words
        from sw.plan.problem import PlanProblem
        from sw.plan.run import plan_problem
        from sw.segments import pack, quantise, records_positions

        if point_name not in self._points:
            raise CellError(f"Unknown point {point_name!r}; known: {', '.join(self._points)}")
        start = np.asarray(start_steps, dtype=float) / self._spu
        target = self._points[point_name]
        rw = record_words(len(self._spu))
        # Within half a step on every axis the counters already are where a move would end.
        if np.all(np.abs(np.asarray(start_steps) - target * self._spu) <= 0.5):
            return PlannedMove((), rw, tuple(start_steps), 0.0)
        problem = PlanProblem(np.stack([start, target]), *self._lim)
        res = plan_problem(problem, self._method, kinds=("stop", "stop"), show_progress=False,
                           tick_hz=self._tick_hz)
        records = quantise(res.trajectory, self._spu, self._tick_hz)
        end = tuple(int(v) for v in records_positions(records)[-1])
        return PlannedMove(tuple(pack(records)), rw, end, float(res.total_s))
