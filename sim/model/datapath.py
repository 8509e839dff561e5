"""Bit-exact golden model of :class:`hdl.datapath.MotionDatapath` on Python integers.

Drive it like the gateware: inputs happen *in* a cycle (cycle 0 is the first after reset)::

    m = DatapathModel(axes=4, tick_log2=6, fifo_depth=16)
    m.set_param(0, "step_len", 3, axis=0)
    m.push_word(5, word)             # word_stb in cycle 5
    m.strobe(40, "start")
    m.run_until(100_000)             # process every cycle < 100 000
    m.step_edges(0)                  # cycles in which step[0] is first high

Inputs must come in nondecreasing cycle order and at or after the processed horizon, so a
register-level model can interleave bus writes with free-running motion. The model is
event-driven: it visits only cycles where an input arrives, a relevant tick falls (record end,
a vmax violation found in closed form, ramp ticks) or a prefetch completes; step edges come from
closed-form crossings (:mod:`sim.model.stepgen`).
"""

from __future__ import annotations

import bisect
import heapq
from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from sw.formats import ACC_FRAC, D1, D2, VELOCITY, record_words
from sw.segments import SegmentRecord, unpack

from .ramp import ramp_tick
from .stepgen import CmdTrack, LinPiece, RecPiece, StepGenModel

__all__ = ["PARAMS", "DatapathModel", "State"]

PARAMS = ("step_len", "step_space", "dir_setup", "dir_hold", "vmax", "jog_vel", "jog_accel",
          "jog_jerk", "stop_decel")
LEVELS = ("kill", "stop_request", "inhibit_pos", "inhibit_neg")
STROBES = ("start", "stop", "abort", "jog_start", "jog_stop", "clear_flags")
FLAGS = ("underrun", "overflow", "timing_wait", "bad_value")


class State:
    IDLE, ARMED, RUN, JOG, STOP = range(5)


class _Timeline:
    """A value that changes at given cycles (nondecreasing)."""

    def __init__(self, init: int = 0) -> None:
        self.c: list[int] = [0]
        self.v: list[int] = [init]

    def set(self, cycle: int, value: int) -> None:
        if self.c[-1] == cycle:
            self.v[-1] = value
        else:
            self.c.append(cycle)
            self.v.append(value)

    def at(self, cycle: int) -> int:
        return self.v[bisect.bisect_right(self.c, cycle) - 1]

    def next_change(self, cycle: int) -> int | None:
        i = bisect.bisect_right(self.c, cycle)
        return self.c[i] if i < len(self.c) else None


class DatapathModel:
    """Golden model of the motion datapath (FIFO, interpolators, ramps, step generators)."""

    def __init__(self, axes: int = 4, tick_log2: int = 10, fifo_depth: int = 256) -> None:
        self.axes, self.k, self.depth = axes, tick_log2, fifo_depth
        self.T = 1 << tick_log2
        self.W = record_words(axes)
        self.now = 0  # every cycle < now is processed
        self.inputs: dict[int, dict] = defaultdict(dict)
        self._input_heap: list[int] = []  # cycles with inputs, for the next-event search
        self.params = {(p, a): _Timeline() for p in PARAMS for a in range(axes)}
        self.levels = {("kill", None): _Timeline(), ("stop_request", None): _Timeline()}
        for a in range(axes):
            self.levels[("inhibit_pos", a)] = _Timeline()
            self.levels[("inhibit_neg", a)] = _Timeline()
        self.blocks: list[tuple[int, int]] = []  # abort cycles as [c, c+1)
        self.tracks = [CmdTrack(tick_log2) for _ in range(axes)]
        self.sgs = [self._make_sg(a) for a in range(axes)]
        # control registers
        self.state = State.IDLE
        self._bad_j: int | None = None
        self._seq, self._seq_stop, self._seq_zero = 0, False, False
        self._cursor = 0
        self.target = [0] * axes
        self.ra = [0] * axes
        self.rb = [0] * axes
        self.remaining = 0
        self.last = False
        self.rec: SegmentRecord | None = None
        self.rec_T = 0  # tick cycle the current record loaded at
        self.records_done = 0
        self.flag_sets: list[list[int]] = [[] for _ in FLAGS]
        self.flag_clears: list[list[int]] = [[] for _ in FLAGS]
        # FIFO
        self.mem: list[SegmentRecord] = []  # committed, including one in prefetch
        self.widx = 0
        self.discard = False
        self.cur: list[int] = []
        self.shadow: SegmentRecord | None = None
        self.shadow_from = 0  # cycle from which the shadow counts as valid
        self.pf_done: int | None = None

    # ---- inputs -------------------------------------------------------------------------
    def _check(self, cycle: int) -> None:
        if not isinstance(cycle, int) or cycle < self.now:
            raise ValueError(
                f"Input cycle must be an integer >= {self.now} (processed), not {cycle!r}"
            )

    def set_param(self, cycle: int, name: str, value: int, axis: int) -> None:
        """A per-axis configuration input (raw port value) from ``cycle`` on."""
        self._check(cycle)
        if name not in PARAMS:
            raise ValueError(f"Parameter must be one of {PARAMS}, not {name!r}")
        self.params[(name, axis)].set(cycle, int(value))
        self._inputs(cycle)["params"] = True

    def set_level(self, cycle: int, name: str, value: int, axis: int | None = None) -> None:
        """A level input (kill, stop_request, inhibit_pos/neg per axis) from ``cycle`` on."""
        self._check(cycle)
        key = (name, axis if name.startswith("inhibit") else None)
        if key not in self.levels:
            raise ValueError(f"Level must be one of {LEVELS} (inhibits with an axis), not {name!r}")
        self.levels[key].set(cycle, int(bool(value)))
        self._inputs(cycle)["levels"] = True

    def push_word(self, cycle: int, word: int) -> None:
        """``word_stb`` with ``word_data = word`` in ``cycle``."""
        self._check(cycle)
        self._inputs(cycle)["word"] = int(word) & 0xFFFF_FFFF

    def strobe(self, cycle: int, name: str, mask: int = 1) -> None:
        """A one-cycle strobe; ``mask`` selects axes (jog_*) or flags (clear_flags)."""
        self._check(cycle)
        if name not in STROBES:
            raise ValueError(f"Strobe must be one of {STROBES}, not {name!r}")
        d = self._inputs(cycle)
        d[name] = d.get(name, 0) | mask

    def _inputs(self, cycle: int) -> dict:
        if cycle not in self.inputs:
            heapq.heappush(self._input_heap, cycle)
        return self.inputs[cycle]

    # ---- per-axis helpers ---------------------------------------------------------------
    def _block(self, c: int) -> bool:
        if self.levels[("kill", None)].at(c):
            return True
        i = bisect.bisect_right(self.blocks, (c, c + 1)) - 1
        return i >= 0 and self.blocks[i][0] <= c < self.blocks[i][1]

    def _make_sg(self, a: int) -> StepGenModel:
        def timing(name: str, c: int) -> int:
            return self.params[(name, a)].at(c)

        def inhibit(side: str, c: int) -> int:
            return self.levels[(f"inhibit_{side}", a)].at(c)

        def next_level_change(c: int) -> int | None:
            cands = [tl.next_change(c) for tl in (self.levels[("kill", None)],
                                                   self.levels[("inhibit_pos", a)],
                                                   self.levels[("inhibit_neg", a)])]
            i = bisect.bisect_right(self.blocks, (c, c + 1))
            for j in (i - 1, i):
                if 0 <= j < len(self.blocks):
                    for x in self.blocks[j]:
                        if x > c:
                            cands.append(x)
            cands = [x for x in cands if x is not None and x > c]
            return min(cands) if cands else None

        return StepGenModel(self.tracks[a], timing, self._block, inhibit, next_level_change)

    def _p(self, name: str, a: int, c: int) -> int:
        return self.params[(name, a)].at(c)

    def _level(self, c: int) -> int:
        # a record in prefetch still counts in memory, then in the shadow: level never dips
        return len(self.mem) + (1 if self.shadow is not None else 0)

    def _shadow_valid(self, c: int) -> bool:
        return self.shadow is not None and c >= self.shadow_from

    def _set_flag(self, f: int, c: int) -> None:
        self.flag_sets[f].append(c)

    # ---- the run loop -------------------------------------------------------------------
    def _next_tick(self, c: int) -> int:
        """First tick cycle >= c."""
        return c + ((self.T - 1 - c) % self.T)

    def _first_bad_tick(self, after: int = -1) -> int | None:
        """First tick j in 1..N-1 of the current record, at a cycle >= ``after``, where
        |V(j)| exceeds vmax on any axis."""
        rec = self.rec
        assert rec is not None
        n = rec.n_ticks
        j_min = max(1, -(-(after - self.rec_T) // self.T))
        if n <= j_min:
            return None
        j = np.arange(j_min, n, dtype=np.int64)
        best = None
        for a in range(self.axes):
            vmax = self._p("vmax", a, self._cursor) << (ACC_FRAC - VELOCITY.frac)
            p = RecPiece(0, rec.p0[a], rec.d1[a], rec.d2[a], rec.d3[a])
            v1, v2 = p.d1 << (ACC_FRAC - D1.frac), p.d2 << (ACC_FRAC - D2.frac)
            V = v1 + j * v2 + (j * (j - 1) // 2) * p.d3
            bad = np.nonzero(np.abs(V) > vmax)[0]
            if bad.size:
                jb = int(j[bad[0]])
                best = jb if best is None else min(best, jb)
        return best

    def _next_control(self, limit: int) -> int:
        """The next cycle (>= now) the control logic must visit, or ``limit``."""
        cands = [limit]
        heap = self._input_heap
        while heap and heap[0] not in self.inputs:
            heapq.heappop(heap)
        if heap:
            cands.append(heap[0])
        if self.pf_done is not None:
            cands.append(self.pf_done)
        st = self.state
        if st == State.ARMED:
            start = max(self.now, self.shadow_from if self.shadow is not None else self.now)
            if self.shadow is not None:
                cands.append(self._next_tick(start))
        elif st == State.RUN:
            assert self.rec is not None
            end = self.rec_T + self.rec.n_ticks * self.T
            if self._bad_j is not None:
                end = min(end, self.rec_T + self._bad_j * self.T)
            cands.append(max(end, self.now) if end >= self.now else self._next_tick(self.now))
        elif st in (State.JOG, State.STOP):
            cands.append(self._next_tick(self.now))
        if self._seq:
            cands.append(self.now)
        return min(cands)

    def run_until(self, cycle: int) -> None:
        """Process every cycle < ``cycle``."""
        while True:
            x = self._next_control(cycle)
            if x >= cycle:
                break
            self._cycle(x)
            self.now = x + 1
        self.now = max(self.now, cycle)
        for a in range(self.axes):
            self.tracks[a].generate(cycle)
            self.sgs[a].advance(cycle)

    # ---- one visited cycle --------------------------------------------------------------
    def _cycle(self, x: int) -> None:
        self._cursor = x
        inp = self.inputs.pop(x, {})
        if self.pf_done is not None and self.pf_done <= x:
            self.pf_done = None
        tick = x % self.T == self.T - 1
        kill = self.levels[("kill", None)].at(x)
        abort = "abort" in inp
        stop_any = "stop" in inp or self.levels[("stop_request", None)].at(x)
        start = "start" in inp
        jog_start = inp.get("jog_start", 0)
        jog_stop = inp.get("jog_stop", 0)
        n = self.axes
        sets: set[int] = set()
        if any(self._p(t, a, x) == 0 for a in range(n)
               for t in ("step_len", "step_space", "dir_setup", "dir_hold")):
            sets.add(3)
        flush = False
        take = False
        clear_ramp = False
        st = self.state
        new_state = st
        shadow_valid = self._shadow_valid(x)

        def vmax_int(a: int) -> int:
            return self._p("vmax", a, x) << (ACC_FRAC - VELOCITY.frac)

        def bad_load() -> bool:
            rec = self.shadow
            return any(abs(rec.d1[a] << (ACC_FRAC - D1.frac)) > vmax_int(a) for a in range(n))

        def bad_jog(a: int) -> bool:
            return abs(self._p("jog_vel", a, x) << (ACC_FRAC - VELOCITY.frac)) > vmax_int(a)

        if abort and not kill:
            self.blocks.append((x, x + 1))
        if abort or kill:
            for a in range(n):
                self.tracks[a].generate(x + 1)
                self.sgs[a].advance(x + 1)
                S = self.tracks[a].S
                pos = self.sgs[a].pos
                self.tracks[a].add(LinPiece(x + 1, (pos << S) | (1 << (S - 1)), 0))
            flush = True
            clear_ramp = True
            new_state = State.IDLE
            self.target = [0] * n
            self._seq = 0
        else:
            ramp = self._ramp_step(x, tick, st)
            if st == State.IDLE:
                if start and not stop_any:
                    new_state = State.ARMED
                elif jog_start and not stop_any:
                    if any(jog_start >> a & 1 and not bad_jog(a) for a in range(n)):
                        new_state = State.JOG
                        clear_ramp = True
            elif st == State.ARMED:
                if stop_any:
                    new_state = State.IDLE
                    flush = True
                elif tick and shadow_valid:
                    if bad_load():
                        sets.add(3)
                        new_state, clear_ramp = State.STOP, True
                    else:
                        self._load(x)
                        take = True
                        new_state = State.RUN
            elif st == State.RUN:
                if "params" in inp:
                    self._bad_j = self._first_bad_tick(after=x)
                if tick:
                    rec = self.rec
                    j = (x - self.rec_T) >> self.k
                    if self.remaining_at(x) != 1:
                        if self._bad_j is not None and j == self._bad_j:
                            sets.add(3)
                            new_state, clear_ramp = State.STOP, True
                            self._leave_record(x, j, advanced=False)
                        # otherwise the advance is implicit in the record piece
                    else:
                        self.records_done += 1
                        if shadow_valid:
                            if bad_load():
                                sets.add(3)
                                new_state, clear_ramp = State.STOP, True
                                self._leave_record(x, rec.n_ticks, advanced=False)
                            else:
                                self._load(x)
                                take = True
                        elif self.last:
                            self._leave_record(x, rec.n_ticks, advanced=False, zero=True)
                            new_state, clear_ramp = State.IDLE, True
                        else:
                            sets.add(0)
                            new_state, clear_ramp = State.STOP, True
                            self._leave_record(x, rec.n_ticks, advanced=False)
                if stop_any:
                    # the record piece keeps driving the DDS until the first Stop tick
                    new_state, clear_ramp = State.STOP, True
            elif st == State.JOG:
                if (ramp is not None and ramp[1] and not ramp[0] and ramp[2]
                        and all(t == 0 for t in self.target) and not jog_start):
                    new_state = State.IDLE
                if stop_any:
                    new_state, clear_ramp = State.STOP, True
            elif st == State.STOP:
                if ramp is not None and ramp[1] and ramp[0] and ramp[2]:
                    new_state = State.IDLE
                    flush = True
            if (st == State.IDLE and not start) or st == State.JOG:
                if not stop_any:
                    for a in range(n):
                        if jog_start >> a & 1:
                            if bad_jog(a):
                                sets.add(3)
                            else:
                                jv = self._p("jog_vel", a, x)
                                self.target[a] = jv << (ACC_FRAC - VELOCITY.frac)
                        elif jog_stop >> a & 1:
                            self.target[a] = 0
            if stop_any:
                self.target = [0] * n
        if clear_ramp:
            self.ra = [0] * n
            self.rb = [0] * n
        self._fifo_cycle(x, inp.get("word"), flush, take)
        for f in sets:
            self._set_flag(f, x)
        cl = inp.get("clear_flags", 0)
        for f in range(4):
            if cl >> f & 1:
                self.flag_clears[f].append(x)
        self.state = new_state

    def remaining_at(self, x: int) -> int:
        return self.rec.n_ticks - ((x - self.rec_T) >> self.k) + 1

    def _load(self, x: int) -> None:
        rec = self.shadow
        assert rec is not None
        self.rec, self.rec_T = rec, x
        self.last = rec.last
        for a in range(self.axes):
            self.tracks[a].add(RecPiece(x + 1, rec.p0[a], rec.d1[a], rec.d2[a], rec.d3[a]))
        self._cursor = x
        self._bad_j = self._first_bad_tick()

    def _leave_record(self, x: int, j: int, advanced: bool, zero: bool = False) -> None:
        """At tick cycle x (tick j of the record) the record stops driving: acc(x+1) = P(j),
        velocity V(j-1) kept (or 0)."""
        rec = self.rec
        for a in range(self.axes):
            p = RecPiece(0, rec.p0[a], rec.d1[a], rec.d2[a], rec.d3[a])
            pj = p.poly(j)[0]
            vprev = p.poly(j - 1)[1]
            self.tracks[a].add(LinPiece(x + 1, pj << self.k, 0 if zero else vprev))
        self.rec = None

    def _rec_poly(self, a: int, j: int) -> tuple[int, int, int]:
        rec = self.rec
        return RecPiece(0, rec.p0[a], rec.d1[a], rec.d2[a], rec.d3[a]).poly(j)

    def _ramp_step(self, x: int, tick: bool, st: int) -> tuple[bool, bool, bool] | None:
        """The time-shared ramp in cycle x: a Jog/Stop tick steps axis 0, then axis i in cycle
        tick + i. Returns (stop mode, last axis, all velocities so far zero) or None."""
        if tick and st in (State.JOG, State.STOP):
            stop, cur = st == State.STOP, 0
        elif self._seq:
            stop, cur = self._seq_stop, self._seq
        else:
            return None
        acc_next = self._acc_after(cur, x)
        vel = self.tracks[cur].vel_at(x)
        if stop:
            v2, ra, rb = ramp_tick(vel, 0, self._p("stop_decel", cur, x) << 6, 0,
                                   self.ra[cur], self.rb[cur])
        else:
            v2, ra, rb = ramp_tick(vel, self.target[cur], self._p("jog_accel", cur, x) << 6,
                                   self._p("jog_jerk", cur, x), self.ra[cur], self.rb[cur])
        self.ra[cur], self.rb[cur] = ra, rb
        self.tracks[cur].add(LinPiece(x + 1, acc_next, v2))
        zero = (True if cur == 0 else self._seq_zero) and v2 == 0
        last = cur == self.axes - 1
        self._seq = 0 if last else cur + 1
        self._seq_stop, self._seq_zero = stop, zero
        return stop, last, zero

    def _acc_after(self, a: int, x: int) -> int:
        """acc in cycle x+1 when cycle x adds the current velocity."""
        tr = self.tracks[a]
        return tr.acc_at(x) + tr.vel_at(x)

    # ---- FIFO -----------------------------------------------------------------------------
    def _fifo_cycle(self, x: int, word: int | None, flush: bool, take: bool) -> None:
        if flush:
            self.mem, self.shadow, self.pf_done = [], None, None
            self.widx, self.discard, self.cur = 0, False, []
            return
        if word is not None:
            if self.widx == 0:
                if self._level(x) >= self.depth:
                    self._set_flag(1, x)
                    self.discard = True
                else:
                    self.discard = False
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
        if self.shadow is None and self.pf_done is None and self.mem:
            # starts in cycle x+1, shadow valid from x+1+W+2
            self.shadow = self.mem.pop(0)
            self.shadow_from = x + 1 + self.W + 2
            self.pf_done = self.shadow_from

    # ---- outputs --------------------------------------------------------------------------
    def step_edges(self, axis: int) -> list[int]:
        """Cycles in which ``step[axis]`` is first high (rising edges), processed so far."""
        return list(self.sgs[axis].rises)

    def dir_edges(self, axis: int) -> list[tuple[int, int]]:
        """(first cycle with the new level, level) of every ``dir[axis]`` change."""
        return list(self.sgs[axis].dir_changes)

    def position(self, axis: int) -> int:
        """Emitted position [steps] at the processed horizon."""
        return self.sgs[axis].pos

    def commanded(self, axis: int) -> int:
        return self.tracks[axis].cmd_at(self.now - 1)

    def velocity(self, axis: int) -> int:
        """Current increment (``vel`` output, VEL_ACC scale) at the horizon."""
        return self.tracks[axis].vel_at(self.now)

    def fifo_level(self) -> int:
        return self._level(self.now)

    def flags(self) -> int:
        """Sticky flags as the ``flags`` output shows them in cycle ``now``."""
        out = 0
        sets = [list(s) for s in self.flag_sets]
        for a in range(self.axes):
            sets[2] += [b - 1 for (_, b) in self.sgs[a].waits]
        # a zero step-timing value sets bad_value in every cycle it is 0
        for (name, _a), tl in self.params.items():
            if name in ("step_len", "step_space", "dir_setup", "dir_hold"):
                for i, (c, v) in enumerate(zip(tl.c, tl.v, strict=True)):
                    end = tl.c[i + 1] if i + 1 < len(tl.c) else self.now
                    if v == 0 and c < self.now:
                        sets[3].append(min(end, self.now) - 1)
        for f in range(4):
            last_set = max((c for c in sets[f] if c < self.now), default=None)
            last_clr = max((c for c in self.flag_clears[f] if c < self.now), default=None)
            if last_set is not None and (last_clr is None or last_set >= last_clr):
                out |= 1 << f
        return out

    def push_records(self, cycle: int, words: Sequence[int], gap: int = 1) -> int:
        """Push words one per ``gap`` cycles from ``cycle``; returns the next free cycle."""
        for w in words:
            self.push_word(cycle, w)
            cycle += gap
        return cycle
