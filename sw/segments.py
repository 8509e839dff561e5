"""Host-side quantiser: a float :class:`~sw.trajectory.PiecewiseCubic` → fixed-point segment
records → the 32-bit words the gateware FIFO consumes, and back.

Sampling
--------
Positions are ``p(t) * steps_per_unit`` sampled at tick instants ``t = n / tick_hz`` for
``n = 0..N_total`` with ``N_total = round(duration * tick_hz)`` (Python's ``round``: half to
even). Tick ``n`` belongs to the piece with ``breaks[i] <= t_n < breaks[i+1]`` (a tick within
1e-6 tick of a break counts as on it). A piece's record starts at its first tick and ends where
the next piece's first tick is; pieces longer than ``N_MAX`` ticks are split. Each record is
the piece's cubic re-expanded exactly (Taylor re-centring) around the record's start tick, so it
reproduces the float trajectory at its own ticks, and it starts from its own sampled ``p0``.
A piece containing no tick produces no record.

Word layout (one record, ``record_words(axes)`` words, written in this order)
-----------------------------------------------------------------------------
- when ``4 * axes < HEADER_BITS`` only: word 0 = header.
- per axis ``a`` four words: ``p0[31:0]``, ``d1``, ``d2``, and
  ``d3[23:0] << 8 | p0[35:32] << 4 | nibble`` where ``nibble`` is header bits
  ``4a+3..4a`` (0 when a header word exists).
- header: ``N - 1`` in bits 0..9, ``last`` in bit 10 (the program ends after this record).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sw.formats import ACC_FRAC, D1, D2, D3, HEADER_BITS, N_MAX, N_MAX_LOG2, P0, record_words
from sw.trajectory import PiecewiseCubic

__all__ = [
    "SegmentRecord",
    "pack",
    "quantise",
    "record_positions",
    "records_positions",
    "unpack",
]

_SH_P0 = ACC_FRAC - P0.frac
_SH_D1 = ACC_FRAC - D1.frac
_SH_D2 = ACC_FRAC - D2.frac


@dataclass(frozen=True)
class SegmentRecord:
    """One segment for all axes (raw fixed-point integers, see :mod:`sw.formats`).

    Attributes
    ----------
    n_ticks : int
        Ticks the record lasts, ``1..N_MAX``.
    last : bool
        The program ends after this record (running out of records then is not an underrun).
    p0, d1, d2, d3 : tuple of int, one per axis
        Start position (with the +1/2 step bias) and forward differences, raw.
    """

    n_ticks: int
    last: bool
    p0: tuple[int, ...]
    d1: tuple[int, ...]
    d2: tuple[int, ...]
    d3: tuple[int, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.n_ticks, int) or not 1 <= self.n_ticks <= N_MAX:
            raise ValueError(
                f"Record tick count must be an integer in 1..{N_MAX}, not {self.n_ticks!r}"
            )
        n = len(self.p0)
        if not (len(self.d1) == len(self.d2) == len(self.d3) == n) or n == 0:
            raise ValueError("p0, d1, d2, d3 must have one entry per axis (same length, >= 1)")
        for fmt, vals in ((P0, self.p0), (D1, self.d1), (D2, self.d2), (D3, self.d3)):
            for v in vals:
                fmt.check_int(v)

    @property
    def axes(self) -> int:
        return len(self.p0)

    @property
    def header(self) -> int:
        return (self.n_ticks - 1) | (int(self.last) << N_MAX_LOG2)


def _check_d_ranges(rec: SegmentRecord, index: int) -> None:
    """|d1(j)| and |d2(j)| must stay inside their formats at every tick of the record, or the
    gateware's accumulators would leave the range the record format promises."""
    j = np.arange(rec.n_ticks, dtype=object)
    for a in range(rec.axes):
        d1 = (rec.d1[a] << _SH_D1) + j * (rec.d2[a] << _SH_D2) + j * (j - 1) // 2 * rec.d3[a]
        d2 = (rec.d2[a] << _SH_D2) + j * rec.d3[a]
        for fmt, vals, sh in ((D1, d1, _SH_D1), (D2, d2, _SH_D2)):
            lo, hi = min(vals), max(vals)
            if lo < fmt.min_int << sh or hi > fmt.max_int << sh:
                bad = hi if hi > fmt.max_int << sh else lo
                raise ValueError(
                    f"Record {index} axis {a}: {fmt.name} reaches {bad / 2**ACC_FRAC:g} "
                    f"{fmt.unit}, outside {fmt.min_int * fmt.lsb:g}..{fmt.max_int * fmt.lsb:g}"
                )


def quantise(
    traj: PiecewiseCubic,
    steps_per_unit: Sequence[float] | np.ndarray,
    tick_hz: float,
    *,
    n_max: int = N_MAX,
) -> list[SegmentRecord]:
    """Float trajectory [unit] → segment records [steps, ticks].

    Parameters
    ----------
    traj : PiecewiseCubic
        Positions in axis units, ``n_axes`` axes.
    steps_per_unit : array_like, shape (n_axes,)
        Motor steps per axis unit (sign allowed: it flips the direction).
    tick_hz : float
        Interpolator tick rate [Hz] = clock_hz / 2**tick_log2.
    n_max : int
        Longest record [ticks], ``1..N_MAX`` (smaller values only for tests).
    """
    spu = np.asarray(steps_per_unit, dtype=float)
    if spu.shape != (traj.n_axes,) or not np.all(np.isfinite(spu)) or np.any(spu == 0):
        raise ValueError(
            f"steps_per_unit must be {traj.n_axes} finite non-zero numbers, not {steps_per_unit!r}"
        )
    if not (isinstance(tick_hz, int | float) and math.isfinite(tick_hz) and tick_hz > 0):
        raise ValueError(f"Tick rate must be a positive number of Hz, not {tick_hz!r}")
    if not isinstance(n_max, int) or not 1 <= n_max <= N_MAX:
        raise ValueError(f"n_max must be an integer in 1..{N_MAX}, not {n_max!r}")
    n_total = round(traj.duration * tick_hz)
    if n_total < 1:
        raise ValueError(
            f"Trajectory of {traj.duration!r} s is shorter than one tick at {tick_hz} Hz"
        )
    h = 1.0 / tick_hz
    # first tick of every piece (the last "piece start" is the end tick)
    first = [math.ceil(b * tick_hz - 1e-6) for b in traj.breaks[:-1]] + [n_total]
    first = [min(max(f, 0), n_total) for f in first]
    first[0] = 0
    records: list[SegmentRecord] = []
    for i in range(traj.n_pieces):
        n_a, n_end = first[i], first[i + 1]
        c = traj.coeffs[:, i, :]  # (4, axes), highest power first
        while n_a < n_end:
            n = min(n_max, n_end - n_a)
            u = n_a * h - traj.breaks[i]
            p = ((c[0] * u + c[1]) * u + c[2]) * u + c[3]
            dp = (3 * c[0] * u + 2 * c[1]) * u + c[2]
            ddp = 6 * c[0] * u + 2 * c[1]
            a_ = spu * p
            b_ = spu * dp * h
            c_ = spu * ddp * h * h / 2
            d_ = spu * c[0] * h**3
            rec = SegmentRecord(
                n_ticks=n,
                last=False,
                p0=tuple(P0.to_int(float(x) + 0.5) for x in a_),
                d1=tuple(D1.to_int(float(x)) for x in b_ + c_ + d_),
                d2=tuple(D2.to_int(float(x)) for x in 2 * c_ + 6 * d_),
                d3=tuple(D3.to_int(float(x)) for x in 6 * d_),
            )
            _check_d_ranges(rec, len(records))
            records.append(rec)
            n_a += n
    last = records[-1]
    records[-1] = SegmentRecord(last.n_ticks, True, last.p0, last.d1, last.d2, last.d3)
    return records


def pack(records: Sequence[SegmentRecord]) -> list[int]:
    """Records → 32-bit words in FIFO write order (layout in the module docstring)."""
    words: list[int] = []
    for rec in records:
        hdr = rec.header
        extra = record_words(rec.axes) > 4 * rec.axes
        if extra:
            words.append(hdr)
        for a in range(rec.axes):
            p0 = P0.to_bits(rec.p0[a])
            nib = 0 if extra else (hdr >> (4 * a)) & 0xF
            words += [
                p0 & 0xFFFF_FFFF,
                D1.to_bits(rec.d1[a]),
                D2.to_bits(rec.d2[a]),
                (D3.to_bits(rec.d3[a]) << 8) | ((p0 >> 32) << 4) | nib,
            ]
    return words


def unpack(words: Sequence[int], axes: int) -> list[SegmentRecord]:
    """32-bit words → records; the inverse of :func:`pack`."""
    w = record_words(axes)
    if len(words) % w:
        raise ValueError(f"Word count must be a multiple of {w} for {axes} axes, not {len(words)}")
    extra = w > 4 * axes
    out = []
    for r in range(0, len(words), w):
        rw = [int(x) & 0xFFFF_FFFF for x in words[r : r + w]]
        base = 1 if extra else 0
        hdr = rw[0] if extra else 0
        p0, d1, d2, d3 = [], [], [], []
        for a in range(axes):
            w0, w1, w2, w3 = rw[base + 4 * a : base + 4 * a + 4]
            if not extra:
                hdr |= (w3 & 0xF) << (4 * a)
            p0.append(P0.from_bits(w0 | ((w3 >> 4) & 0xF) << 32))
            d1.append(D1.from_bits(w1))
            d2.append(D2.from_bits(w2))
            d3.append(D3.from_bits(w3 >> 8))
        hdr &= (1 << HEADER_BITS) - 1
        out.append(SegmentRecord((hdr & (N_MAX - 1)) + 1, bool(hdr >> N_MAX_LOG2), tuple(p0),
                                 tuple(d1), tuple(d2), tuple(d3)))
    return out


def record_positions(rec: SegmentRecord, end: bool = False) -> np.ndarray:
    """Exact commanded integer positions [steps] at the record's ticks ``0..N-1`` (``0..N``
    with ``end``), shape (ticks, axes), int64.

    ``P(j) = p0 + j d1 + C(j,2) d2 + C(j,3) d3`` in ``ACC_FRAC`` units; the commanded position
    is ``floor(P / 2**ACC_FRAC)``. ``P - p0`` stays below 2**58, so int64 is exact.
    """
    j = np.arange(rec.n_ticks + (1 if end else 0), dtype=np.int64)[:, None]
    d1 = np.array(rec.d1, dtype=np.int64) << _SH_D1
    d2 = np.array(rec.d2, dtype=np.int64) << _SH_D2
    d3 = np.array(rec.d3, dtype=np.int64)
    delta = j * d1 + (j * (j - 1) // 2) * d2 + (j * (j - 1) * (j - 2) // 6) * d3
    p0 = [v << _SH_P0 for v in rec.p0]
    hi = np.array([v >> ACC_FRAC for v in p0], dtype=np.int64)
    lo = np.array([v & ((1 << ACC_FRAC) - 1) for v in p0], dtype=np.int64)
    return hi + ((lo + delta) >> ACC_FRAC)


def records_positions(records: Sequence[SegmentRecord]) -> np.ndarray:
    """Commanded integer positions at every tick of a program, shape (N_total + 1, axes):
    each record's ticks, plus the end position of the last record."""
    parts = [record_positions(r) for r in records[:-1]]
    parts.append(record_positions(records[-1], end=True))
    return np.concatenate(parts, axis=0)
