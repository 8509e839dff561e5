"""Write the motion core's Verilog: ``python -m hdl.build --out build/motion_core.v``.

The hardware build is 50 MHz with ``tick_log2 = 10`` (48.8 kHz interpolation); every parameter
can be overridden for co-simulation builds. The top module is named ``motion_core``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from amaranth.back import verilog

from .top import MotionCore

__all__ = ["HARDWARE", "ICE40", "ICE40_1AXIS", "ICE40_2AXIS", "generate", "main"]

HARDWARE = {"clk_hz": 50_000_000, "tick_log2": 10, "axes": 4, "fifo_depth": 256, "area_first": 0}
"""Parameters of the hardware build (the ECP5 figures of ``python -m sim.synth``)."""

ICE40 = {**HARDWARE, "fifo_depth": 32, "area_first": 1}
"""Parameters of the iCE40 HX8K build: a 32-record segment FIFO (4 of the 32 SB_RAM40_4K:
the other 28 hold the area-first blocks' memories) and the area-first blocks (fewer logic
cells; the cycle rules they change are in :mod:`hdl.datapath`), the rest as
:data:`HARDWARE`."""

ICE40_2AXIS = {**ICE40, "axes": 2, "fifo_depth": 64}
""":data:`ICE40` with two axes and a 64-record FIFO (its records are about half as long)."""

ICE40_1AXIS = {**ICE40, "axes": 1, "fifo_depth": 64}
""":data:`ICE40` with one axis and a 64-record FIFO."""


def generate(out: Path, name: str = "motion_core", **params: int) -> Path:
    """Convert :class:`MotionCore` with ``params`` (default :data:`HARDWARE`) to Verilog."""
    core = MotionCore(**{**HARDWARE, **params})
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(verilog.convert(core, name=name, emit_src=False))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hdl.build", description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("build/motion_core.v"))
    for key, value in HARDWARE.items():
        ap.add_argument(f"--{key.replace('_', '-')}", type=int, default=value)
    args = ap.parse_args(argv)
    params = {k: getattr(args, k) for k in HARDWARE}
    try:
        path = generate(args.out, **params)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path} ({', '.join(f'{k}={v}' for k, v in params.items())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
