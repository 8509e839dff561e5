"""A minimal progress bar on stderr that only appears for runs longer than a second.

Planners call ``update(done, total)`` as often as they like; the bar redraws at most ten times a
second, stays silent for the first ``delay_s`` seconds (short runs print nothing) and
:meth:`close` ends its line.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["ProgressBar"]


class ProgressBar:
    """Progress of one labelled run, drawn as ``label [#####.....] 50% 1.2 s``.

    Parameters
    ----------
    label : str
        Shown before the bar.
    stream : text stream, optional
        Where to draw (default ``sys.stderr``).
    delay_s : float
        Nothing is drawn before this much wall time has passed [s].
    width : int
        Bar width [characters].
    """

    def __init__(
        self, label: str, stream: TextIO | None = None, delay_s: float = 1.0, width: int = 30
    ) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.delay_s = delay_s
        self.width = width
        self._t0 = time.monotonic()
        self._last_draw = -1.0
        self.drawn = False

    def update(self, done: int, total: int) -> None:
        """Record that ``done`` of ``total`` units of work are finished."""
        now = time.monotonic()
        if now - self._t0 < self.delay_s or now - self._last_draw < 0.1:
            return
        self._last_draw = now
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        filled = round(frac * self.width)
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {frac:4.0%} {now - self._t0:5.1f} s")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        """End the bar's line (if one was drawn)."""
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False
