"""Bit-exact, event-driven model of one axis' DDS accumulator and of :mod:`hdl.stepgen`.

The DDS is described as *pieces*: from cycle ``c0`` the accumulator either adds a constant
velocity (``LinPiece``) or follows a record's forward differences tick by tick
(``RecPiece``). :class:`CmdTrack` turns pieces into the cycles where the commanded integer
position changes (closed form; record pieces vectorised with numpy int64). :class:`StepGenModel`
replays the step generator's state machine from one interesting cycle to the next, never per
clock.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from sw.formats import ACC_FRAC, D1, D2, P0

__all__ = ["CmdTrack", "DelayedCmd", "LinPiece", "RecPiece", "StepGenModel"]

_SH_P0 = ACC_FRAC - P0.frac
_SH_D1 = ACC_FRAC - D1.frac
_SH_D2 = ACC_FRAC - D2.frac


@dataclass
class LinPiece:
    """From cycle ``c0`` the accumulator is ``acc0 + (c - c0) * vel`` (S-scale units)."""

    c0: int
    acc0: int
    vel: int


@dataclass
class RecPiece:
    """A record loaded at the tick cycle ``c0 - 1``; raw per-axis fields of that record."""

    c0: int
    p0: int
    d1: int
    d2: int
    d3: int

    def poly(self, j: int) -> tuple[int, int, int]:
        """(P(j) [ACC_FRAC units], V(j) = vel during tick j, D2(j))."""
        p = self.p0 << _SH_P0
        v1, v2 = self.d1 << _SH_D1, self.d2 << _SH_D2
        c2, c3 = j * (j - 1) // 2, j * (j - 1) * (j - 2) // 6
        pj = p + j * v1 + c2 * v2 + c3 * self.d3
        vj = v1 + j * v2 + c2 * self.d3
        return pj, vj, v2 + j * self.d3


class CmdTrack:
    """Pieces of one axis' accumulator and the commanded-position change events they give."""

    def __init__(self, tick_log2: int) -> None:
        self.k = tick_log2
        self.S = ACC_FRAC + tick_log2
        self.pieces: list[LinPiece | RecPiece] = [LinPiece(0, 1 << (self.S - 1), 0)]
        self.ev_c: list[int] = []
        self.ev_v: list[int] = []
        self.last_v = 0  # commanded position before the first event
        self.gen = 0  # events generated for cycles < gen

    def acc_at(self, c: int) -> int:
        """Accumulator value in cycle ``c`` (c within the last piece or before its end)."""
        i = bisect.bisect_right([p.c0 for p in self.pieces], c) - 1
        p = self.pieces[i]
        if isinstance(p, LinPiece):
            return p.acc0 + (c - p.c0) * p.vel
        j, i_off = divmod(c - p.c0, 1 << self.k)
        pj, vj, _ = p.poly(j)
        return (pj << self.k) + i_off * vj

    def vel_at(self, c: int) -> int:
        p = self.pieces[bisect.bisect_right([q.c0 for q in self.pieces], c) - 1]
        if isinstance(p, LinPiece):
            return p.vel
        return p.poly((c - p.c0) >> self.k)[1]

    def add(self, piece: LinPiece | RecPiece) -> None:
        """Start a new piece (its ``c0`` must lie at or after every generated event)."""
        assert piece.c0 >= self.gen, (piece.c0, self.gen)
        if self.pieces[-1].c0 == piece.c0:
            self.pieces[-1] = piece
        else:
            self.pieces.append(piece)

    def _push(self, c: int, v: int) -> None:
        if v != self.last_v:
            if self.ev_c and self.ev_c[-1] == c:
                self.ev_v[-1] = v
            else:
                self.ev_c.append(c)
                self.ev_v.append(v)
            self.last_v = v

    def generate(self, upto: int) -> None:
        """Generate events for all cycles < ``upto``."""
        if upto <= self.gen:
            return
        starts = [p.c0 for p in self.pieces]
        i = max(bisect.bisect_right(starts, self.gen) - 1, 0)
        for n in range(i, len(self.pieces)):
            p = self.pieces[n]
            end = self.pieces[n + 1].c0 if n + 1 < len(self.pieces) else upto
            a, b = max(p.c0, self.gen), min(end, upto)
            if a < b:
                if isinstance(p, LinPiece):
                    self._gen_lin(p, a, b)
                else:
                    self._gen_rec(p, a, b)
            if end >= upto:
                break
        self.gen = upto
        # pieces before the current one are no longer needed
        keep = bisect.bisect_right([p.c0 for p in self.pieces], upto) - 1
        if keep > 0:
            del self.pieces[:keep]

    def _gen_lin(self, p: LinPiece, a: int, b: int) -> None:
        S, v = self.S, p.vel
        acc = p.acc0 + (a - p.c0) * v
        self._push(a, acc >> S)
        m = acc >> S
        if v == 0:
            return
        while True:
            if v > 0:
                thr = (m + 1) << S
                c = a + -(-(thr - acc) // v)
                newv = (p.acc0 + (c - p.c0) * v) >> S
            else:
                thr = m << S
                c = a + (acc - thr) // (-v) + 1
                newv = (p.acc0 + (c - p.c0) * v) >> S
            if c >= b:
                return
            self._push(c, newv)
            m = newv
            acc = p.acc0 + (c - p.c0) * v
            a = c

    def _gen_rec(self, p: RecPiece, a: int, b: int) -> None:
        k, F = self.k, ACC_FRAC
        T = 1 << k
        if a == p.c0:
            self._push(a, p.poly(0)[0] >> F)
        j0 = (a - p.c0) >> k
        j1 = (b - 1 - p.c0) >> k  # last tick whose cycles intersect [a, b)
        # events of tick j sit at cycles c0 + j*T + i, i = 1..T; include tick j0-1's i = T
        j0 = max(j0 - 1, 0)
        j = np.arange(j0, j1 + 1, dtype=np.int64)
        base_int = p.p0 >> P0.frac
        p0rel = (p.p0 << _SH_P0) - (base_int << F)
        v1, v2, d3 = p.d1 << _SH_D1, p.d2 << _SH_D2, p.d3
        c2 = j * (j - 1) // 2
        c3 = j * (j - 1) * (j - 2) // 6
        R = p0rel + j * v1 + c2 * v2 + c3 * d3
        V = v1 + j * v2 + c2 * d3
        m_lo = R >> F
        m_hi = (R + V) >> F
        cnt = np.abs(m_hi - m_lo)
        if cnt.sum() == 0:
            return
        tick = np.repeat(np.arange(j.size), cnt)
        first = np.cumsum(cnt) - cnt
        q = np.arange(tick.size) - first[tick]  # 0..cnt-1 within the tick
        Rt, Vt, mt = R[tick], V[tick], m_lo[tick]
        up = Vt > 0
        m_up = mt + 1 + q
        m_dn = mt - q
        off = np.where(
            up,
            -((-(((m_up << F) - Rt) << k)) // np.where(up, Vt, 1)),
            (((Rt - (m_dn << F)) << k) // np.where(up, 1, -Vt)) + 1,
        )
        val = np.where(up, m_up, m_dn - 1) + base_int
        cyc = p.c0 + j[tick] * T + off
        sel = (cyc >= a) & (cyc < b)
        for c, v in zip(cyc[sel].tolist(), val[sel].tolist(), strict=True):
            self._push(c, v)

    def cmd_at(self, c: int) -> int:
        i = bisect.bisect_right(self.ev_c, c) - 1
        return self.ev_v[i] if i >= 0 else 0

    def next_change(self, c: int) -> int | None:
        """First event cycle > c (None if none generated yet)."""
        i = bisect.bisect_right(self.ev_c, c)
        return self.ev_c[i] if i < len(self.ev_c) else None


class DelayedCmd:
    """A command track as a step generator behind one register sees it: ``cmd(c - 1)``."""

    def __init__(self, track: CmdTrack) -> None:
        self.track = track

    def cmd_at(self, c: int) -> int:
        return self.track.cmd_at(c - 1)

    def next_change(self, c: int) -> int | None:
        n = self.track.next_change(c - 1)
        return None if n is None else n + 1


def _wrap32(v: int) -> int:
    return ((v + (1 << 31)) % (1 << 32)) - (1 << 31)


class StepGenModel:
    """The step generator's registers, advanced from event to event.

    ``timing(name, c)`` returns a step timing parameter in cycle ``c``; ``block(c)`` and
    ``inhibit(side, c)`` the levels; ``next_level_change(c)`` the next cycle any of them
    changes (or None).

    The generator follows ``cmd - slip``: a step due toward an inhibited side is dropped and
    counted in ``slip`` [steps] (``slip <- cmd - pos``), ``block`` clears it, as in
    :mod:`hdl.stepgen`; with ``block_to_cmd`` (:class:`hdl.stepgen_area.AreaStepGen`)
    ``block`` sets it as a drop does, ``slip <- cmd - pos``.
    """

    def __init__(self, track: CmdTrack | DelayedCmd, timing, block, inhibit,
                 next_level_change, block_to_cmd: bool = False) -> None:
        self.track = track
        self.block_to_cmd = block_to_cmd
        self.timing, self.block, self.inhibit = timing, block, inhibit
        self.next_level_change = next_level_change
        self.c = 0
        self.step = 0
        self.dir = 0
        self.pos = 0
        self.slip = 0  # steps commanded into an inhibited side and never emitted
        self.t_high = self.t_space = self.t_hold = self.t_setup = 0
        self.rises: list[int] = []  # cycles in which step is first high
        self.dir_changes: list[tuple[int, int]] = []  # (first cycle with new dir, dir)
        self.waits: list[tuple[int, int]] = []  # [a, b) cycles where timing_wait was high

    def _t(self, name: str, c: int) -> int:
        return max(self.timing(name, c), 1)

    def _wait(self, a: int, b: int) -> None:
        if self.waits and self.waits[-1][1] == a:
            self.waits[-1] = (self.waits[-1][0], b)
        else:
            self.waits.append((a, b))

    def _decr(self, n: int) -> None:
        self.t_space = max(self.t_space - n, 0)
        self.t_hold = max(self.t_hold - n, 0)
        self.t_setup = max(self.t_setup - n, 0)

    def advance(self, c_end: int) -> None:
        """Process all cycles < c_end (the track must have events generated that far)."""
        tr = self.track
        while self.c < c_end:
            c = self.c
            nxt = [c_end]
            ch = tr.next_change(c)
            if ch is not None:
                nxt.append(ch)
            lv = self.next_level_change(c)
            if lv is not None:
                nxt.append(lv)
            e = min(nxt)  # [c, e): cmd, block and inhibits constant
            cmd = tr.cmd_at(c)
            blocked = self.block(c)
            diff = _wrap32(cmd - self.slip - self.pos)
            # drop or clear in cycle c (registered: from c + 1 the difference is 0; pos does not
            # change in [c, e) then, so it stays 0 for the rest of the interval)
            if blocked:
                self.slip = _wrap32(cmd - self.pos) if self.block_to_cmd else 0
            elif diff != 0 and self.inhibit("pos" if diff > 0 else "neg", c):
                self.slip = _wrap32(cmd - self.pos)
                diff = 0
            pending = diff != 0 and not blocked
            if self.step:
                f = c + self.t_high - 1  # the cycle it falls at the end of
                stop = min(e - 1, f)
                if pending:
                    self._wait(c, stop + 1)
                if stop == f:
                    self.step = 0
                    self.t_space = self._t("step_space", f) - 1
                    self.t_hold = self._t("dir_hold", f) - 1
                    self.t_setup = 0
                else:
                    self.t_high -= stop + 1 - c
                self.c = stop + 1
                continue
            if not pending:
                self._decr(e - c)
                self.c = e
                continue
            fwd = 1 if diff > 0 else 0
            if fwd != self.dir:
                y = c + self.t_hold
                if self.t_hold:
                    self._wait(c, min(y, e))
                if y < e:
                    self._decr(y + 1 - c)
                    self.dir = fwd
                    self.t_setup = self._t("dir_setup", y) - 1
                    self.dir_changes.append((y + 1, fwd))
                    self.c = y + 1
                else:
                    self._decr(e - c)
                    self.c = e
                continue
            if self.t_space:
                self._wait(c, min(c + self.t_space, e))
            y = c + max(self.t_space, self.t_setup)
            if y < e:
                self._decr(y + 1 - c)
                self.step = 1
                self.t_high = self._t("step_len", y)
                self.pos = _wrap32(self.pos + (1 if self.dir else -1))
                self.rises.append(y + 1)
                self.c = y + 1
            else:
                self._decr(e - c)
                self.c = e
