"""Vectorised exact path: commanded integer positions at every tick of a whole program.

Bit-exact with the gateware's interpolator at tick boundaries (the DDS accumulator then equals
the forward-difference position), for records that run back to back. numpy int64 only, no
floats: ``P(j) - p0 < 2**58`` (see :func:`sw.segments.record_positions`), and ``p0`` is split
into integer and fraction parts so the sum never overflows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sw.formats import ACC_FRAC, D1, D2, P0
from sw.segments import SegmentRecord

__all__ = ["record_arrays", "tick_positions"]


def record_arrays(records: Sequence[SegmentRecord]) -> tuple[np.ndarray, ...]:
    """Records → (n_ticks (R,), p0, d1, d2, d3 (R, axes)) int64 arrays."""
    n = np.array([r.n_ticks for r in records], dtype=np.int64)
    fields = [np.array([getattr(r, f) for r in records], dtype=np.int64)
              for f in ("p0", "d1", "d2", "d3")]
    return (n, *fields)


def tick_positions(n_ticks: np.ndarray, p0: np.ndarray, d1: np.ndarray, d2: np.ndarray,
                   d3: np.ndarray, *, end: bool = True, fraction: bool = False) -> np.ndarray:
    """Commanded positions [steps] at ticks ``0..sum(n_ticks)`` (last one with ``end``).

    Parameters
    ----------
    n_ticks : ndarray, shape (R,)
        Record lengths [ticks].
    p0, d1, d2, d3 : ndarray, shape (R, axes)
        Raw record fields (formats P0, D1, D2, D3).
    fraction : bool
        Also return the fraction below the integer position, in units of 2**-ACC_FRAC steps.

    Returns
    -------
    ndarray, shape (sum(n_ticks) [+ 1], axes), int64 (and the fractions, same shape)
    """
    n_ticks = np.asarray(n_ticks, dtype=np.int64)
    rec = np.repeat(np.arange(n_ticks.size), n_ticks)
    starts = np.cumsum(n_ticks) - n_ticks
    j = np.arange(rec.size, dtype=np.int64) - starts[rec]
    if end:  # the last record's end position P(N)
        rec = np.append(rec, n_ticks.size - 1)
        j = np.append(j, n_ticks[-1])
    j = j[:, None]
    # p0 has 36 bits; shifted to ACC_FRAC it would need 66: split it first
    p0r = np.asarray(p0, dtype=np.int64)[rec]
    hi = p0r >> P0.frac
    lo = (p0r & ((1 << P0.frac) - 1)) << (ACC_FRAC - P0.frac)
    delta = (j * (np.asarray(d1, dtype=np.int64)[rec] << (ACC_FRAC - D1.frac))
             + (j * (j - 1) // 2) * (np.asarray(d2, dtype=np.int64)[rec] << (ACC_FRAC - D2.frac))
             + (j * (j - 1) * (j - 2) // 6) * np.asarray(d3, dtype=np.int64)[rec])
    s = lo + delta
    pos = hi + (s >> ACC_FRAC)
    if fraction:
        return pos, s & ((1 << ACC_FRAC) - 1)
    return pos
