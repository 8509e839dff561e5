"""The floors: imports only point down (sw ← hdl ← sim), checked by parsing every module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# folder → top-level packages it must never import
FORBIDDEN = {
    "sw": {"amaranth", "cocotb", "cocotb_tools", "cocotbext", "hdl", "sim"},
    "hdl": {"cocotb", "cocotb_tools", "cocotbext", "sim"},
    "sim/model": {"amaranth", "cocotb", "cocotb_tools", "cocotbext"},
}


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


@pytest.mark.parametrize("folder", sorted(FORBIDDEN))
def test_no_upward_imports(folder: str) -> None:
    root = REPO / folder
    files = sorted(root.rglob("*.py"))
    if folder == "sw":
        assert files, "sw/ has no modules?"
    bad = [
        f"{p.relative_to(REPO)}:{line}: import {name}"
        for p in files
        for line, name in _imports(p)
        if name.split(".")[0] in FORBIDDEN[folder]
    ]
    assert not bad, f"{folder}/ must not import {sorted(FORBIDDEN[folder])}:\n" + "\n".join(bad)


def test_the_scan_sees_imports(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text("import os\nfrom amaranth.lib import wiring\ndef f():\n    import sim.cli\n")
    assert [n for _, n in _imports(probe)] == ["os", "amaranth.lib", "sim.cli"]
