"""The TOML job file: axes, the taught program and planner options, validated on load.

The format is documented in ``docs/job-format.md``. Validation happens once here, at the
boundary: every bad value raises :class:`JobError` naming the file, the field (``axes[1].max_jerk``,
``waypoints[3].z``), the value and what is allowed. Code that receives a :class:`Job` trusts it.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sw.plan import PLANNERS
from sw.spline import MODELS

__all__ = [
    "KINDS",
    "MODES",
    "Axis",
    "Job",
    "JobError",
    "PaperRow",
    "PlannerOptions",
    "Program",
    "load_job",
    "parse_job",
]

KINDS = ("stop", "via")
"""Waypoint kinds: ``stop`` (v = a = 0 there) or ``via`` (passed at speed)."""
MODES = ("sync", "per-axis")
"""Planning modes: one common set of segment times, or each axis alone (the paper's layout)."""
_METHODS = tuple(PLANNERS)
_MODELS = MODELS
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class JobError(ValueError):
    """A job file that cannot be used; the message names file, field, value and what is allowed."""


@dataclass(frozen=True)
class Axis:
    """One axis of the machine.

    Attributes
    ----------
    name : str
        Identifier used as the waypoint key (``x``, ``y``, ``z``, ``r``).
    unit : str
        Position unit of this axis (``deg``, ``mm``); every limit is in this unit.
    steps_per_unit : float
        Motor steps per unit [steps/unit].
    max_velocity, max_acceleration, max_jerk : float
        Limits [unit/s], [unit/s²], [unit/s³], positive.
    travel_min, travel_max : float
        Allowed position range [unit], ``travel_min < travel_max``.
    """

    name: str
    unit: str
    steps_per_unit: float
    max_velocity: float
    max_acceleration: float
    max_jerk: float
    travel_min: float
    travel_max: float


@dataclass(frozen=True)
class Program:
    """The taught points.

    Attributes
    ----------
    waypoints : ndarray, shape (n_points, n_axes)
        Positions [axis unit], columns in the order of ``Job.axes``.
    kinds : tuple of str
        ``"stop"`` or ``"via"`` per waypoint; the first and last are always ``"stop"``.
    """

    waypoints: np.ndarray
    kinds: tuple[str, ...]


@dataclass(frozen=True)
class PlannerOptions:
    """Defaults for ``packmotion plan`` (the command line overrides them).

    Attributes
    ----------
    method : str
        Planner name (see :data:`sw.plan.PLANNERS`).
    mode : str
        ``sync`` or ``per-axis``.
    seed : int
        Random seed (≥ 0).
    budget : int
        Fitness evaluations allowed (≥ 1).
    model : str
        Trajectory model, ``bspline`` or ``paper-literal``.
    """

    method: str = "optimal"
    mode: str = "sync"
    seed: int = 1
    budget: int = 20_000
    model: str = "bspline"


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Table 3, kept for comparison (``packmotion paper``).

    Attributes
    ----------
    axis : str
    method : int
        The paper's method number (1, 2 or 3).
    segment_s : tuple of float
        Segment times [s].
    stated_total_s : float
        The total the paper states [s] (not always the sum of its own row).
    """

    axis: str
    method: int
    segment_s: tuple[float, ...]
    stated_total_s: float


@dataclass(frozen=True)
class Job:
    """A validated job file."""

    name: str
    source: str
    description: str
    axes: tuple[Axis, ...]
    program: Program
    planner: PlannerOptions = field(default_factory=PlannerOptions)
    paper: tuple[PaperRow, ...] = ()

    @property
    def axis_names(self) -> list[str]:
        return [a.name for a in self.axes]

    @property
    def vmax(self) -> np.ndarray:
        """Velocity limits [unit/s], shape (n_axes,)."""
        return np.array([a.max_velocity for a in self.axes])

    @property
    def amax(self) -> np.ndarray:
        """Acceleration limits [unit/s²], shape (n_axes,)."""
        return np.array([a.max_acceleration for a in self.axes])

    @property
    def jmax(self) -> np.ndarray:
        """Jerk limits [unit/s³], shape (n_axes,)."""
        return np.array([a.max_jerk for a in self.axes])


class _Ctx:
    """Builds error messages of one form: ``<file>: <field> <problem>, not <value>``."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, fld: str, value: Any, allowed: str) -> JobError:
        return JobError(f"{self.source}: {fld} must be {allowed}, not {value!r}")

    def table(self, data: Any, fld: str, allowed_keys: dict[str, bool]) -> dict[str, Any]:
        """Check ``data`` is a table with only ``allowed_keys`` (key → required)."""
        if not isinstance(data, dict):
            raise self.fail(fld, data, "a table")
        for key in data:
            if key not in allowed_keys:
                raise JobError(
                    f"{self.source}: unknown key {_join(fld, key)!r}; allowed keys are "
                    f"{', '.join(allowed_keys)}"
                )
        for key, required in allowed_keys.items():
            if required and key not in data:
                raise JobError(f"{self.source}: {_join(fld, key)} is missing")
        return data

    def number(self, value: Any, fld: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(fld, value, "a number")
        if not math.isfinite(value):
            raise self.fail(fld, value, "a finite number")
        if positive and not value > 0:
            raise self.fail(fld, value, "a positive number")
        return float(value)

    def integer(self, value: Any, fld: str, lo: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < lo:
            raise self.fail(fld, value, f"an integer ≥ {lo}")
        return value

    def choice(self, value: Any, fld: str, options: tuple[str, ...]) -> str:
        if not isinstance(value, str) or value not in options:
            raise self.fail(fld, value, f"one of {', '.join(options)}")
        return value

    def text(self, value: Any, fld: str) -> str:
        if not isinstance(value, str):
            raise self.fail(fld, value, "a string")
        return value


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


_AXIS_KEYS = {
    "name": True, "unit": True, "steps_per_unit": True, "max_velocity": True,
    "max_acceleration": True, "max_jerk": True, "travel_min": True, "travel_max": True,
    "description": False,
}


def _axis(ctx: _Ctx, data: Any, i: int) -> Axis:
    f = f"axes[{i}]"
    d = ctx.table(data, f, _AXIS_KEYS)
    name = ctx.text(d["name"], f"{f}.name")
    if not _NAME.match(name) or name == "kind":
        raise ctx.fail(f"{f}.name", name, "an identifier (letters, digits, _) other than 'kind'")
    lo = ctx.number(d["travel_min"], f"{f}.travel_min")
    hi = ctx.number(d["travel_max"], f"{f}.travel_max")
    if not hi > lo:
        raise ctx.fail(f"{f}.travel_max", d["travel_max"], f"greater than travel_min ({lo!r})")
    if "description" in d:
        ctx.text(d["description"], f"{f}.description")
    return Axis(
        name=name,
        unit=ctx.text(d["unit"], f"{f}.unit"),
        steps_per_unit=ctx.number(d["steps_per_unit"], f"{f}.steps_per_unit", positive=True),
        max_velocity=ctx.number(d["max_velocity"], f"{f}.max_velocity", positive=True),
        max_acceleration=ctx.number(d["max_acceleration"], f"{f}.max_acceleration", positive=True),
        max_jerk=ctx.number(d["max_jerk"], f"{f}.max_jerk", positive=True),
        travel_min=lo,
        travel_max=hi,
    )


def _program(ctx: _Ctx, data: Any, axes: tuple[Axis, ...]) -> Program:
    if not isinstance(data, list) or len(data) < 2:
        n = len(data) if isinstance(data, list) else data
        raise ctx.fail("waypoints", n, "an array of at least 2 tables ([[waypoints]])")
    keys = {a.name: True for a in axes} | {"kind": False}
    rows = []
    kinds = []
    last = len(data) - 1
    for i, point in enumerate(data):
        f = f"waypoints[{i}]"
        d = ctx.table(point, f, keys)
        row = []
        for a in axes:
            v = ctx.number(d[a.name], f"{f}.{a.name}")
            if not a.travel_min <= v <= a.travel_max:
                raise ctx.fail(
                    f"{f}.{a.name}", d[a.name],
                    f"within the travel range {a.travel_min!r} .. {a.travel_max!r} {a.unit}",
                )
            row.append(v)
        default = "stop" if i in (0, last) else "via"
        kind = ctx.choice(d.get("kind", default), f"{f}.kind", KINDS)
        if i in (0, last) and kind != "stop":
            raise ctx.fail(f"{f}.kind", kind, "'stop' (the first and last waypoints stop)")
        rows.append(row)
        kinds.append(kind)
    q = np.array(rows, dtype=float)
    if np.all(q == q[0]):
        raise ctx.fail("waypoints", f"{len(rows)} identical points",
                       "a program that moves at least one axis")
    return Program(q, tuple(kinds))


def _planner(ctx: _Ctx, data: Any) -> PlannerOptions:
    d = ctx.table(data, "planner", dict.fromkeys(("method", "mode", "seed", "budget", "model"),
                                                 False))
    base = PlannerOptions()
    return PlannerOptions(
        method=ctx.choice(d.get("method", base.method), "planner.method", _METHODS),
        mode=ctx.choice(d.get("mode", base.mode), "planner.mode", MODES),
        seed=ctx.integer(d.get("seed", base.seed), "planner.seed", 0),
        budget=ctx.integer(d.get("budget", base.budget), "planner.budget", 1),
        model=ctx.choice(d.get("model", base.model), "planner.model", _MODELS),
    )


def _paper(ctx: _Ctx, data: Any, axes: tuple[Axis, ...], n_seg: int) -> tuple[PaperRow, ...]:
    d = ctx.table(data, "paper", {"source": False, "times": False})
    if "source" in d:
        ctx.text(d["source"], "paper.source")
    rows = d.get("times", [])
    if not isinstance(rows, list):
        raise ctx.fail("paper.times", rows, "an array of tables ([[paper.times]])")
    out = []
    names = tuple(a.name for a in axes)
    for i, row in enumerate(rows):
        f = f"paper.times[{i}]"
        r = ctx.table(row, f, {"axis": True, "method": True, "segment_s": True,
                               "stated_total_s": True})
        seg = r["segment_s"]
        if not isinstance(seg, list) or len(seg) != n_seg:
            raise ctx.fail(f"{f}.segment_s", seg, f"an array of {n_seg} durations [s]")
        out.append(PaperRow(
            axis=ctx.choice(r["axis"], f"{f}.axis", names),
            method=ctx.integer(r["method"], f"{f}.method", 1),
            segment_s=tuple(ctx.number(s, f"{f}.segment_s[{k}]", positive=True)
                            for k, s in enumerate(seg)),
            stated_total_s=ctx.number(r["stated_total_s"], f"{f}.stated_total_s", positive=True),
        ))
    return tuple(out)


def parse_job(data: dict[str, Any], source: str = "<job>") -> Job:
    """Validate a parsed TOML document and build the :class:`Job`.

    Raises
    ------
    JobError
        On the first bad value, naming ``source``, the field, the value and what is allowed.
    """
    ctx = _Ctx(source)
    top = ctx.table(data, "", {"job": False, "axes": True, "waypoints": True, "planner": False,
                               "paper": False})
    meta = ctx.table(top.get("job", {}), "job", {"name": False, "description": False})
    axes_data = top["axes"]
    if not isinstance(axes_data, list) or not axes_data:
        raise ctx.fail("axes", axes_data, "a non-empty array of tables ([[axes]])")
    axes = tuple(_axis(ctx, a, i) for i, a in enumerate(axes_data))
    seen: set[str] = set()
    for i, a in enumerate(axes):
        if a.name in seen:
            raise ctx.fail(f"axes[{i}].name", a.name, "unique among the axes")
        seen.add(a.name)
    program = _program(ctx, top["waypoints"], axes)
    planner = _planner(ctx, top.get("planner", {}))
    paper = _paper(ctx, top.get("paper", {}), axes, program.waypoints.shape[0] - 1)
    return Job(
        name=ctx.text(meta.get("name", Path(source).stem), "job.name"),
        source=source,
        description=ctx.text(meta.get("description", ""), "job.description"),
        axes=axes,
        program=program,
        planner=planner,
        paper=paper,
    )


def load_job(path: str | Path) -> Job:
    """Read and validate the job file at ``path`` (see :func:`parse_job`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise JobError(f"{p}: cannot read the job file ({exc.strerror})") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise JobError(f"{p}: not valid TOML ({exc})") from exc
    return parse_job(data, str(p))
