"""Run every benchmark module in ``bench/`` (or the ones named): ``python -m bench [NAME ...]``."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import time
from pathlib import Path

import bench


def main(argv: list[str] | None = None) -> int:
    """Run the benchmarks; exit status 1 if any raised."""
    names = sorted(m.name for m in pkgutil.iter_modules(bench.__path__)
                   if not m.name.startswith("_"))
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"benchmarks to run (default: all of {', '.join(names)})")
    parser.add_argument("--out", type=Path, default=bench.OUT_DIR, help="output directory")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in names]
    if unknown:
        parser.error(f"benchmark must be one of {', '.join(names)}, not {unknown[0]!r}")
    failed = []
    for name in args.names or names:
        mod = importlib.import_module(f"bench.{name}")
        if not hasattr(mod, "run"):
            continue
        print(f"== bench {name} ==", flush=True)
        t0 = time.perf_counter()
        try:
            mod.run(args.out)
        except Exception as exc:  # report and continue with the other benchmarks
            print(f"bench {name} FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
            failed.append(name)
        print(f"== {name}: {time.perf_counter() - t0:.1f} s ==\n", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
