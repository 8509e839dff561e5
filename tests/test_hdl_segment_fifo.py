"""``hdl.segment_fifo.SegmentFifo(late_d23=True, rebase_p0=True)``: the d2 / d3 hand-outs
after a take and after an advance, and the rebase position written into the shadow.

Random records (random 32-bit words) are written, taken or advanced at random (at least
``axes + 3`` cycles apart, as the datapath's ticks are; an advance only while a taken record
runs) and sometimes flushed. After a take in cycle ``t`` without a flush, axis ``a``'s d2
word must be on ``d23_data`` with ``d23_d2`` in cycle ``t + 2 + a``, ``d23_axis = a``; after
an advance, the taken record's last word of axis ``a`` (d3 in bits 8..31) with ``d23_d3``
in the same cycles; no strobe in any other cycle, and none after a flush cut a hand-out
short. The shadow's fields a load takes at once (``rec_p0``, ``rec_d1``) stay as they were.
Half of the flushes come with a rebase: in the cycle after, ``rec_p0`` must be the rebase
position (a capture in the flush's cycle, mid-prefetch, must not win).
"""

from __future__ import annotations

import random

import pytest
from amaranth.sim import Simulator

from hdl.segment_fifo import SegmentFifo
from sw.formats import record_words


def _run(axes: int, seed: int, cycles: int = 3000) -> tuple[int, int, int, int]:
    rng = random.Random(seed)
    words_per = record_words(axes)
    base = 1 if words_per > 4 * axes else 0
    dut = SegmentFifo(axes, depth=4, late_d23=True, rebase_p0=True)
    # take hand-outs completed, flushes, advance hand-outs completed, rebases
    checked = [0, 0, 0, 0]

    async def bench(ctx):
        queue: list[list[int]] = []  # records written, not yet taken (order of the FIFO)
        writing: list[int] = []  # words of the record being written
        expect: dict[int, tuple[str, int, int]] = {}  # cycle -> (strobe, axis, word)
        last_take = -100
        running: list[int] | None = None  # the record taken last, until a flush
        rebased: list[int] | None = None  # the rebase positions written last cycle
        for c in range(cycles):
            if rebased is not None:
                got = [ctx.get(dut.rec_p0[a]) for a in range(axes)]
                assert got == rebased, f"cycle {c}: rec_p0 {got} after a rebase to {rebased}"
                checked[3] += 1
            rebased = None
            take = flush = advance = 0
            ctx.set(dut.w_stb, 0)
            if not writing and ctx.get(dut.level) < 3 and rng.random() < 0.3:  # never full
                writing = [rng.getrandbits(32) for _ in range(words_per)]
                queue.append(list(writing))
            if writing:
                ctx.set(dut.w_data, writing[0])
                ctx.set(dut.w_stb, 1)
                writing = writing[1:]
            if c - last_take >= axes + 3 and rng.random() < 0.2:
                if ctx.get(dut.rec_valid) and (running is None or rng.random() < 0.5):
                    take = 1
                elif running is not None:
                    advance = 1
            if rng.random() < 0.004:
                flush = 1
            ctx.set(dut.take, take)
            ctx.set(dut.advance, advance)
            ctx.set(dut.flush, flush)
            ctx.set(dut.rebase, 0)
            if flush and rng.random() < 0.5:
                rebased = [rng.randint(-(1 << 35), (1 << 35) - 1) for _ in range(axes)]
                ctx.set(dut.rebase, 1)
                for a in range(axes):
                    ctx.set(dut.rebase_to[a], rebased[a])
            if take:
                rec = queue.pop(0)
                # the shadow holds this record's load fields now
                for a in range(axes):
                    w0, w1, w3 = (rec[base + 4 * a + k] for k in (0, 1, 3))
                    assert ctx.get(dut.rec_d1[a]) & 0xFFFF_FFFF == w1
                    p0 = w0 | (w3 >> 4 & 0xF) << 32
                    assert ctx.get(dut.rec_p0[a]) & (1 << 36) - 1 == p0
                if not flush:
                    for a in range(axes):
                        expect[c + 2 + a] = ("d2", a, rec[base + 4 * a + 2])
                running = rec
                last_take = c
            if advance:
                if not flush:
                    for a in range(axes):
                        expect[c + 2 + a] = ("d3", a, running[base + 4 * a + 3])
                last_take = c
            if flush:
                running = None
                queue.clear()
                writing = []
                checked[1] += 1
                for k in [k for k in expect if k > c]:
                    del expect[k]
            # the hand-out of this cycle
            d2, d3 = ctx.get(dut.d23_d2), ctx.get(dut.d23_d3)
            want = expect.pop(c, None)
            if want is None:
                assert not d2 and not d3, f"cycle {c}: a strobe with no hand-out due"
            else:
                kind, a, word = want
                assert (d2, d3) == ((1, 0) if kind == "d2" else (0, 1)), (c, want, d2, d3)
                assert ctx.get(dut.d23_axis) == a, (c, want)
                data = ctx.get(dut.d23_data)
                if kind == "d2":
                    assert data == word, (c, want, hex(data))
                else:
                    assert data >> 8 == word >> 8, (c, want, hex(data))
                    checked[2] += a == axes - 1
                checked[0] += kind == "d2" and a == axes - 1
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return checked[0], checked[1], checked[2], checked[3]


@pytest.mark.parametrize("axes", [1, 2, 4])
@pytest.mark.parametrize("seed", [1, 2])
def test_late_d2_d3_hand_out_follows_every_take_and_advance(axes, seed):
    handed, flushes, advanced, rebases = _run(axes, 100 * axes + seed)
    assert handed > 30 and flushes > 2 and advanced > 30 and rebases > 1, (
        handed, flushes, advanced, rebases)
