"""Bit-exact model of :mod:`hdl.segment_fifo`: word writes, per-record overflow refusal and
the prefetch into the shadow registers, with the gateware's cycle timing."""

from __future__ import annotations

from sw.formats import record_words
from sw.segments import SegmentRecord, unpack

__all__ = ["FifoModel"]


class FifoModel:
    """Records in memory, the word being assembled and the shadow record.

    A record whose prefetch starts in cycle ``c0`` is in ``shadow`` from then on but valid only
    from ``c0 + W + 2`` (``shadow_from``); ``level`` counts it throughout, as the gateware's
    memory count plus shadow flag does.
    """

    def __init__(self, axes: int, depth: int) -> None:
        self.axes, self.depth = axes, depth
        self.W = record_words(axes)
        self.mem: list[SegmentRecord] = []
        self.widx = 0
        self.discard = False
        self.cur: list[int] = []
        self.shadow: SegmentRecord | None = None
        self.shadow_from = 0

    def level(self) -> int:
        return len(self.mem) + (1 if self.shadow is not None else 0)

    def shadow_valid(self, c: int) -> bool:
        return self.shadow is not None and c >= self.shadow_from

    def cycle(self, x: int, word: int | None, flush: bool, take: bool) -> bool:
        """Cycle x: write ``word`` (or None), flush, take the shadow; True if a record's first
        word was refused (FIFO full)."""
        if flush:
            self.mem, self.shadow = [], None
            self.widx, self.discard, self.cur = 0, False, []
            return False
        refused = False
        if word is not None:
            if self.widx == 0:
                refused = self.discard = self.level() >= self.depth
            if not self.discard:
                self.cur.append(word)
            self.widx += 1
            if self.widx == self.W:
                self.widx = 0
                if not self.discard:
                    self.mem.append(unpack(self.cur, self.axes)[0])
                self.cur = []
        if take:
            self.shadow = None
        if self.shadow is None and self.mem:
            # the prefetch starts in cycle x+1: words read on x+2..x+W+1, valid from x+W+3
            self.shadow = self.mem.pop(0)
            self.shadow_from = x + 1 + self.W + 2
        return refused
