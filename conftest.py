"""Project-wide pytest options: ``--run-slow`` enables the long variants (``make test-long``).

Every design a test elaborates reads a collided block-RAM word as garbage (``hdl.bram``), so
the behaviour tests show that no block uses one."""

from __future__ import annotations

import pytest

from hdl.bram import poison_collisions


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--run-slow", action="store_true", help="run tests marked slow")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--run-slow"):
        return
    skip = pytest.mark.skip(reason="long variant: run with `make test-long`")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(autouse=True)
def _poison_ram_collisions():
    with poison_collisions():
        yield
