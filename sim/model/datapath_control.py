"""The per-cycle control logic of :class:`sim.model.datapath.DatapathModel`: the state machine,
record loading and leaving, the vmax checks and the time-shared ramp, mirroring
``hdl/datapath.py`` rule for rule (the rules are listed in that module's docstring)."""

from __future__ import annotations

import heapq

import numpy as np

from sw.formats import ACC_FRAC, D1, D2, VELOCITY

from .ramp import ramp_tick
from .stepgen import LinPiece, RecPiece

__all__ = ["ControlMixin", "State"]


class State:
    """Datapath state encoding (as ``hdl.datapath.State``)."""

    IDLE, ARMED, RUN, JOG, STOP = range(5)


class ControlMixin:
    """Methods of the model visiting one cycle; the state lives in ``DatapathModel``."""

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
        st = self.state
        if st == State.ARMED:
            if self.fifo.shadow is not None:
                cands.append(self._next_tick(max(self.now, self.fifo.shadow_from)))
        elif st == State.RUN:
            assert self.rec is not None
            end = self.rec_T + self.rec.n_ticks * self.T
            if self._bad_j is not None:
                end = min(end, self.rec_T + self._bad_j * self.T)
            cands.append(max(end, self.now) if end >= self.now else self._next_tick(self.now))
        elif st in (State.JOG, State.STOP):
            cands.append(self._next_tick(self.now))
        if self._seq:
            cands.append(max(self.now, self._seq_at))
        if self._ramp_pending:
            cands.append(self._ramp_pending[0][0])
        return min(cands)

    # ---- one visited cycle --------------------------------------------------------------
    def _cycle(self, x: int) -> None:
        self._cursor = x
        inp = self.inputs.pop(x, {})
        tick = x % self.T == self.T - 1
        kill = self.levels[("kill", None)].at(x)
        abort = "abort" in inp
        stop_any = "stop" in inp or self.levels[("stop_request", None)].at(x)
        start = "start" in inp
        jog_start = inp.get("jog_start", 0)
        jog_stop = inp.get("jog_stop", 0)
        if self.jog_delay and (jog_start or jog_stop) and self._jog_cancelled(x):
            jog_start = jog_stop = 0
        n = self.axes
        sets: set[int] = set()
        if self.zero_timing_seen and any(
                self._p(t, a, x) == 0 for a in range(n)
                for t in ("step_len", "step_space", "dir_setup", "dir_hold")):
            sets.add(3)
        flush = False
        take = False
        clear_ramp = False
        st = self.state
        new_state = st
        shadow_valid = self.fifo.shadow_valid(x)

        def vmax_int(a: int, c: int = x) -> int:
            return self._p("vmax", a, c) << (ACC_FRAC - VELOCITY.frac)

        def bad_load() -> bool:
            # registered in the gateware: the compare uses vmax of the cycle before
            rec = self.fifo.shadow
            return any(abs(rec.d1[a] << (ACC_FRAC - D1.frac)) > vmax_int(a, max(x - 1, 0))
                       for a in range(n))

        def bad_jog(a: int) -> bool:
            # registered in the gateware too: jog_vel and vmax of the cycle before jog_start
            # (area-first: jog_vel of the strobe's cycle, read from block RAM)
            c = max(x - 1, 0)
            return (abs(self._p("jog_vel", a, x - self.jog_delay) << (ACC_FRAC - VELOCITY.frac))
                    > vmax_int(a, c))

        if abort and not kill:
            self.blocks.append((x, x + 1))
            for a in range(n):
                self._note_level_change(a, x)
                self._note_level_change(a, x + 1)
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
            self._set_targets(x, [0] * n)
            self._seq = 0
            self._ramp_pending = []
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
                if "params" in inp and self.rec is not None:
                    # the registered vmax compare sees this cycle's vmax from the next tick on
                    self._bad_j = self._first_bad_tick(after=x + 1)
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
                                jv = self._p("jog_vel", a, x - self.jog_delay)
                                self._set_target(x, a, jv << (ACC_FRAC - VELOCITY.frac))
                        elif jog_stop >> a & 1:
                            self._set_target(x, a, 0)
            if stop_any:
                self._set_targets(x, [0] * n)
        if clear_ramp:
            self.ra = [0] * n
            self.rb = [0] * n
        if self.fifo.cycle(x, inp.get("word"), flush, take):
            sets.add(1)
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
        rec = self.fifo.shadow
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

    def _ramp_step(self, x: int, tick: bool, st: int) -> tuple[bool, bool, bool] | None:
        """The time-shared ramp in cycle x. A Jog/Stop tick feeds axis 0, then axis i in
        cycle tick + ramp_stride * i; its result lands ramp_latency cycles later. Returns the
        landing axis' (stop mode, last axis, all velocities so far zero), or None."""
        if tick and st in (State.JOG, State.STOP):
            cur = 0
            # a record left running into Stop no longer advances at ticks: freeze its current
            # velocity until the ramp's result lands
            for a in range(self.axes):
                tr = self.tracks[a]
                if isinstance(tr.pieces[-1], RecPiece):
                    tr.add(LinPiece(x + 1, self._acc_after(a, x), tr.vel_at(x)))
        elif self._seq:
            # the sequencer's next entry is always a visited cycle (_next_control)
            assert x <= self._seq_at, f"ramp entry of axis {self._seq} at {self._seq_at} missed"
            cur = self._seq if x == self._seq_at else None
        else:
            cur = None
        if cur is not None:
            # the mode is the state's in the cycle the axis enters: a stop that began during a
            # Jog sequence feeds the axes still to come in stop mode
            stop = st == State.STOP
            vel = self.tracks[cur].vel_at(x)
            if stop:
                res = ramp_tick(vel, 0, self._p("stop_decel", cur, x) << 6, 0,
                                self.ra[cur], self.rb[cur])
            else:
                res = ramp_tick(vel, self._entry_target(x, cur), self._p("jog_accel", cur, x) << 6,
                                self._p("jog_jerk", cur, x), self.ra[cur], self.rb[cur])
            self._ramp_pending.append((x + self.ramp_latency, cur, stop, *res))
            self._seq = 0 if cur == self.axes - 1 else cur + 1
            self._seq_at = x + self.ramp_stride
        if not self._ramp_pending or self._ramp_pending[0][0] != x:
            return None
        _, axis, stop, v2, ra, rb = self._ramp_pending.pop(0)
        self.tracks[axis].add(LinPiece(x + 1, self._acc_after(axis, x), v2))
        self.ra[axis], self.rb[axis] = ra, rb
        zero = (True if axis == 0 else self._seq_zero) and v2 == 0
        self._seq_zero = zero
        return stop, axis == self.axes - 1, zero

    def _set_target(self, x: int, a: int, value: int) -> None:
        """Axis ``a``'s jog target from cycle ``x + 1`` on (the value before is kept for
        ``_entry_target``)."""
        if value != self.target[a]:
            before = self._target_before[a]
            if before is None or before[0] != x:  # (the first change of cycle x keeps it)
                self._target_before[a] = (x, self.target[a])
            self.target[a] = value

    def _set_targets(self, x: int, values: list[int]) -> None:
        for a, v in enumerate(values):
            self._set_target(x, a, v)

    def _jog_cancelled(self, x: int) -> bool:
        """Area-first: a kill, abort or stop in the cycle of the jog strobes acting in ``x``
        or the one after drops them (``hdl.datapath._jog_reads``)."""
        stop_req = self.levels[("stop_request", None)]
        return any(self._block(y) or stop_req.at(y) or y in self._stop_strobes
                   for y in range(x - self.jog_delay, x))

    def _entry_target(self, x: int, a: int) -> int:
        """The target axis ``a``'s ramp entry in cycle ``x`` works toward: the current one,
        but on the area-first build (targets in block RAM, read in the cycle before the
        entry) not a change made in cycle ``x - 1``."""
        changed = self._target_before[a]
        if self.target_read_ahead and changed is not None and changed[0] == x - 1:
            return changed[1]
        return self.target[a]

    def _acc_after(self, a: int, x: int) -> int:
        """acc in cycle x+1 when cycle x adds the current velocity."""
        tr = self.tracks[a]
        return tr.acc_at(x) + tr.vel_at(x)

