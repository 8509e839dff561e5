"""Segment FIFO: 32-bit record words into a block memory, the next record prefetched into
shadow registers while the current segment runs.

Timing (cycle ``c`` = the clock period after the c-th active edge)
-------------------------------------------------------------------
- A word with ``w_stb`` high in cycle ``c`` is written at the end of ``c``. When it is the last
  word of a record, the record is committed: ``level`` counts it from cycle ``c + 1``.
- Overflow: the FIFO decides per *record*, at its first word. If ``level == depth`` when a
  record's first word arrives, that word and the record's remaining ``W - 1`` words are
  refused (counted and dropped, so word alignment is kept); ``refused`` pulses on the first
  word. Nothing already queued changes. A record whose first word was accepted always
  completes (its slot was reserved then).
- Prefetch: in a cycle ``c0`` where the shadow is empty, no prefetch runs and a committed record
  is in memory, a prefetch starts; words are read on cycles ``c0+1 .. c0+W`` and the shadow is
  valid from cycle ``c0 + W + 2`` (the record then leaves the memory count but stays in
  ``level``). ``take`` in cycle ``t`` empties the shadow from ``t + 1``.
- ``flush`` in cycle ``c`` empties everything at the end of ``c`` (a word written in the same
  cycle is dropped, a half-written record is discarded; the next word is a record's first).

``level`` = records in memory + shadow; ``full`` = ``level == depth``.
"""

from __future__ import annotations

from amaranth import Cat, Module, Mux, Signal, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import D1, D2, D3, HEADER_BITS, N_MAX_LOG2, P0, record_words

from .bram import bram, read_data

__all__ = ["SegmentFifo"]


class SegmentFifo(wiring.Component):
    """Record FIFO with word write port and a prefetched head record.

    Parameters
    ----------
    axes : int
        Axes per record.
    depth : int
        Capacity [records], >= 2.

    Members
    -------
    w_data : In(32)
        Record word.
    w_stb : In(1)
        ``w_data`` is valid this cycle.
    flush : In(1)
        Empty the FIFO at the end of this cycle.
    take : In(1)
        Consume the shadow record (only when ``rec_valid``).
    rec_valid : Out(1)
        The shadow holds the next record.
    rec_valid_next : Out(1)
        ``rec_valid`` of the next cycle (its flip-flop's input), for decisions taken a cycle
        ahead.
    rec_n_minus1 : Out(N_MAX_LOG2)
        Its tick count minus one.
    rec_last : Out(1)
        Its ``last`` flag.
    rec_p0, rec_d1, rec_d2, rec_d3 : Out(signed).array(axes)
        Its raw per-axis fields (formats ``P0``, ``D1``, ``D2``, ``D3``).
    level : Out(range(depth + 1))
        Queued records (memory + shadow).
    empty, full : Out(1)
        ``level == 0``, ``level == depth``.
    refused : Out(1)
        Pulse: a record's first word was refused because the FIFO was full.
    """

    def __init__(self, axes: int = 4, depth: int = 256) -> None:
        if not isinstance(depth, int) or depth < 2:
            raise ValueError(f"FIFO depth must be an integer >= 2, not {depth!r}")
        self.axes = axes
        self.depth = depth
        self.words = record_words(axes)
        super().__init__({
            "w_data": In(32),
            "w_stb": In(1),
            "flush": In(1),
            "take": In(1),
            "rec_valid": Out(1),
            "rec_valid_next": Out(1),
            "rec_n_minus1": Out(N_MAX_LOG2),
            "rec_last": Out(1),
            "rec_p0": Out(signed(P0.width)).array(axes),
            "rec_d1": Out(signed(D1.width)).array(axes),
            "rec_d2": Out(signed(D2.width)).array(axes),
            "rec_d3": Out(signed(D3.width)).array(axes),
            "level": Out(range(depth + 1)),
            "empty": Out(1),
            "full": Out(1),
            "refused": Out(1),
        })

    def elaborate(self, platform) -> Module:
        m = Module()
        W, D = self.words, self.depth
        total = W * D
        # a prefetch reads committed records only, which no write touches: collisions (a read
        # of the word written in that cycle, e.g. while idle) are left undefined (hdl.bram)
        m.submodules.mem = mem = bram(32, total)
        wp = mem.write_port()
        rp = mem.read_port()
        rp_data = read_data(m, rp, wp, "mem")

        shadow = [Signal(32, name=f"shadow{i}") for i in range(W)]
        shadow_valid = Signal()
        widx = Signal(range(W))
        discard = Signal()
        wbase = Signal(range(total))
        rbase = Signal(range(total))
        count = Signal(range(D + 1))  # committed records in memory
        pf_active = Signal()
        pf_cnt = Signal(range(W))
        cap_en = Signal()  # a word is captured this cycle (cap_hot != 0, as its own flip-flop)

        # record fields, straight from the shadow words
        extra = W > 4 * self.axes
        base = 1 if extra else 0
        nibbles = []
        for a in range(self.axes):
            w0, w1, w2, w3 = shadow[base + 4 * a : base + 4 * a + 4]
            m.d.comb += [
                self.rec_p0[a].eq(Cat(w0, w3[4:8])),
                self.rec_d1[a].eq(w1),
                self.rec_d2[a].eq(w2),
                self.rec_d3[a].eq(w3[8:32]),
            ]
            nibbles.append(w3[0:4])
        header = shadow[0][:HEADER_BITS] if extra else Cat(*nibbles)[:HEADER_BITS]
        # level = count + shadow_valid, kept in a register of its own (updated with them, see
        # below) so that no adder sits between the FIFO and the level's users
        level = Signal(range(D + 2))
        m.d.comb += [
            self.level.eq(level),
            self.empty.eq(level == 0),
            self.full.eq(level >= D),
            self.rec_valid.eq(shadow_valid),
            self.rec_n_minus1.eq(header[:N_MAX_LOG2]),
            self.rec_last.eq(header[N_MAX_LOG2]),
        ]

        # write side
        pop = Signal()
        m.d.comb += [wp.addr.eq(wbase + widx), wp.data.eq(self.w_data)]
        with m.If(self.w_stb & ~self.flush):
            with m.If(widx == 0):
                with m.If(level >= D):
                    m.d.comb += self.refused.eq(1)
                    m.d.sync += discard.eq(1)
                with m.Else():
                    m.d.comb += wp.en.eq(1)
                    m.d.sync += discard.eq(0)
            with m.Else():
                m.d.comb += wp.en.eq(~discard)
            with m.If(widx == W - 1):
                m.d.sync += widx.eq(0)
                with m.If(~discard):  # the record is committed
                    m.d.sync += wbase.eq(_wrap_add(wbase, W, total))
            with m.Else():
                m.d.sync += widx.eq(widx + 1)

        # prefetch side: word k of the record is captured into the shadow in cycle c0 + k + 2.
        # The memory's output goes to a register first (rdata_q), not into the capture's word
        # select: a block RAM's clock-to-output leaves no time for logic after it. So word k is
        # addressed one cycle earlier than it is counted (c0 + k: the address of word 0 is
        # rbase already in the cycle the prefetch is decided, word k + 1 while pf_cnt is k).
        ridx = Signal(range(W))  # the word addressed this cycle
        rdata_q = Signal(32)
        start_pf = Signal()
        m.d.comb += [rp.addr.eq(rbase + ridx),
                     start_pf.eq(~pf_active & ~shadow_valid & ~cap_en & (count != 0))]
        # which shadow word captures: one flip-flop per word (cap_hot), so that no single
        # net enables all W * 32 shadow flip-flops; pop (the last word) is one of them
        cap_hot = Signal(W)
        m.d.sync += [cap_en.eq(pf_active), rdata_q.eq(rp_data),
                     cap_hot.eq(Mux(pf_active, 1 << pf_cnt, 0))]
        with m.If(start_pf | (pf_active & (pf_cnt != W - 1))):
            m.d.sync += ridx.eq(Mux(ridx == W - 1, 0, ridx + 1))
        with m.If(pf_active):
            with m.If(pf_cnt == W - 1):
                m.d.sync += [pf_active.eq(0), pf_cnt.eq(0)]
            with m.Else():
                m.d.sync += pf_cnt.eq(pf_cnt + 1)
        with m.Elif(start_pf):
            m.d.sync += [pf_active.eq(1), pf_cnt.eq(0)]
        # One If per word rather than a Switch: Yosys writes one process per shadow word,
        # and a Switch would be an incomplete case statement in each (CASEINCOMPLETE).
        for i in range(W):
            with m.If(cap_hot[i]):
                m.d.sync += shadow[i].eq(rdata_q)
        m.d.comb += pop.eq(cap_hot[W - 1])
        with m.If(pop):
            m.d.sync += rbase.eq(_wrap_add(rbase, W, total))
        # The sums come from early signals only: a commit counted without ``flush`` (a flush
        # clears the count anyway) and both levels, with and without the shadow, so the late
        # ``take`` and ``flush`` (the datapath's decisions) only choose.
        commit = Signal()  # the last word of a kept record, flush aside
        m.d.comb += commit.eq(self.w_stb & (widx == W - 1) & ~discard)
        count_next, valid_next = Signal(range(D + 1)), Signal()
        level_keep = Signal(range(D + 2))
        m.d.comb += [count_next.eq(count + commit - pop),
                     level_keep.eq(count_next + (shadow_valid | pop)),
                     valid_next.eq(~self.take & (shadow_valid | pop))]
        m.d.sync += [count.eq(count_next), shadow_valid.eq(valid_next),
                     level.eq(Mux(self.take, count_next, level_keep))]
        m.d.comb += self.rec_valid_next.eq(valid_next & ~self.flush)

        with m.If(self.flush):
            m.d.sync += [
                shadow_valid.eq(0), widx.eq(0), discard.eq(0), wbase.eq(0), rbase.eq(0),
                count.eq(0), level.eq(0), pf_active.eq(0), pf_cnt.eq(0), cap_en.eq(0),
                ridx.eq(0), cap_hot.eq(0),
            ]
        return m


def _wrap_add(ptr: Signal, step: int, total: int):
    """``(ptr + step) % total`` for a pointer that only ever holds multiples of ``step``."""
    return Mux(ptr + step >= total, ptr + step - total, ptr + step)
