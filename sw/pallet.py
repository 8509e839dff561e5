"""Palletising patterns: rows x columns x layers of boxes expanded into work-cycle waypoints.

Geometry (job units: x, y, z in the job's length unit, e.g. mm; r in degrees)
------------------------------------------------------------------------------
- ``origin`` is the pallet corner the grid starts from, its z the pallet's top surface.
- On layer 0 a box covers ``box_size[0]`` along x and ``box_size[1]`` along y; ``columns``
  boxes run along x and ``rows`` along y, ``gap`` apart. With ``rotate_alternate_layers`` the
  odd layers are turned 90 degrees about z (r = ``place_r + 90``): the footprint becomes
  ``(box_size[1], box_size[0])`` and the grid is transposed (``rows`` along x, ``columns``
  along y), so the layers interlock; the two extents agree when
  ``columns * box_size[0] == rows * box_size[1]``.
- The z of a waypoint is where the gripper holds a box: its top face. Box ``layer`` k is placed
  at ``z = origin_z + (k + 1) * box_size[2]``; the pick station's ``pick`` pose is given.
- Boxes are placed layer by layer, row by row from the origin corner (box 0 first).

Each box expands into six waypoints: ``pick`` (stop) -> ``lift`` (via, ``approach_height``
above the pick) -> ``above_place`` (via, ``approach_height`` above the place point) -> ``place``
(stop) -> ``retreat`` (via, back up) -> ``return`` (stop, above the pick station, where the next
cycle waits for material). ``approach_height`` must exceed the box height, so a held box clears
the boxes already standing on the layer being built.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from sw.supervisor import CycleTargets
from sw.teach.store import TeachPoint

__all__ = ["AXES", "ROLES", "BoxSlot", "PalletError", "PalletPattern", "Waypoint"]

AXES = ("x", "y", "z", "r")
"""Axis order of every position tuple: x, y, z [length unit], r [degrees]."""

ROLES = ("pick", "lift", "above_place", "place", "retreat", "return")
"""The waypoints of one box's cycle, in order."""

_KINDS = {"pick": "stop", "lift": "via", "above_place": "via", "place": "stop",
          "retreat": "via", "return": "stop"}
_MAX_COUNT = 1000


class PalletError(ValueError):
    """An invalid pallet pattern; the message names the field, the value and what is allowed."""


@dataclass(frozen=True)
class BoxSlot:
    """Where one box goes: its number, grid cell, centre (x, y), top face z and rotation r."""

    index: int
    layer: int
    row: int
    column: int
    x: float
    y: float
    z: float
    r: float


@dataclass(frozen=True)
class Waypoint:
    """One waypoint of the work cycle.

    Attributes
    ----------
    name : str
        ``box<NNN>.<role>``, unique in the pattern.
    box : int
        0-based box number in placing order.
    role : str
        One of :data:`ROLES`.
    position : tuple[float, float, float, float]
        x, y, z [length unit], r [degrees].
    kind : str
        ``"stop"`` (axes at rest: gripper actions, waiting) or ``"via"`` (passed moving).
    """

    name: str
    box: int
    role: str
    position: tuple[float, float, float, float]
    kind: str


def _count(name: str, v: object) -> int:
    if type(v) is not int or not 1 <= v <= _MAX_COUNT:
        raise PalletError(f"{name} must be an integer in 1..{_MAX_COUNT}, not {v!r}")
    return v


def _finite(name: str, v: object, positive: bool = False, nonnegative: bool = False) -> float:
    ok = type(v) in (int, float) and math.isfinite(v)
    if ok and positive:
        ok = v > 0
    if ok and nonnegative:
        ok = v >= 0
    if not ok:
        what = "a positive" if positive else "a non-negative" if nonnegative else "a"
        raise PalletError(f"{name} must be {what} finite number, not {v!r}")
    return float(v)


def _vector(name: str, v: object, n: int, positive: bool = False) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise PalletError(f"{name} must be a sequence of {n} numbers, not {v!r}")
    return tuple(_finite(f"{name}[{i}]", x, positive=positive) for i, x in enumerate(v))


@dataclass(frozen=True)
class PalletPattern:
    """A palletising pattern; validated on construction (raises :class:`PalletError`).

    Parameters
    ----------
    rows, columns, layers : int
        Boxes along y and along x on layer 0, and the number of layers (each 1..1000).
    box_size : (float, float, float)
        Box extent along x, y, z on layer 0 [length unit], positive.
    origin : (float, float, float)
        Pallet corner x, y and top surface z [length unit].
    pick : (float, float, float, float)
        Gripper pose x, y, z, r at the pick station (z: top face of the box there).
    approach_height : float
        Height of the lift / approach waypoints above the pick / place point [length unit];
        greater than ``box_size[2]``.
    travel : mapping "x"|"y"|"z"|"r" -> (min, max)
        Travel range of each axis [length unit or degrees]; every waypoint must lie inside.
    rotate_alternate_layers : bool
        Turn odd layers 90 degrees about z (interlocking stack).
    place_r : float
        Rotation r of layer-0 boxes [degrees].
    gap : float
        Spacing between neighbouring boxes [length unit], non-negative.
    """

    rows: int
    columns: int
    layers: int
    box_size: tuple[float, float, float]
    origin: tuple[float, float, float]
    pick: tuple[float, float, float, float]
    approach_height: float
    travel: Mapping[str, tuple[float, float]]
    rotate_alternate_layers: bool = True
    place_r: float = 0.0
    gap: float = 0.0

    def __post_init__(self) -> None:
        for name in ("rows", "columns", "layers"):
            _count(name.capitalize(), getattr(self, name))
        size = _vector("Box size", self.box_size, 3, positive=True)
        object.__setattr__(self, "box_size", size)
        object.__setattr__(self, "origin", _vector("Origin", self.origin, 3))
        object.__setattr__(self, "pick", _vector("Pick pose", self.pick, 4))
        approach = _finite("Approach height", self.approach_height, positive=True)
        if approach <= size[2]:
            raise PalletError(f"Approach height must exceed the box height {size[2]} so a held "
                              f"box clears the boxes on the layer being built, not {approach!r}")
        object.__setattr__(self, "approach_height", approach)
        object.__setattr__(self, "gap", _finite("Gap", self.gap, nonnegative=True))
        object.__setattr__(self, "place_r", _finite("Place rotation r", self.place_r))
        if not isinstance(self.rotate_alternate_layers, bool):
            raise PalletError(f"rotate_alternate_layers must be a bool, "
                              f"not {self.rotate_alternate_layers!r}")
        if not isinstance(self.travel, Mapping) or set(self.travel) != set(AXES):
            got = sorted(self.travel) if isinstance(self.travel, Mapping) else self.travel
            raise PalletError(f"Travel must map exactly the axes {list(AXES)} to (min, max), "
                              f"not {got!r}")
        travel = {}
        for axis in AXES:
            lo, hi = _vector(f"Travel of {axis}", self.travel[axis], 2)
            if not lo < hi:
                raise PalletError(f"Travel of {axis} must have min < max, not {(lo, hi)!r}")
            travel[axis] = (lo, hi)
        object.__setattr__(self, "travel", travel)
        for wp in self.waypoints():
            for axis, v in zip(AXES, wp.position, strict=True):
                lo, hi = travel[axis]
                if not lo <= v <= hi:
                    slot = self.slots()[wp.box]
                    raise PalletError(
                        f"Box {wp.box} (layer {slot.layer}, row {slot.row}, column "
                        f"{slot.column}) {wp.role} waypoint: {axis} = {v!r} is outside the "
                        f"travel range {lo}..{hi}")

    @property
    def n_boxes(self) -> int:
        """Boxes on the full pallet."""
        return self.rows * self.columns * self.layers

    def slots(self) -> list[BoxSlot]:
        """Every box's slot in placing order."""
        bx, by, bz = self.box_size
        ox, oy, oz = self.origin
        out = []
        for layer in range(self.layers):
            turned = self.rotate_alternate_layers and layer % 2 == 1
            # A turned layer is the transposed grid of the turned footprint.
            fx, fy = (by, bx) if turned else (bx, by)
            nx, ny = (self.rows, self.columns) if turned else (self.columns, self.rows)
            r = self.place_r + (90.0 if turned else 0.0)
            z = oz + (layer + 1) * bz
            for j in range(ny):
                for i in range(nx):
                    row, col = (i, j) if turned else (j, i)
                    out.append(BoxSlot(len(out), layer, row, col,
                                       ox + (i + 0.5) * fx + i * self.gap,
                                       oy + (j + 0.5) * fy + j * self.gap, z, r))
        return out

    def waypoints(self) -> list[Waypoint]:
        """Six waypoints per box (see :data:`ROLES`), all boxes in placing order."""
        px, py, pz, pr = self.pick
        h = self.approach_height
        out = []
        for s in self.slots():
            poses = {
                "pick": (px, py, pz, pr),
                "lift": (px, py, pz + h, pr),
                "above_place": (s.x, s.y, s.z + h, s.r),
                "place": (s.x, s.y, s.z, s.r),
                "retreat": (s.x, s.y, s.z + h, s.r),
                "return": (px, py, pz + h, pr),
            }
            out.extend(Waypoint(f"box{s.index:03d}.{role}", s.index, role, poses[role],
                                _KINDS[role]) for role in ROLES)
        return out

    def cycle_targets(self) -> list[CycleTargets]:
        """One :class:`~sw.supervisor.CycleTargets` per box, naming its waypoints."""
        return [CycleTargets(*(f"box{i:03d}.{role}" for role in ROLES))
                for i in range(self.n_boxes)]

    def teach_points(self, steps_per_unit: Sequence[float]) -> list[TeachPoint]:
        """The waypoints as teach points (labelled by name), for storing as a program."""
        return [TeachPoint.from_units(wp.position, steps_per_unit, wp.kind, wp.name)
                for wp in self.waypoints()]
