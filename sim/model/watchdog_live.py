"""The watchdog's ``expired`` output kept incrementally, for the full-core model.

:func:`sim.model.watchdog.predict_watchdog` recomputes the whole history per call; a host that
kicks every few milliseconds over a long program would make that quadratic. This class applies
the same rule event by event (``tests/test_model_core_faults.py`` checks it against
``predict_watchdog`` on random kick / period sequences). Pure integers.
"""

from __future__ import annotations

import bisect

from .inputs import Changes, value_at

__all__ = ["LiveWatchdog"]


class LiveWatchdog:
    """``expired`` of ``hdl.watchdog`` as a change list, kept incrementally.

    The rule of :func:`sim.model.watchdog.predict_watchdog`: at an event cycle ``t`` (period
    write or kick) with ``p = period(t)``: ``p == 0`` disarms and clears; a kick arms, clears
    and restarts the count; else an armed watchdog expires on the edge ending ``t`` if
    ``t - last_kick >= p``. Between events it expires on the edge ending
    ``max(t + 1, last_kick + p)``, visible one cycle later. Events come in nondecreasing cycles.
    """

    def __init__(self) -> None:
        self.period = 0
        self.armed = 0
        self.expired = 0
        self.last_kick = 0
        self.changes: Changes = []  # confirmed (cycle, expired) changes
        self.pending: int | None = None  # predicted expiry (first cycle expired reads 1)

    def _settle(self, t: int) -> None:
        if self.pending is not None and self.pending <= t:
            self.changes.append((self.pending, 1))
            self.expired = 1
        self.pending = None

    def event(self, t: int, *, period: int | None = None, kick: bool = False) -> None:
        self._settle(t)
        if period is not None:
            self.period = period
        p = self.period
        was = self.expired
        if p == 0:
            self.armed = self.expired = 0
        elif kick:
            self.armed, self.expired, self.last_kick = 1, 0, t
        elif self.armed and not self.expired and t - self.last_kick >= p:
            self.expired = 1
        if self.expired != was:
            self.changes.append((t + 1, self.expired))
        if self.armed and not self.expired:
            self.pending = max(t + 1, self.last_kick + p) + 1

    def value(self, c: int) -> int:
        if self.pending is not None and c >= self.pending:
            return 1
        return value_at(self.changes, c, 0)

    def next_change(self, c: int) -> int | None:
        i = bisect.bisect_right(self.changes, (c, 2))
        if i < len(self.changes):
            return self.changes[i][0]
        return self.pending if self.pending is not None and self.pending > c else None

