"""Bit-exact, event-driven model of ``hdl.watchdog``: predicts when ``armed`` / ``expired`` change.

Pure integers. Cycle and change-list conventions as in :mod:`sim.model.inputs`. The rule it
reproduces: with the last kick in cycle ``k`` (kicks count only while ``period`` != 0), and no
kick since, the edge ending cycle ``t`` sets ``expired`` when ``t - k >= period(t)``; a kick or
``period`` = 0 clears it (period 0 also disarms; it wins over a kick in the same cycle).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

__all__ = ["WatchdogModel", "WatchdogTrace", "predict_watchdog"]

Changes = list[tuple[int, int]]


@dataclass
class WatchdogTrace:
    """Predicted change lists (value from that cycle on; both 0 before their first entry)."""

    armed: Changes = field(default_factory=list)
    expired: Changes = field(default_factory=list)


def _record(changes: Changes, cycle: int, value: int) -> None:
    current = changes[-1][1] if changes else 0
    if value != current:
        changes.append((cycle, value))


def predict_watchdog(
    kicks: Iterable[int],
    period: int | Sequence[tuple[int, int]],
    *,
    period_init: int = 0,
) -> WatchdogTrace:
    """Predict ``armed`` and ``expired`` for given kick cycles and a ``period`` schedule.

    Parameters
    ----------
    kicks : cycles in which the ``kick`` strobe is high.
    period : constant ``period`` [cycles] or its change list (value from that cycle on).
    period_init : ``period`` before the first entry of a change list (the port resets to 0).
    """
    kick_set = sorted(set(kicks))
    if kick_set and kick_set[0] < 0:
        raise ValueError(f"Kick cycles must be non-negative, not {kick_set[0]!r}")
    changes = [(0, period)] if isinstance(period, int) else [(0, period_init), *period]
    for cycle, value in changes:
        if not isinstance(value, int) or value < 0:
            raise ValueError(f"Watchdog period must be a non-negative integer, not {value!r}")
        if cycle < 0:
            raise ValueError(f"Period change cycles must be non-negative, not {cycle!r}")
    periods = dict(changes)  # later entries for the same cycle win, as in the RTL
    events = sorted(set(kick_set) | set(periods))
    kick_lookup = set(kick_set)
    trace = WatchdogTrace()
    armed = expired = 0
    last_kick = 0
    p = period_init if not isinstance(period, int) else period
    for index, t in enumerate(events):
        p = periods.get(t, p)
        # The edge ending event cycle t.
        if p == 0:
            armed = expired = 0
        elif t in kick_lookup:
            armed, expired, last_kick = 1, 0, t
        elif armed and not expired and t - last_kick >= p:
            expired = 1
        _record(trace.armed, t + 1, armed)
        _record(trace.expired, t + 1, expired)
        # Quiet cycles up to the next event: period is constant, only the count moves.
        if armed and not expired:
            nxt = events[index + 1] if index + 1 < len(events) else None
            expiry = max(t + 1, last_kick + p)
            if nxt is None or expiry < nxt:
                expired = 1
                _record(trace.expired, expiry + 1, 1)
    return trace


class WatchdogModel:
    """Incremental front end to :func:`predict_watchdog` for a full-core model.

    Feed kicks and period writes as they happen (cycles non-decreasing), then ask for the
    trace; the trace is recomputed from the whole history, which stays cheap because only
    events are stored.
    """

    def __init__(self, period: int = 0) -> None:
        self._period_changes: Changes = [(0, period)]
        self._kicks: list[int] = []

    def kick(self, cycle: int) -> None:
        self._kicks.append(cycle)

    def set_period(self, cycle: int, period: int) -> None:
        self._period_changes.append((cycle, period))

    def trace(self) -> WatchdogTrace:
        """Predicted ``armed`` / ``expired`` change lists for everything fed so far."""
        # A stable sort keeps same-cycle writes in order, so the last one wins, as in the RTL.
        changes = sorted(self._period_changes, key=lambda change: change[0])
        return predict_watchdog(self._kicks, changes[1:], period_init=changes[0][1])
