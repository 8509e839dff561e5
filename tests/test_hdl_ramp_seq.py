"""Area-first ramp (``hdl.ramp_seq.SeqRamp``) in the Amaranth simulator against the bit-exact
model ``sim.model.ramp.ramp_tick``: the operands and checks of ``tests/test_hdl_ramp.py``,
one axis entering every :data:`hdl.ramp_seq.SEQ_RAMP_LATENCY` cycles (the fastest the
datapath feeds it), with the documented latency."""

from __future__ import annotations

import random
import subprocess
import sys

import pytest

from hdl.ramp_seq import SEQ_RAMP_LATENCY, SeqRamp
from hdl.top import MotionCore
from sim.model.core import CoreModel
from sim.model.datapath import DatapathModel
from sim.model.ramp import SEQ_RAMP_LATENCY as MODEL_LATENCY
from tests.test_hdl_ramp import Op, _trajectory, boundary_op, check, interleaved, random_op

L = SEQ_RAMP_LATENCY


def spaced(ops: list[Op], gap: int = L) -> list[Op | None]:
    """``ops`` one every ``gap`` cycles (``None`` between)."""
    out: list[Op | None] = []
    for op in ops:
        out += [op] + [None] * (gap - 1)
    return out


def run(ops: list[Op | None], flush: set[int] = frozenset()) -> int:
    return check(ops, flush, SeqRamp, L)


def test_latency_matches_the_model():
    assert SEQ_RAMP_LATENCY == MODEL_LATENCY == 16, (SEQ_RAMP_LATENCY, MODEL_LATENCY)


def test_random_operands_back_to_back():
    rng = random.Random(20261221)
    ops = [random_op(rng) for _ in range(1500)]
    assert run(spaced(ops)) == len(ops)


def test_decision_boundaries_back_to_back():
    rng = random.Random(98)
    ops = [boundary_op(rng) for _ in range(1500)]
    assert run(spaced(ops)) == len(ops)


def test_gaps_and_flush():
    """Longer gaps, and flushes at random phases of a computation: the axis in flight is
    dropped, the result already on the outputs is not."""
    rng = random.Random(8)
    ops: list[Op | None] = []
    for _ in range(60):
        ops += spaced([random_op(rng)], L + rng.choice((0, 0, 1, 5)))
    flush = {c for c in range(len(ops)) if rng.random() < 0.02}
    n = run(ops, flush)
    assert n > 20, f"only {n} results survived the flushes: the test lost its power"
    assert n < 60, "no flush dropped a result: the test lost its power"


def test_closed_loop_trajectories():
    """Closed-loop runs of 4 interleaved axes, as the datapath feeds them."""
    rng = random.Random(43)
    ops = interleaved([_trajectory(rng, 100) for _ in range(4)])
    assert run(spaced(ops)) == len(ops)


def test_area_first_build_rejects_a_tick_too_short_for_its_ramp():
    """The sequential ramp needs more than 16 cycles per axis in a tick; the core and its
    model both say so, and ``area_first`` must be 0 or 1 (``python -m hdl.build`` exits 2)."""
    for make in (MotionCore, CoreModel):
        with pytest.raises(ValueError, match=r"tick_log2 must be at least 7 for 4 axes .* not 6"):
            make(tick_log2=6, area_first=1)
        with pytest.raises(ValueError, match=r"area_first must be 0 or 1, not 2"):
            make(area_first=2)
    with pytest.raises(ValueError, match=r"at least 6 for 2 axes .* not 5"):
        DatapathModel(2, 5, 4, area_first=True)
    with pytest.raises(ValueError, match=r"at least 6 for 2 axes .* not 5"):
        CoreModel(tick_log2=5, axes=2, area_first=1)
    # the shortest ticks allowed (2**k > 16 * axes)
    for axes, k in ((4, 7), (2, 6), (1, 5)):
        CoreModel(tick_log2=k, axes=axes, area_first=1)
        DatapathModel(axes, k, 4, area_first=True)
    r = subprocess.run([sys.executable, "-m", "hdl.build", "--area-first", "1", "--tick-log2",
                        "6", "--out", "/dev/null"], capture_output=True, text=True)
    assert r.returncode == 2 and "tick_log2 must be at least 7" in r.stderr, r
    assert "Traceback" not in r.stderr, r.stderr


def test_d2_service_keeps_each_axis_d2():
    """The d2 service of an idle unit: random loads (d2 = y) and additions (d2 += y) for 4
    axes, back to back or with gaps (never one axis in two cycles in a row, which the FIFO's
    hand-outs never do); each sum is on ``svc_sum`` two cycles after its read,
    with ``svc_valid`` and its axis, and only then."""
    from amaranth.sim import Simulator

    rng = random.Random(3)
    dut = SeqRamp()
    d2 = [0] * 4
    expect: dict[int, tuple[int, int]] = {}
    seen = {"sums": 0, "adds": 0}

    async def bench(ctx):
        last = None  # the axis read in the cycle before
        for c in range(3000):
            read = rng.random() < 0.7
            ctx.set(dut.svc_read, read)
            a = rng.choice([k for k in range(4) if k != last])
            last = a if read else None
            if read:
                load = rng.random() < 0.3
                y = rng.randint(-(1 << 38), (1 << 38) - 1) >> rng.randint(0, 30)
                d2[a] = y if load else d2[a] + y
                seen["adds"] += not load
                ctx.set(dut.svc_axis, a)
                ctx.set(dut.svc_load, load)
                ctx.set(dut.svc_y, y)
                expect[c + 2] = (a, d2[a])
            want = expect.pop(c, None)
            assert ctx.get(dut.svc_valid) == (want is not None), (c, want)
            if want is not None:
                assert (ctx.get(dut.svc_axis_out), ctx.get(dut.svc_sum)) == want, (c, want)
                seen["sums"] += 1
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    assert seen["sums"] > 1500 and seen["adds"] > 1000, seen
