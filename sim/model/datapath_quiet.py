"""Quiet control cycles of :class:`sim.model.datapath.DatapathModel`: batch them without the
full-core model ending a chunk after each.

While an axis jogs or stops, the time-shared ramp makes the control logic visit ``2 * axes``
cycles per tick (operands, results landing :data:`sim.model.ramp.RAMP_LATENCY` later). The
full-core model used to end a chunk after each visited cycle, so that the interlocks could see
the registers that changed. Most of these cycles change nothing the interlocks see: no state
change, no flag set or cleared, no FIFO level change; only the DDS pieces, the ramp registers
and the sequencer move. Such a cycle is *quiet*; :meth:`QuietMixin.run_quiet` processes every
quiet cycle before a limit in one call and stops in front of the first one that is not.

Quiet is decided before the cycle is processed, from the same rules as
:meth:`sim.model.datapath_control.ControlMixin._cycle`, so nothing has to be undone when a
cycle turns out not to be; :meth:`QuietMixin.snap_control` / :meth:`QuietMixin.restore_control`
undo a whole batch when the full-core model must cut the chunk earlier (``timing_wait`` rising
inside it). Pure integers.
"""

from __future__ import annotations

from dataclasses import dataclass

from .datapath_control import State
from .stepgen import LinPiece, RecPiece

__all__ = ["ControlSnap", "QuietMixin"]

_TIMING = ("step_len", "step_space", "dir_setup", "dir_hold")


@dataclass
class ControlSnap:
    """What a run of quiet cycles changes in the datapath model (to undo it)."""

    now: int
    cursor: int
    target: list[int]
    ra: list[int]
    rb: list[int]
    seq: tuple[int, bool, int]
    ramp_pending: list[tuple[int, int, bool, int, int, int]]
    pieces: list[list[LinPiece | RecPiece]]


class QuietMixin:
    """Methods batching quiet control cycles; the state lives in ``DatapathModel``."""

    def _quiet(self, x: int) -> bool:
        """True if visiting control cycle ``x`` (>= now) changes nothing but the DDS pieces,
        the ramp registers and the ramp sequencer (see the module docstring)."""
        st = self.state
        if st not in (State.JOG, State.STOP) or x in self.inputs:
            return False
        if self.levels[("kill", None)].at(x):
            return False  # every cycle under kill rebases the axes
        if st == State.JOG and self.levels[("stop_request", None)].at(x):
            return False  # Jog -> Stop
        fifo = self.fifo
        if fifo.shadow is None and fifo.mem:
            return False  # a prefetch would start
        if self.zero_timing_seen:
            for a in range(self.axes):
                for t in _TIMING:
                    if self._p(t, a, x) == 0:
                        return False  # bad_value is set in every visited cycle
        pend = self._ramp_pending
        if pend and pend[0][0] == x and pend[0][1] == self.axes - 1:
            # the last axis' result lands: the only ramp cycle that may end Jog or Stop
            _, axis, stop, v2, _, _ = pend[0]
            zero = (True if axis == 0 else self._seq_zero) and v2 == 0
            if st == State.JOG and not stop and zero and not any(self.target):
                return False
            if st == State.STOP and stop and zero:
                return False
        return True

    def run_quiet(self, limit: int, stop_at: int | None = None) -> int:
        """Process control cycles < ``limit`` while they are quiet (and < ``stop_at``).

        Returns the first control cycle left unprocessed (or ``limit``). ``now`` is then
        just after the last processed cycle; the DDS pieces are added, the step generators
        not advanced (:meth:`run_until` does that).
        """
        end = limit if stop_at is None else min(limit, stop_at)
        while True:
            x = self._next_control(limit)
            if x >= limit:
                return limit
            if x >= end or not self._quiet(x):
                return x
            self._cycle(x)
            self.now = x + 1

    def snap_control(self) -> ControlSnap:
        """What :meth:`run_quiet` may change, to undo it with :meth:`restore_control`."""
        return ControlSnap(self.now, self._cursor, list(self.target), list(self.ra),
                           list(self.rb), (self._seq, self._seq_zero, self._seq_at),
                           list(self._ramp_pending), [list(tr.pieces) for tr in self.tracks])

    def restore_control(self, s: ControlSnap) -> None:
        """Undo the quiet cycles processed since ``s`` was taken (the step generators and
        their generated events are restored separately, by :mod:`sim.model.lookahead`)."""
        self.now, self._cursor = s.now, s.cursor
        self.target, self.ra, self.rb = list(s.target), list(s.ra), list(s.rb)
        self._seq, self._seq_zero, self._seq_at = s.seq
        self._ramp_pending = list(s.ramp_pending)
        for tr, pieces in zip(self.tracks, s.pieces, strict=True):
            tr.pieces = list(pieces)
