"""``packmotion pallet``: a pallet pattern expanded into work cycles, planned with baseline and
optimal (synchronised, exactly checked), reported as per-box cycle time and boxes per hour.

The pattern: :data:`sw.pallet_job.DEFAULT_PALLET`, then the ``[pallet]`` table of ``--pattern
FILE`` (TOML), then the options given here. The cycle and its timing: :mod:`sw.pallet_job`.
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

from sim.commands import DEFAULT_JOB, CommandError
from sw.job import load_job
from sw.pallet import PalletError
from sw.pallet_job import DEFAULT_PALLET, load_pallet_table, pallet_for_job, plan_pallet
from sw.plan import DURATION_METHODS
from sw.regmap import REGMAP

__all__ = ["CORE_TICK_HZ", "add_parser", "run"]

_CFG = REGMAP.by_name("CONFIG").unpack(REGMAP.by_name("CONFIG").reset or 0)
CORE_TICK_HZ = (REGMAP.by_name("CLK_HZ").reset or 0) / 2 ** _CFG["tick_log2"]
"""The motion core's interpolator tick rate at its reset configuration [Hz] (50 MHz / 2**10)."""

# PalletError messages start with the field; name the option that sets it.
_OPTION_OF = {"Rows": "--rows", "Columns": "--columns", "Layers": "--layers",
              "Box size": "--box-size", "Origin": "--origin", "Pick pose": "--pick",
              "Approach height": "--approach-height", "Gap": "--gap",
              "Place rotation r": "--place-r", "Gripper time": "--gripper-s"}


def _number(kind: str) -> object:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a {kind} number, not {text!r}") from None
        ok = math.isfinite(v) and (v > 0 if kind == "positive" else
                                   v >= 0 if kind == "non-negative" else True)
        if not ok:
            raise argparse.ArgumentTypeError(f"must be a {kind} number, not {text!r}")
        return v

    return parse


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer in 1..1000, not {text!r}") from None
    if not 1 <= v <= 1000:
        raise argparse.ArgumentTypeError(f"must be an integer in 1..1000, not {text!r}")
    return v


def _methods(text: str) -> list[str]:
    names = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in names if m not in DURATION_METHODS]
    if not names or bad:
        raise argparse.ArgumentTypeError(f"must be a comma-separated list of "
                                         f"{', '.join(DURATION_METHODS)}, not {text!r}")
    return names


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``pallet``."""
    d = DEFAULT_PALLET
    p = subparsers.add_parser("pallet", help="plan a palletising pattern box by box: cycle "
                              "time and boxes/hour, baseline vs optimal", description=__doc__)
    p.add_argument("job", nargs="?", type=Path, default=DEFAULT_JOB,
                   help="job file: axes x, y, z, r with limits and travel (default: seed)")
    p.add_argument("--pattern", type=Path, metavar="FILE",
                   help="TOML file with a [pallet] table (keys as the options below)")
    p.add_argument("--rows", type=_count, help=f"boxes along y on layer 0 ({d['rows']})")
    p.add_argument("--columns", type=_count, help=f"boxes along x on layer 0 ({d['columns']})")
    p.add_argument("--layers", type=_count, help=f"layers ({d['layers']})")
    p.add_argument("--box-size", type=_number("positive"), nargs=3, metavar=("X", "Y", "Z"),
                   help=f"box extent on layer 0 [job unit] {d['box_size']}")
    p.add_argument("--origin", type=_number("finite"), nargs=3, metavar=("X", "Y", "Z"),
                   help=f"pallet corner and top surface {d['origin']}")
    p.add_argument("--pick", type=_number("finite"), nargs=4, metavar=("X", "Y", "Z", "R"),
                   help=f"gripper pose at the pick station {d['pick']}")
    p.add_argument("--approach-height", type=_number("positive"),
                   help=f"lift / approach height above pick and place ({d['approach_height']})")
    p.add_argument("--gap", type=_number("non-negative"), help=f"box spacing ({d['gap']})")
    p.add_argument("--place-r", type=_number("finite"), help=f"layer-0 rotation ({d['place_r']})")
    p.add_argument("--no-rotate", action="store_true",
                   help="do not turn odd layers by 90 degrees")
    p.add_argument("--gripper-s", type=_number("non-negative"), default=0.2,
                   help="time of one gripper close or open [s] (0.2)")
    p.add_argument("--methods", type=_methods, default=["baseline", "optimal"],
                   help="planners to compare, comma separated (baseline,optimal)")
    p.add_argument("--tick-hz", type=_number("non-negative"), default=CORE_TICK_HZ,
                   metavar="HZ", help=f"round segments up to whole ticks (default: the core's "
                   f"{CORE_TICK_HZ:g} Hz; 0 = no rounding)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=run)
    return p


def _overrides(args: argparse.Namespace) -> dict[str, object]:
    out: dict[str, object] = {}
    for key in ("rows", "columns", "layers", "approach_height", "gap", "place_r"):
        if getattr(args, key) is not None:
            out[key] = getattr(args, key)
    for key in ("box_size", "origin", "pick"):
        if getattr(args, key) is not None:
            out[key] = tuple(getattr(args, key))
    if args.no_rotate:
        out["rotate_alternate_layers"] = False
    return out


def _named(exc: PalletError) -> str:
    msg = str(exc)
    for field, option in _OPTION_OF.items():
        if re.match(rf"{re.escape(field)}\b", msg):
            return f"{option}: {msg}"
    # A waypoint outside the travel: the pick station's are set by --pick (and the approach
    # height), the pallet's by where and how high the stack is.
    role = re.search(r"\) (\w+) waypoint:", msg)
    if role:
        opts = ("--pick, --approach-height" if role.group(1) in ("pick", "lift", "return")
                else "--origin, --box-size, --rows, --columns, --layers, --approach-height")
        return f"{opts}: {msg}"
    return msg


def run(args: argparse.Namespace) -> int:
    """Plan the pattern, print a table (or JSON); exit status 0."""
    job = load_job(args.job)
    try:
        table = load_pallet_table(args.pattern) if args.pattern is not None else {}
        pattern = pallet_for_job(job, table, _overrides(args))
        plan = plan_pallet(job, pattern, args.methods, gripper_s=args.gripper_s,
                           tick_hz=args.tick_hz or None)
    except PalletError as exc:
        raise CommandError(_named(exc)) from None
    methods = args.methods
    slots = pattern.slots()
    if args.json:
        print(json.dumps({
            "job": job.source, "pattern_file": None if args.pattern is None else str(args.pattern),
            "pattern": {"rows": pattern.rows, "columns": pattern.columns,
                        "layers": pattern.layers, "box_size": list(pattern.box_size),
                        "origin": list(pattern.origin), "pick": list(pattern.pick),
                        "approach_height": pattern.approach_height, "gap": pattern.gap,
                        "place_r": pattern.place_r,
                        "rotate_alternate_layers": pattern.rotate_alternate_layers},
            "n_boxes": pattern.n_boxes, "gripper_s": plan.gripper_s, "tick_hz": plan.tick_hz,
            "methods": {m: {
                "boxes": [{"box": c.box, "layer": slots[c.box].layer, "row": slots[c.box].row,
                           "column": slots[c.box].column, "move_s": c.move_s,
                           "cycle_s": c.cycle_s, "feasible": c.feasible,
                           "max_ratio": c.max_ratio} for c in plan.cycles[m]],
                "mean_cycle_s": plan.total_s(m) / pattern.n_boxes,
                "pallet_s": plan.total_s(m), "boxes_per_hour": plan.boxes_per_hour(m),
                "wall_s": plan.wall_s[m]} for m in methods},
        }))
        return 0
    p = pattern
    print(f"job {job.name} ({job.source}): pallet {p.rows} rows x {p.columns} columns x "
          f"{p.layers} layers = {p.n_boxes} boxes, gripper {plan.gripper_s:g} s per action, "
          f"ticks {'none' if plan.tick_hz is None else f'{plan.tick_hz:g} Hz'}")
    print(f"{'box':>4} {'layer':>5} {'row':>4} {'col':>4} "
          + " ".join(f"{m + ' cycle_s':>18}" for m in methods))
    for i, s in enumerate(slots):
        print(f"{i:4d} {s.layer:5d} {s.row:4d} {s.column:4d} "
              + " ".join(f"{plan.cycles[m][i].cycle_s:18.4f}" for m in methods))
    print(f"{'method':<10} {'mean_cycle_s':>12} {'pallet_s':>10} {'boxes/h':>9} {'max v':>7} "
          f"{'max a':>7} {'max j':>7} {'wall_s':>7}")
    for m in methods:
        worst = {k: max(c.max_ratio[k] for c in plan.cycles[m]) for k in ("v", "a", "j")}
        print(f"{m:<10} {plan.total_s(m) / p.n_boxes:12.4f} {plan.total_s(m):10.3f} "
              f"{plan.boxes_per_hour(m):9.2f} {worst['v']:7.4f} {worst['a']:7.4f} "
              f"{worst['j']:7.4f} {plan.wall_s[m]:7.2f}")
    if len(methods) > 1:
        a, b = methods[0], methods[-1]
        gain = plan.boxes_per_hour(b) / plan.boxes_per_hour(a) - 1
        print(f"throughput {b} vs {a}: {gain:+.1%} boxes/h")
    return 0
