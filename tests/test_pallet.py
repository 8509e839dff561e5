"""Pallet patterns: slot geometry, rotated layers, per-box waypoints, validation messages."""

from __future__ import annotations

import itertools
import math

import pytest

from sw.pallet import ROLES, PalletError, PalletPattern
from sw.supervisor import CycleTargets

TRAVEL = {"x": (0.0, 2000.0), "y": (0.0, 1500.0), "z": (0.0, 1000.0), "r": (-180.0, 180.0)}


def pattern(**kw) -> PalletPattern:
    args = {"rows": 3, "columns": 2, "layers": 2, "box_size": (300.0, 200.0, 150.0),
            "origin": (100.0, 50.0, 0.0), "pick": (1500.0, 200.0, 300.0, 0.0),
            "approach_height": 200.0, "travel": TRAVEL}
    args.update(kw)
    return PalletPattern(**args)


def test_slots_of_an_interlocking_2x3_pattern() -> None:
    p = pattern()
    got = [(s.layer, s.row, s.column, s.x, s.y, s.z, s.r) for s in p.slots()]
    # Worked by hand: layer 0 boxes 300 x 200 (2 along x, 3 along y); layer 1 turned 90 deg,
    # footprint 200 x 300 (3 along x, 2 along y); both layers cover 600 x 600 from (100, 50).
    assert got == [
        (0, 0, 0, 250.0, 150.0, 150.0, 0.0), (0, 0, 1, 550.0, 150.0, 150.0, 0.0),
        (0, 1, 0, 250.0, 350.0, 150.0, 0.0), (0, 1, 1, 550.0, 350.0, 150.0, 0.0),
        (0, 2, 0, 250.0, 550.0, 150.0, 0.0), (0, 2, 1, 550.0, 550.0, 150.0, 0.0),
        (1, 0, 0, 200.0, 200.0, 300.0, 90.0), (1, 1, 0, 400.0, 200.0, 300.0, 90.0),
        (1, 2, 0, 600.0, 200.0, 300.0, 90.0), (1, 0, 1, 200.0, 500.0, 300.0, 90.0),
        (1, 1, 1, 400.0, 500.0, 300.0, 90.0), (1, 2, 1, 600.0, 500.0, 300.0, 90.0),
    ], got
    assert [s.index for s in p.slots()] == list(range(12)) and p.n_boxes == 12


def test_footprints_never_overlap_and_stay_on_the_pallet() -> None:
    p = pattern(layers=4, gap=5.0)
    bx, by, _ = p.box_size
    for layer, group in itertools.groupby(p.slots(), key=lambda s: s.layer):
        boxes = list(group)
        fx, fy = (by, bx) if layer % 2 else (bx, by)
        for a, b in itertools.combinations(boxes, 2):
            assert abs(a.x - b.x) >= fx + 5.0 - 1e-9 or abs(a.y - b.y) >= fy + 5.0 - 1e-9, (a, b)
        for s in boxes:
            assert 100.0 <= s.x - fx / 2 and s.x + fx / 2 <= 100.0 + 600.0 + 10.0, s
            assert 50.0 <= s.y - fy / 2 and s.y + fy / 2 <= 50.0 + 600.0 + 10.0, s
            assert s.z == 150.0 * (layer + 1), s


def test_waypoints_of_first_and_last_box() -> None:
    p = pattern()
    wps = p.waypoints()
    assert len(wps) == 12 * 6 and len({w.name for w in wps}) == len(wps)
    first = [(w.name, w.role, w.position, w.kind) for w in wps[:6]]
    assert first == [
        ("box000.pick", "pick", (1500.0, 200.0, 300.0, 0.0), "stop"),
        ("box000.lift", "lift", (1500.0, 200.0, 500.0, 0.0), "via"),
        ("box000.above_place", "above_place", (250.0, 150.0, 350.0, 0.0), "via"),
        ("box000.place", "place", (250.0, 150.0, 150.0, 0.0), "stop"),
        ("box000.retreat", "retreat", (250.0, 150.0, 350.0, 0.0), "via"),
        ("box000.return", "return", (1500.0, 200.0, 500.0, 0.0), "stop"),
    ], first
    last = {w.role: w.position for w in wps[-6:]}
    assert last["place"] == (600.0, 500.0, 300.0, 90.0)
    assert last["above_place"] == (600.0, 500.0, 500.0, 90.0)
    assert [w.role for w in wps[-6:]] == list(ROLES)


def test_without_rotation_layers_repeat_the_grid() -> None:
    p = pattern(rotate_alternate_layers=False, place_r=-45.0)
    s = p.slots()
    assert [(a.x, a.y) for a in s[:6]] == [(b.x, b.y) for b in s[6:]]
    assert {a.r for a in s} == {-45.0}


def test_gap_spaces_the_boxes() -> None:
    s = pattern(gap=10.0, layers=1).slots()
    assert (s[0].x, s[1].x, s[2].y, s[4].y) == (250.0, 560.0, 360.0, 570.0)


def test_largest_stack_that_fits_the_z_travel() -> None:
    assert pattern(layers=5).waypoints()[-4].position[2] == 950.0


def test_cycle_targets_name_existing_waypoints() -> None:
    p = pattern()
    names = {w.name for w in p.waypoints()}
    targets = p.cycle_targets()
    assert len(targets) == 12
    assert targets[3] == CycleTargets("box003.pick", "box003.lift", "box003.above_place",
                                      "box003.place", "box003.retreat", "box003.return")
    for t in targets:
        assert {t.pick, t.lift, t.above_place, t.place, t.retreat, t.back} <= names


def test_teach_points_in_steps() -> None:
    pts = pattern().teach_points([80.0, 80.0, 400.0, 10.0])
    assert len(pts) == 72
    assert pts[2].steps == (20000, 12000, 140000, 0) and pts[2].kind == "via"
    assert pts[2].label == "box000.above_place"
    assert pts[-3].steps == (48000, 40000, 120000, 900)


@pytest.mark.parametrize(("kw", "message"), [
    ({"rows": 0}, r"Rows must be an integer in 1\.\.1000, not 0"),
    ({"columns": True}, r"Columns must be an integer in 1\.\.1000, not True"),
    ({"layers": 2.0}, r"Layers must be an integer in 1\.\.1000, not 2\.0"),
    ({"box_size": (300.0, -1.0, 150.0)}, r"Box size\[1\] must be a positive finite number, not -1"),
    ({"box_size": (300.0, 200.0)}, "Box size must be a sequence of 3 numbers"),
    ({"origin": (0.0, math.nan, 0.0)}, r"Origin\[1\] must be a finite number, not nan"),
    ({"pick": (0.0, 0.0, 0.0)}, "Pick pose must be a sequence of 4 numbers"),
    ({"approach_height": 150.0}, r"Approach height must exceed the box height 150\.0"),
    ({"approach_height": -5.0}, "Approach height must be a positive finite number"),
    ({"gap": -1.0}, "Gap must be a non-negative finite number, not -1"),
    ({"travel": {"x": (0, 1), "y": (0, 1), "z": (0, 1)}}, "Travel must map exactly the axes"),
    ({"travel": {**TRAVEL, "r": (10.0, -10.0)}}, r"Travel of r must have min < max"),
    ({"travel": {**TRAVEL, "z": (0.0, 499.0)}},
     r"Box 0 \(layer 0, row 0, column 0\) lift waypoint: z = 500\.0 is outside the travel "
     r"range 0\.0\.\.499\.0"),
    ({"travel": {**TRAVEL, "r": (-180.0, 45.0)}},
     r"Box 6 \(layer 1, row 0, column 0\) above_place waypoint: r = 90\.0 is outside"),
    # 6 layers: top place z = 6 * 150 = 900, approach at 1100 > 1000 (5 layers fit: 950)
    ({"layers": 6}, r"Box 30 \(layer 5, row 0, column 0\) above_place waypoint: z = 1100\.0 is "
     r"outside the travel range 0\.0\.\.1000\.0"),
    ({"origin": (-200.0, 50.0, 0.0)}, r"Box 0 .* above_place waypoint: x = -50\.0 is outside"),
])
def test_validation_names_field_value_and_range(kw: dict, message: str) -> None:
    with pytest.raises(PalletError, match=message):
        pattern(**kw)
