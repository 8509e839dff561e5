"""Every fixed-point quantity of the motion datapath, defined once.

The gateware sizes its signals from these formats, the host quantiser (:mod:`sw.segments`)
converts to them and the golden model (``sim.model.datapath``) computes with them. A value
``x`` in a format with ``frac`` fraction bits is stored as the integer ``round(x * 2**frac)``
(rounding rule: round half away from zero, see :meth:`FixedFormat.to_int`).

Time base
---------
All motion quantities are per *tick*: the interpolator advances once every ``2**tick_log2``
clock cycles. Positions are in motor steps.

Record formats and why their fraction bits suffice
--------------------------------------------------
A segment record carries per axis ``p0`` (start position), and the forward differences
``d1`` [steps/tick], ``d2`` [steps/tick²], ``d3`` [steps/tick³] of the cubic in the tick index.
The gateware accumulates all of them with :data:`ACC_FRAC` = 34 fraction bits (``p += d1``,
``d1 += d2``, ``d2 += d3`` once per tick), so the only error against the exact cubic is the
rounding of the four transmitted values (each at most half an LSB of its own format)::

    |e(n)| <= 2**-(Fp+1) + n 2**-(F1+1) + C(n,2) 2**-(F2+1) + C(n,3) 2**-(F3+1)

With ``Fp, F1, F2, F3 = 4, 22, 28, 34`` and the longest record ``N_max = 1024`` ticks:
0.03125 + 1.2e-4 + 9.8e-4 + 5.19e-3 = **0.0375 steps** (:func:`error_bound_steps`), well below
half a step. ``tests/test_formats.py`` checks the bound against a float evaluation.

The position carries a mid-step bias: the quantiser stores ``p + 1/2`` so that the integer part
the DDS emits is ``round(p)`` and a stationary integer waypoint sits half a step away from both
step thresholds (no flicker from a 2**-34 rounding error).

Velocity resolution: one LSB of ``d1`` is ``2**-22`` steps/tick, i.e. at 50 MHz and
``tick_log2 = 10`` (48 828 ticks/s) 0.0116 Hz (:func:`velocity_resolution_hz`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ACCEL",
    "ACC_FRAC",
    "D1",
    "D2",
    "D2_ACC",
    "D3",
    "HEADER_BITS",
    "JERK",
    "N_MAX",
    "N_MAX_LOG2",
    "P0",
    "POSITION",
    "STEP_TIMING",
    "VELOCITY",
    "VEL_ACC",
    "VMAX",
    "FixedFormat",
    "check_sequential_ramp_tick",
    "error_bound_steps",
    "min_tick_log2",
    "record_words",
    "velocity_resolution_hz",
]


@dataclass(frozen=True)
class FixedFormat:
    """One fixed-point quantity.

    Attributes
    ----------
    name : str
        Field name used in error messages.
    width : int
        Total bits, sign included.
    frac : int
        Fraction bits: the stored integer is ``value * 2**frac``.
    signed : bool
        Two's complement when true.
    unit : str
        Physical unit of the real value.
    """

    name: str
    width: int
    frac: int
    signed: bool
    unit: str

    @property
    def min_int(self) -> int:
        return -(1 << (self.width - 1)) if self.signed else 0

    @property
    def max_int(self) -> int:
        return (1 << (self.width - 1)) - 1 if self.signed else (1 << self.width) - 1

    @property
    def lsb(self) -> float:
        """Value of one LSB [unit]."""
        return 2.0**-self.frac

    def check_int(self, v: int) -> int:
        """Return ``v`` if it is a representable raw integer, else raise ``ValueError``."""
        if isinstance(v, bool) or not isinstance(v, int | np.integer):
            raise ValueError(f"{self.name} must be an integer, not {v!r}")
        v = int(v)
        if not self.min_int <= v <= self.max_int:
            raise ValueError(
                f"{self.name} must be an integer in {self.min_int}..{self.max_int} "
                f"({self.min_int * self.lsb:g}..{self.max_int * self.lsb:g} {self.unit}), not {v!r}"
            )
        return v

    def to_int(self, x: float) -> int:
        """Quantise a real value [unit]: round half away from zero, then range-check."""
        if not math.isfinite(x):
            raise ValueError(f"{self.name} must be finite, not {x!r}")
        scaled = abs(x) * 2.0**self.frac
        q = math.floor(scaled + 0.5)
        return self.check_int(-q if x < 0 else q)

    def to_float(self, v: int) -> float:
        """The real value [unit] of a raw integer."""
        return self.check_int(v) * self.lsb

    def to_bits(self, v: int) -> int:
        """Raw integer → ``width``-bit two's complement field."""
        return self.check_int(v) & ((1 << self.width) - 1)

    def from_bits(self, b: int) -> int:
        """``width``-bit field → raw integer (sign extended when signed)."""
        b &= (1 << self.width) - 1
        if self.signed and b >> (self.width - 1):
            b -= 1 << self.width
        return b


#: Fraction bits of the interpolator's internal accumulators (p, d1, d2 all align to it).
ACC_FRAC = 34
#: Longest record: ``N_MAX = 2**N_MAX_LOG2`` ticks; the header stores ``N - 1``.
N_MAX_LOG2 = 10
N_MAX = 1 << N_MAX_LOG2
#: Header bits: ``N - 1`` in bits ``0..N_MAX_LOG2-1``, ``last`` in bit ``N_MAX_LOG2``.
HEADER_BITS = N_MAX_LOG2 + 1

P0 = FixedFormat("p0", 36, 4, True, "steps")
D1 = FixedFormat("d1", 32, 22, True, "steps/tick")
D2 = FixedFormat("d2", 32, 28, True, "steps/tick^2")
D3 = FixedFormat("d3", 24, 34, True, "steps/tick^3")
#: The interpolator's internal velocity register (the DDS increment per clock, with
#: ``tick_log2`` implied extra fraction bits): d1 scale shifted to ACC_FRAC, 2 bits headroom.
VEL_ACC = FixedFormat("velocity (internal)", 46, ACC_FRAC, True, "steps/tick")
#: Internal d2 accumulator: d2 shifted to ACC_FRAC plus 2 bits headroom.
D2_ACC = FixedFormat("d2 (internal)", 40, ACC_FRAC, True, "steps/tick^2")
#: Position counters and the integer part of the DDS accumulator (wrap around).
POSITION = FixedFormat("position", 32, 0, True, "steps")
#: Jog target velocity uses the d1 scale.
VELOCITY = FixedFormat("velocity", 32, 22, True, "steps/tick")
#: Per-axis maximum |increment| accepted (records and jog targets).
VMAX = FixedFormat("vmax", 32, 22, False, "steps/tick")
#: Jog acceleration and stop deceleration (magnitudes).
ACCEL = FixedFormat("accel", 32, 28, False, "steps/tick^2")
#: Jog jerk limit (magnitude); 0 selects the trapezoid.
JERK = FixedFormat("jerk", 32, 34, False, "steps/tick^3")
#: Step length, step space, direction setup and hold [clock cycles], 1..65535.
STEP_TIMING = FixedFormat("step timing", 16, 0, False, "cycles")


def record_words(axes: int) -> int:
    """32-bit words per record: 4 per axis, plus a header word when the header does not fit
    in the axes' spare nibbles (4 spare bits per axis)."""
    if not isinstance(axes, int) or not 1 <= axes <= 16:
        raise ValueError(f"Axis count must be an integer in 1..16, not {axes!r}")
    return 4 * axes + (1 if 4 * axes < HEADER_BITS else 0)


def min_tick_log2(axes: int) -> int:
    """Smallest ``tick_log2`` for which the prefetch of the next record (one word a cycle plus
    3 cycles of memory latency and handover) always completes within one tick."""
    return max(1, math.ceil(math.log2(record_words(axes) + 3)))


def check_sequential_ramp_tick(axes: int, tick_log2: int, ramp_cycles: int) -> None:
    """Raise ``ValueError`` unless a tick holds the area-first build's sequential ramp:
    ``ramp_cycles`` per axis, every axis within one tick (``2**tick_log2 > axes *
    ramp_cycles``). The gateware and the golden model each pass their own latency."""
    if (1 << tick_log2) <= axes * ramp_cycles:
        raise ValueError(
            f"tick_log2 must be at least {(axes * ramp_cycles).bit_length()} for {axes} axes "
            f"on the area-first build (2**tick_log2 > {axes} * {ramp_cycles} ramp cycles), "
            f"not {tick_log2!r}")


def error_bound_steps(n_ticks: int = N_MAX) -> float:
    """Worst-case |fixed − exact| position over a record of ``n_ticks`` [steps]."""
    n = n_ticks
    return (
        2.0 ** -(P0.frac + 1)
        + n * 2.0 ** -(D1.frac + 1)
        + math.comb(n, 2) * 2.0 ** -(D2.frac + 1)
        + math.comb(n, 3) * 2.0 ** -(D3.frac + 1)
    )


def velocity_resolution_hz(clock_hz: float, tick_log2: int) -> float:
    """Step-rate resolution [Hz]: one LSB of d1 per tick."""
    return D1.lsb * clock_hz / 2**tick_log2
