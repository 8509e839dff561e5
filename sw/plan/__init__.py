"""Minimum-time planners, registered by name and imported lazily.

Each registry entry maps a method name to ``"module:function"``. Duration planners (everything
but ``jerk-optimal``) have the signature

    plan_xxx(problem: PlanProblem, *, seed: int, budget: int, progress=None) -> PlannerOutput

(see :mod:`sw.plan.problem`). ``jerk-optimal`` builds its own trajectory; it is called as

    plan_jerk_optimal(problem, *, kinds, seed, budget, progress=None[, tick_hz=...])

(``kinds``: ``"stop"`` / ``"via"`` per waypoint; ``tick_hz`` only passed when asked for) and
returns a :class:`~sw.trajectory.PiecewiseCubic` whose ``knot_times`` are the waypoint times,
or an object with ``.trajectory`` (and optionally ``.evaluations``, ``.history``, ``.notes``).
:func:`sw.plan.run.plan_problem` checks either kind exactly and bounds it the same way.

Modules are imported only when their method is used, so a method
whose module does not exist yet is reported as unavailable instead of breaking the others.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

__all__ = ["DURATION_METHODS", "PLANNERS", "UnknownMethod", "available", "get_planner"]

PLANNERS: dict[str, str] = {
    "baseline": "sw.plan.baseline:plan_baseline",
    "ga": "sw.plan.ga:plan_ga",
    "paper-ga": "sw.plan.paper_ga:plan_paper_ga",
    "ga+": "sw.plan.ga_plus:plan_ga_plus",
    "optimal": "sw.plan.optimal:plan_optimal",
    "jerk-optimal": "sw.plan.jerk_optimal:plan_jerk_optimal",
}
"""Method name → ``"module:function"``."""

DURATION_METHODS = ("baseline", "ga", "paper-ga", "ga+", "optimal")
"""Methods that search segment durations of a spline model through :class:`PlanProblem`."""


class UnknownMethod(LookupError):
    """A method name that is not registered, or whose module cannot be imported."""


def get_planner(method: str) -> Callable[..., Any]:
    """The planner function registered as ``method``.

    Raises
    ------
    UnknownMethod
        If ``method`` is not registered or its module is missing.
    """
    if method not in PLANNERS:
        raise UnknownMethod(
            f"Planning method must be one of {', '.join(PLANNERS)}, not {method!r}"
        )
    module_name, func_name = PLANNERS[method].split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        raise UnknownMethod(f"Planning method {method!r} is not available yet ({exc})") from exc
    return getattr(module, func_name)


def available(method: str) -> bool:
    """Whether ``method``'s module can be imported."""
    try:
        get_planner(method)
    except UnknownMethod:
        return False
    return True
