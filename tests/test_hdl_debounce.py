"""Debouncer (``hdl.inputs``) with ``debounce`` changing at run time, even every cycle.

``tests/test_hdl_inputs.py`` checks the documented latencies and a few setting changes; this
file drives random settings (0 and 1 included, full-scale values at a narrow width) and checks
every cycle against a per-cycle transcription of the ``hdl.inputs`` docstring and, for the whole
conditioner, against the golden model ``sim.model.inputs``.

Cycle convention: drive the inputs of cycle ``c``, read the (registered) outputs, tick.
"""

from __future__ import annotations

import random

import pytest
from amaranth.sim import Simulator

from hdl.inputs import Debouncer, InputConditioner
from sim.model.inputs import InputsModel


def reference_debouncer(i: list[int], debounce: list[int]) -> list[int]:
    """Accepted level per cycle: a run of ``i != level`` is accepted on the edge where its
    length reaches ``max(debounce, 1)`` (``debounce`` of that cycle)."""
    level, run, out = 0, 0, []
    for value, setting in zip(i, debounce, strict=True):
        out.append(level)
        if value == level:
            run = 0
        elif run + 1 >= max(setting, 1):
            level, run = value, 0
        else:
            run += 1
    return out


def run_debouncer(width: int, i: list[int], debounce: list[int]) -> list[int]:
    dut = Debouncer(width)
    out: list[int] = []

    async def bench(ctx):
        for value, setting in zip(i, debounce, strict=True):
            ctx.set(dut.i, value)
            ctx.set(dut.debounce, setting)
            out.append(ctx.get(dut.o))
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return out


def random_level(rng: random.Random, n: int, longest: int) -> list[int]:
    values, level = [], 0
    while len(values) < n:
        values += [level] * rng.choice([1, 1, 2, 3, 4, 6, 9, 15, 16, longest])
        level ^= 1
    return values[:n]


def random_setting(rng: random.Random, n: int, full_scale: int) -> list[int]:
    """Settings that hold, drift, or change every cycle; 0, 1 and full scale included."""
    out, value, every = [], rng.randint(0, 5), False
    for _ in range(n):
        if rng.random() < 0.02:
            every = not every
        if every or rng.random() < 0.03:
            value = min(rng.choice([0, 1, 1, 2, 3, 4, 5, 8, 15, 16, full_scale - 1]), full_scale)
        out.append(value)
    return out


@pytest.mark.parametrize(("width", "seed"), [(4, 1), (4, 2), (5, 3), (24, 4), (24, 5)])
def test_debouncer_with_changing_setting_matches_reference(width, seed):
    rng = random.Random(seed)
    n = 4000
    full = (1 << width) - 1
    i = random_level(rng, n, min(full + 3, 40))
    debounce = random_setting(rng, n, full)
    got = run_debouncer(width, i, debounce)
    expected = reference_debouncer(i, debounce)
    assert sum(1 for c in range(1, n) if expected[c] != expected[c - 1]) > 50, "weak sequence"
    bad = next((c for c in range(n) if got[c] != expected[c]), None)
    assert bad is None, (
        f"width {width} seed {seed}: cycle {bad}: RTL o={got[bad]}, reference {expected[bad]}; "
        f"i {i[bad - 5:bad + 1]}, debounce {debounce[bad - 5:bad + 1]}")


def test_conditioner_with_setting_changing_every_cycle_matches_model():
    rng = random.Random(7)
    n_axes, n = 1, 1500
    debounce = [rng.choice([0, 1, 2, 3, 4, 7]) for _ in range(n)]
    pin = random_level(rng, n, 12)
    dut = InputConditioner(n_axes=n_axes)
    seen: list[int] = []

    async def bench(ctx):
        for c in range(n):
            ctx.set(dut.material_pin, pin[c])
            ctx.set(dut.debounce, debounce[c])
            seen.append(ctx.get(dut.conditioned.material))
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    changes = [(c, debounce[c]) for c in range(1, n) if debounce[c] != debounce[c - 1]]
    model = InputsModel(n_axes, debounce=[(0, debounce[0]), *changes])
    pin_changes = [(c, v) for c, v in enumerate(pin) if c == 0 or v != pin[c - 1]]
    predicted = dict(model.condition("material", 0, pin_changes))
    level, expected = 0, []
    for c in range(n):
        level = predicted.get(c, level)
        expected.append(level)
    assert sum(1 for c in range(1, n) if expected[c] != expected[c - 1]) > 30, "weak sequence"
    bad = next((c for c in range(n) if seen[c] != expected[c]), None)
    assert bad is None, (
        f"cycle {bad}: RTL material={seen[bad]}, model {expected[bad]}; "
        f"pin {pin[bad - 8:bad + 1]}, debounce {debounce[bad - 8:bad + 1]}")
