"""``hdl.magnitude.beyond`` against Python's ``abs(x) > limit << shift`` on edge and random values.

These are the velocity checks of the datapath (``VMAX`` against records, forward differences
and jog targets), so every width and shift the datapath uses is covered.
"""

from __future__ import annotations

import random

import pytest
from amaranth import Module, Signal, signed
from amaranth.sim import Simulator

from hdl.magnitude import beyond

# (x width, limit width, shift): forward differences, record d1, jog velocity, and small odd ones
CASES = [(47, 32, 12), (32, 32, 0), (9, 4, 3), (6, 6, 0), (5, 3, 4)]


def _values(xw: int, lw: int, shift: int, rng: random.Random) -> list[tuple[int, int]]:
    lo, hi = -(1 << (xw - 1)), (1 << (xw - 1)) - 1
    lmax = (1 << lw) - 1
    pairs = []
    limits = [0, 1, 2, lmax, lmax - 1, *(rng.randrange(lmax + 1) for _ in range(6))]
    for lim in limits:
        edge = lim << shift
        for x in (0, 1, -1, lo, hi, edge, edge + 1, edge - 1, -edge, -edge - 1, -edge + 1):
            if lo <= x <= hi:
                pairs.append((x, lim))
    pairs += [(rng.randint(lo, hi), rng.randrange(lmax + 1)) for _ in range(300)]
    # values near the limit at random limits, where off-by-one errors live
    for _ in range(300):
        lim = rng.randrange(lmax + 1)
        x = (lim << shift) + rng.randint(-3, 3)
        x = -x if rng.random() < 0.5 else x
        if lo <= x <= hi:
            pairs.append((x, lim))
    return pairs


@pytest.mark.parametrize(("xw", "lw", "shift"), CASES)
def test_beyond_matches_abs_compare(xw: int, lw: int, shift: int) -> None:
    m = Module()
    x = Signal(signed(xw))
    limit = Signal(lw)
    out = beyond(m, x, limit, shift)
    pairs = _values(xw, lw, shift, random.Random(xw * 100 + shift))
    if xw <= 9 and lw <= 6:  # small enough to try every pair
        pairs = [(v, lim) for v in range(-(1 << (xw - 1)), 1 << (xw - 1))
                 for lim in range(1 << lw)]
    wrong = []

    async def bench(ctx):
        for v, lim in pairs:
            ctx.set(x, v)
            ctx.set(limit, lim)
            got = ctx.get(out)
            want = int(abs(v) > (lim << shift))
            if got != want:
                wrong.append((v, lim, got, want))

    sim = Simulator(m)
    sim.add_testbench(bench)
    sim.run()
    assert len(pairs) > 100
    assert not wrong, f"{len(wrong)} of {len(pairs)} wrong, e.g. (x, limit, got, want) {wrong[:5]}"


def test_bad_shift_is_refused() -> None:
    m = Module()
    with pytest.raises(ValueError, match=r"Shift must be an integer in 0\.\.7, not 8"):
        beyond(m, Signal(signed(8)), Signal(4), 8)
    m._MustUse__silence = True  # never elaborated on purpose
