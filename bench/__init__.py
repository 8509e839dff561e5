"""Benchmarks: each module here defines ``run(out_dir: Path) -> dict``.

``python -m bench`` (``make bench``) runs every one (or those named on the command line); each
prints a table and writes ``build/bench/<name>.json``. Add a benchmark by adding a module.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

__all__ = ["OUT_DIR", "write_json"]

OUT_DIR = Path(__file__).resolve().parent.parent / "build" / "bench"
"""Where benchmark results go."""


def write_json(name: str, data: dict[str, Any], out_dir: Path = OUT_DIR) -> Path:
    """Write ``data`` to ``<out_dir>/<name>.json`` and return the path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.json"
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    return path
