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

Late d2 / d3 (``late_d23``, the area-first build)
------------------------------------------------
The shadow keeps only what a load needs in its own cycle (``p0``, ``d1``, the header); each
axis' ``d2`` and ``d3`` words go to a small block RAM as they are captured (two banks, one
for the shadow's record, one for the record taken last, which stays there until the next
take). ``take`` in cycle ``t`` (without ``flush``) hands out the taken record's ``d2`` words
one a cycle: ``d23_data`` holds axis ``a``'s ``d2`` word in cycle ``t + 2 + a``
(``d23_d2``, ``d23_axis = a``). ``advance`` in cycle ``t`` (an interpolator tick inside a
record) hands out its ``d3`` words the same way (``d23_d3``; ``d3`` in bits 8..31), for the
interpolators to add to their ``d2``: so no interpolator keeps ``d3``. A ``flush`` stops a
hand-out. The interpolators take the words long before their next advance (the next tick),
the only use of ``d2``; nothing else sees the difference. The timing above is unchanged.

Rebase (``rebase_p0``, the area-first build)
---------------------------------------------
``rebase`` in cycle ``c`` (with ``flush``, which empties the shadow) writes ``rebase_to[a]``
into the shadow's ``p0`` fields, where ``rec_p0`` reads them from ``c + 1`` until the next
capture: the datapath's kill / abort puts the rebase position there for the interpolators'
rebase in ``c + 1`` (``AxisInterpolator(rebase_p0=True)``), so their accumulators load from
one source. It wins over a capture in ``c``.
"""

from __future__ import annotations

from amaranth import Cat, Module, Mux, Signal, signed
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.formats import D1, D2, D3, HEADER_BITS, N_MAX_LOG2, P0, record_words

from .bram import bram, read_data
from .onehot import and_or

__all__ = ["SegmentFifo"]


class SegmentFifo(wiring.Component):
    """Record FIFO with word write port and a prefetched head record.

    Parameters
    ----------
    axes : int
        Axes per record.
    depth : int
        Capacity [records], >= 2.
    late_d23 : bool
        Hand out ``d2`` / ``d3`` after ``take`` from a block RAM instead of the shadow
        (see the module doc): ``d23_*`` members instead of ``rec_d2`` / ``rec_d3``.
    rebase_p0 : bool
        The ``rebase`` and ``rebase_to`` members (module doc).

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
        Its raw per-axis fields (formats ``P0``, ``D1``, ``D2``, ``D3``; no ``rec_d2`` /
        ``rec_d3`` with ``late_d23``).
    advance : In(1)
        ``late_d23`` only: an interpolator tick inside the taken record (never with
        ``take``); hands out its ``d3`` words.
    d23_data : Out(32), d23_axis : Out(range(axes)), d23_d2, d23_d3 : Out(1)
        ``late_d23`` only: the taken record's ``d2`` words, one per cycle after the take, and
        its ``d3`` words after an advance (module doc).
    rebase : In(1), rebase_to : In(signed(P0.width)).array(axes)
        ``rebase_p0`` only: write ``rebase_to`` into the shadow's ``p0`` fields (only with
        ``flush``).
    level : Out(range(depth + 1))
        Queued records (memory + shadow).
    empty, full : Out(1)
        ``level == 0``, ``level == depth``.
    refused : Out(1)
        Pulse: a record's first word was refused because the FIFO was full.
    """

    def __init__(self, axes: int = 4, depth: int = 256, late_d23: bool = False,
                 rebase_p0: bool = False) -> None:
        if not isinstance(depth, int) or depth < 2:
            raise ValueError(f"FIFO depth must be an integer >= 2, not {depth!r}")
        self.axes = axes
        self.depth = depth
        self.late_d23 = bool(late_d23)
        self.rebase_p0 = bool(rebase_p0)
        self.words = record_words(axes)
        if self.late_d23:
            fields = {"advance": In(1), "d23_data": Out(32),
                      "d23_axis": Out(range(max(axes, 2))), "d23_d2": Out(1), "d23_d3": Out(1)}
        else:
            fields = {"rec_d2": Out(signed(D2.width)).array(axes),
                      "rec_d3": Out(signed(D3.width)).array(axes)}
        if self.rebase_p0:
            fields.update({"rebase": In(1), "rebase_to": In(signed(P0.width)).array(axes)})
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
            **fields,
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
        # of the word written in that cycle, e.g. while idle) are left undefined on the
        # area-first build (hdl.bram); the timing-first one keeps its measured netlist
        m.submodules.mem = mem = bram(32, total, undefined=self.late_d23)
        wp = mem.write_port()
        rp = mem.read_port()
        rp_data = read_data(m, rp, wp, "mem")

        # record fields, straight from the shadow words (late_d23: the d2 word and d3's bits
        # of the last word go to block RAM instead, see _late_d23)
        extra = W > 4 * self.axes
        base = 1 if extra else 0
        kept = {i: 32 for i in range(W)}
        if self.late_d23:
            for a in range(self.axes):
                del kept[base + 4 * a + 2]
                kept[base + 4 * a + 3] = 8
        shadow = [Signal(kept.get(i, 32), name=f"shadow{i}") for i in range(W)]
        shadow_valid = Signal()
        widx = Signal(range(W))
        discard = Signal()
        wbase = Signal(range(total))
        rbase = Signal(range(total))
        count = Signal(range(D + 1))  # committed records in memory
        pf_active = Signal()
        pf_cnt = Signal(range(W))
        cap_en = Signal()  # a word is captured this cycle (cap_hot != 0, as its own flip-flop)

        nibbles = []
        p0_fields = []  # each axis' p0 in the shadow: word 0 and bits 4..7 of word 3
        for a in range(self.axes):
            w0, w1, w2, w3 = shadow[base + 4 * a : base + 4 * a + 4]
            p0_fields.append(Cat(w0, w3[4:8]))
            m.d.comb += [self.rec_p0[a].eq(p0_fields[a]), self.rec_d1[a].eq(w1)]
            if not self.late_d23:
                m.d.comb += [self.rec_d2[a].eq(w2), self.rec_d3[a].eq(w3[8:32])]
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
        # (late_d23, the area-first build: the address goes through a register instead, so
        # the word arrives a cycle later straight from the memory, 9 flip-flops instead of 32:
        # the capture has no logic of its own in front of its flip-flops, and 50 MHz leaves
        # the time for the routing)
        ridx = Signal(range(W))  # the word addressed this cycle
        rdata_q = Signal(32)
        start_pf = Signal()
        if self.late_d23:
            addr_q = Signal(range(total), name="rd_addr_q")
            m.d.sync += addr_q.eq(rbase + ridx)
            m.d.comb += [rp.addr.eq(addr_q), rdata_q.eq(rp_data)]
        # (the timing-first build's statements in the order of its measured netlist)
        m.d.comb += [*([] if self.late_d23 else [rp.addr.eq(rbase + ridx)]),
                     start_pf.eq(~pf_active & ~shadow_valid & ~cap_en & (count != 0))]
        # which shadow word captures: one flip-flop per word (cap_hot), so that no single
        # net enables all W * 32 shadow flip-flops; pop (the last word) is one of them
        cap_hot = Signal(W)
        m.d.sync += [cap_en.eq(pf_active), *([] if self.late_d23 else [rdata_q.eq(rp_data)]),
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
            if i in kept:
                with m.If(cap_hot[i]):
                    m.d.sync += shadow[i].eq(rdata_q[:kept[i]])
        if self.rebase_p0:  # (after the capture: it wins)
            with m.If(self.rebase):
                m.d.sync += [p0_fields[a].eq(self.rebase_to[a]) for a in range(self.axes)]
        if self.late_d23:
            self._late_d23(m, base, cap_hot, rdata_q)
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

    def _late_d23(self, m: Module, base: int, cap_hot: Signal, rdata_q: Signal) -> None:
        """The d2 / d3 words in two block-RAM banks, handed out after a take or an advance
        (module doc)."""
        n = self.axes
        ibits = max(1, (2 * n - 1).bit_length())
        m.submodules.d23 = mem = bram(32, 2 << ibits, block=True)  # (small: Yosys would use FFs)
        wp, rp = mem.write_port(), mem.read_port()
        bank_w, bank_r = Signal(name="d23_bank_w"), Signal(name="d23_bank_r")
        # word 2 a + j of a bank: axis a's d2 word (j = 0) or its last word (j = 1, d3)
        index = Signal(ibits, name="d23_w_index")
        hot = [(cap_hot[base + 4 * a + 2 + j], 2 * a + j) for a in range(n) for j in (0, 1)]
        m.d.comb += [
            index.eq(and_or(hot)),
            wp.en.eq(Cat(*(h for h, _ in hot)).any()),
            wp.addr.eq(Cat(index, bank_w)), wp.data.eq(rdata_q),
        ]
        # the hand-out: axis k's word (its d2 after a take, its d3 after an advance)
        # addressed in cycle t + 1 + k, out in t + 2 + k
        on, k, d3 = Signal(name="d23_on"), Signal(ibits - 1, name="d23_k"), Signal(name="d23_is_d3")
        out_on, out_k = Signal(name="d23_out_on"), Signal(ibits - 1, name="d23_out_k")
        out_d3 = Signal(name="d23_out_d3")
        m.d.comb += rp.addr.eq(Cat(d3, k, bank_r))
        m.d.sync += [out_on.eq(on & ~self.flush), out_k.eq(k), out_d3.eq(d3)]
        with m.If(on):
            m.d.sync += k.eq(k + 1)
            with m.If(k == n - 1):
                m.d.sync += on.eq(0)
        with m.If(self.take):
            # the shadow's bank becomes the taken record's; the next prefetch fills the other
            m.d.sync += [on.eq(1), k.eq(0), d3.eq(0), bank_r.eq(bank_w), bank_w.eq(~bank_w)]
        with m.Elif(self.advance):
            m.d.sync += [on.eq(1), k.eq(0), d3.eq(1)]
        with m.If(self.flush):
            m.d.sync += on.eq(0)
        m.d.comb += [
            self.d23_data.eq(read_data(m, rp, wp, "d23")),
            self.d23_axis.eq(out_k),
            self.d23_d2.eq(out_on & ~out_d3), self.d23_d3.eq(out_on & out_d3),
        ]


def _wrap_add(ptr: Signal, step: int, total: int):
    """``(ptr + step) % total`` for a pointer that only ever holds multiples of ``step``."""
    return Mux(ptr + step >= total, ptr + step - total, ptr + step)
