"""Bit-exact, event-driven model of ``hdl.inputs``: synchroniser, polarity and debouncer.

Pure integers, no per-cycle loop: a pin is described by its change list and the model returns
the cycles at which the conditioned level changes.

Conventions (shared by every model in ``sim.model``):

* Cycle ``c`` is the clock period sampled by rising edge number ``c`` (the first edge after reset
  ends cycle 0). A *change list* ``[(cycle, value), ...]`` (sorted, cycles >= 0) says the signal
  holds ``value`` from ``cycle`` on; before its first entry it holds its initial value.
* A *schedule* (for a setting such as ``debounce``) is a plain int (constant) or a change list
  whose initial value is given separately (``debounce``: 0, ``active_low``: the port's reset).
* An output change ``(c, v)`` means the registered output reads ``v`` from cycle ``c`` on.

The RTL timing this reproduces (see ``hdl/inputs.py``): ``synced(c) = pin(c - 2)`` (the
flip-flops start at the input's idle level), ``s = synced ^ active_low``, and the debouncer
accepts a run of ``s != L`` that started at cycle ``a`` on the first cycle ``t >= a`` with
``t - a + 1 >= max(debounce(t), 1)``, visible from ``t + 1``. Prescaled (``debounce_shift``
k > 0, the area-first build): on the first ``t >= a`` with ``t // 2**k - a // 2**k >=
m(t)`` (the prescaler's ticks, in cycles ``c % 2**k == 2**k - 1``, in ``[a, t)``), where
``m(t)`` is ``debounce(t - 1)`` in ticks, rounded up (0 for ``<= 1``; ``debounce(-1) = 0``).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Mapping, Sequence

__all__ = ["DEBOUNCE_SHIFT", "Changes", "InputsModel", "Schedule", "condition_input",
           "value_at"]

Changes = list[tuple[int, int]]
Schedule = int | Sequence[tuple[int, int]]

SYNC_STAGES = 2
DEBOUNCE_SHIFT = 8  # the area-first build's debounce prescaler (hdl.inputs.DEBOUNCE_SHIFT)


def _as_changes(schedule: Schedule, initial: int, field: str) -> Changes:
    """Normalise a schedule to a change list starting at cycle 0."""
    if isinstance(schedule, int):
        return [(0, schedule)]
    out: Changes = [(0, initial)]
    last = -1
    for cycle, value in schedule:
        if not isinstance(cycle, int) or cycle < 0 or cycle < last:
            raise ValueError(
                f"{field} change cycles must be non-negative and sorted, not {cycle!r} after {last}"
            )
        last = cycle
        if cycle == out[-1][0]:
            out[-1] = (cycle, value)
        else:
            out.append((cycle, value))
    return out


def value_at(changes: Sequence[tuple[int, int]], cycle: int, initial: int = 0) -> int:
    """Value of a change list during ``cycle``."""
    index = bisect_right(changes, (cycle, float("inf"))) - 1
    return initial if index < 0 else changes[index][1]


def _compress(changes: Changes) -> Changes:
    """Drop entries that do not change the value."""
    out: Changes = []
    for cycle, value in changes:
        if not out or out[-1][1] != value:
            out.append((cycle, value))
    return out


def condition_input(
    pin: Sequence[tuple[int, int]],
    *,
    idle_level: int,
    active_low: Schedule,
    debounce: Schedule = 0,
    active_low_init: int | None = None,
    debounce_shift: int = 0,
    debounce_width: int = 24,
) -> Changes:
    """Predict the conditioned level of one input bit.

    Parameters
    ----------
    pin : change list of the raw pin level (0/1); before its first entry the pin is at
        ``idle_level``.
    idle_level : int
        Raw level the synchroniser flip-flops start at (the default polarity's inactive level).
    active_low : schedule of the polarity bit (1 = active-low).
    debounce : schedule of the ``debounce`` port [cycles].
    active_low_init : initial polarity when ``active_low`` is a change list (default
        ``idle_level``: the reset polarity is active-low exactly when the idle pin level is 1).
    debounce_shift, debounce_width : the conditioner's parameters (``hdl.inputs``).

    Returns
    -------
    Changes
        Change list of the conditioned level (1 = active); the level is 0 before its first entry.
    """
    pol = _as_changes(active_low, idle_level if active_low_init is None else active_low_init,
                      "active_low")
    deb = _as_changes(debounce, 0, "debounce")
    if debounce_shift:
        deb = _in_ticks(deb, debounce_shift, debounce_width)
    raw = _as_changes(pin, idle_level, "pin")
    # Synchronised level s(c) = raw(c - 2) ^ pol(c): change points are the shifted pin changes
    # and the polarity changes.
    points = sorted({c + SYNC_STAGES for c, _ in raw} | {c for c, _ in pol} | {0})
    s = _compress([
        (c, value_at(raw, c - SYNC_STAGES, idle_level) ^ value_at(pol, c)) for c in points
    ])
    out: Changes = []
    level = 0
    deb_cycles = [c for c, _ in deb]
    for index, (start, value) in enumerate(s):
        if value == level:
            continue
        end = s[index + 1][0] if index + 1 < len(s) else None
        accepted = _first_accept(start, end, deb, deb_cycles, debounce_shift)
        if accepted is not None:
            out.append((accepted + 1, value))
            level = value
    return out


def _first_accept(start: int, end: int | None, deb: Changes, deb_cycles: list[int],
                  shift: int = 0) -> int | None:
    """First cycle t in [start, end) with t - start + 1 >= max(debounce(t), 1), or None;
    prescaled (``shift``, ``deb`` in ticks: :func:`_in_ticks`): with t // 2**shift -
    start // 2**shift >= m(t)."""
    piece = bisect_right(deb_cycles, start) - 1
    while True:
        piece_start, setting = deb[piece]
        piece_end = deb[piece + 1][0] if piece + 1 < len(deb) else None
        earliest = (((start >> shift) + setting) << shift if shift
                    else start + max(setting, 1) - 1)
        t = max(piece_start, start, earliest)
        if (piece_end is None or t < piece_end) and (end is None or t < end):
            return t
        if piece_end is None or (end is not None and piece_end >= end):
            return None
        piece += 1


def _in_ticks(deb: Changes, k: int, width: int) -> Changes:
    """The prescaled setting m(c) (ticks) from the cycle setting: one cycle late, rounded up,
    0 for a setting <= 1, at most ``2**(width - k) - 1``."""
    top = (1 << (width - k)) - 1

    def ticks(d: int) -> int:
        return 0 if d <= 1 else min(-(-d >> k), top)

    return _compress([(0, 0)] + [(c + 1, ticks(v)) for c, v in deb])


class InputsModel:
    """All inputs of one ``InputConditioner`` (same names as its ports, per bit).

    Parameters
    ----------
    n_axes : int
        Axis count of the conditioner.
    debounce : schedule of the shared ``debounce`` port [cycles].
    debounce_shift : the conditioner's prescaler (0: none; the area-first build:
        :data:`DEBOUNCE_SHIFT`).
    active_low : mapping from group name (``limit_min``, ``limit_max``, ``alarm``,
        ``material``) to a schedule of that port's value (all bits); missing groups keep the
        reset values (all active-low, material active-high). ``estop`` is always active-low.
    """

    GROUPS = ("estop", "limit_min", "limit_max", "alarm", "material")

    def __init__(
        self,
        n_axes: int = 4,
        debounce: Schedule = 0,
        active_low: Mapping[str, Schedule] | None = None,
        debounce_shift: int = 0,
    ) -> None:
        if not isinstance(n_axes, int) or not 1 <= n_axes <= 16:
            raise ValueError(f"Axis count must be an integer in 1..16, not {n_axes!r}")
        self.n_axes = n_axes
        self.debounce = debounce
        self.debounce_shift = debounce_shift
        self.active_low = dict(active_low or {})
        unknown = set(self.active_low) - set(self.GROUPS[1:])
        if unknown:
            raise ValueError(f"Polarity group must be one of {self.GROUPS[1:]}, not {unknown!r}")

    def width(self, group: str) -> int:
        return 1 if group in ("estop", "material") else self.n_axes

    def idle_level(self, group: str) -> int:
        """Raw pin level that reads inactive under the reset polarity."""
        return 0 if group == "material" else 1

    def condition(self, group: str, bit: int, pin: Sequence[tuple[int, int]]) -> Changes:
        """Conditioned change list of bit ``bit`` of ``group`` given its raw pin change list."""
        if group not in self.GROUPS:
            raise ValueError(f"Input group must be one of {self.GROUPS}, not {group!r}")
        if not 0 <= bit < self.width(group):
            raise ValueError(f"Bit of {group} must be in 0..{self.width(group) - 1}, not {bit!r}")
        idle = self.idle_level(group)
        if group == "estop":
            pol: Changes = [(0, 1)]
        else:
            sched = self.active_low.get(group, (1 << self.width(group)) - 1 if idle else 0)
            if isinstance(sched, int):
                pol = [(0, (sched >> bit) & 1)]
            else:
                pol = [(0, idle)] + [(c, (v >> bit) & 1) for c, v in sched]
        return condition_input(pin, idle_level=idle, active_low=pol, debounce=self.debounce,
                               debounce_shift=self.debounce_shift)

    def condition_group(self, group: str, pin: Sequence[tuple[int, int]]) -> Changes:
        """Conditioned change list of a whole group (a mask over axes) from the change list
        of the group's raw pin word (before its first entry every pin is at its idle level)."""
        width = self.width(group)
        per_bit = [
            dict(self.condition(group, b, _compress([(c, (w >> b) & 1) for c, w in pin])))
            for b in range(width)
        ]
        word, out = 0, []
        for cycle in sorted({c for changes in per_bit for c in changes}):
            for b in range(width):
                if cycle in per_bit[b]:
                    word = (word & ~(1 << b)) | (per_bit[b][cycle] << b)
            out.append((cycle, word))
        return _compress(out)
