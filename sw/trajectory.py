"""The piecewise-cubic trajectory: the one type every planner produces and the quantiser consumes.

A trajectory is a multi-axis piecewise polynomial of degree 3 in time, stored in the convention
of :class:`scipy.interpolate.PPoly` (coefficients highest power first, local variable
``t - breaks[i]``), so scipy evaluates and differentiates it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PPoly

__all__ = ["PiecewiseCubic"]


@dataclass(frozen=True)
class PiecewiseCubic:
    """A C0..C2 (or less) cubic trajectory in all axes at once.

    Attributes
    ----------
    breaks : ndarray, shape (n_pieces + 1,)
        Strictly increasing piece boundaries [s], ``breaks[0] == 0``.
    coeffs : ndarray, shape (4, n_pieces, n_axes)
        ``coeffs[k, i, a]`` multiplies ``(t - breaks[i]) ** (3 - k)`` for axis ``a``
        [unit / s^(3-k)].
    knot_times : ndarray, shape (n_waypoints,)
        Times [s] at which the trajectory passes the taught waypoints (a subset of ``breaks``).
    """

    breaks: np.ndarray
    coeffs: np.ndarray
    knot_times: np.ndarray
    _pp: PPoly = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        breaks = np.asarray(self.breaks, dtype=float)
        coeffs = np.asarray(self.coeffs, dtype=float)
        if coeffs.ndim != 3 or coeffs.shape[0] != 4 or coeffs.shape[1] != breaks.size - 1:
            raise ValueError(
                f"coeffs must have shape (4, {breaks.size - 1}, n_axes), not {coeffs.shape!r}"
            )
        if np.any(np.diff(breaks) <= 0):
            raise ValueError("breaks must be strictly increasing")
        object.__setattr__(self, "breaks", breaks)
        object.__setattr__(self, "coeffs", coeffs)
        object.__setattr__(self, "knot_times", np.asarray(self.knot_times, dtype=float))
        object.__setattr__(self, "_pp", PPoly(coeffs, breaks, extrapolate=False))

    @property
    def n_axes(self) -> int:
        return self.coeffs.shape[2]

    @property
    def n_pieces(self) -> int:
        return self.coeffs.shape[1]

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return float(self.breaks[-1] - self.breaks[0])

    @property
    def widths(self) -> np.ndarray:
        """Piece durations [s], shape (n_pieces,)."""
        return np.diff(self.breaks)

    def evaluate(self, t: np.ndarray | float, derivative: int = 0) -> np.ndarray:
        """Position (0), velocity (1), acceleration (2) or jerk (3) at times ``t`` [s].

        Returns an array of shape ``t.shape + (n_axes,)``. Times outside the trajectory give NaN;
        times within 1e-9 of its span (rounding of ``n / tick_hz`` and the like) count as its
        ends.
        """
        t = np.asarray(t, dtype=float)
        tol = 1e-9 * max(1.0, abs(self.breaks[-1]))
        t = np.where((t > self.breaks[-1]) & (t <= self.breaks[-1] + tol), self.breaks[-1], t)
        t = np.where((t < self.breaks[0]) & (t >= self.breaks[0] - tol), self.breaks[0], t)
        return self._pp(t, nu=derivative)

    def scaled(self, c: float) -> PiecewiseCubic:
        """The same path run ``c`` times slower: v ∝ 1/c, a ∝ 1/c², j ∝ 1/c³."""
        if not c > 0:
            raise ValueError(f"Time scale must be positive, not {c!r}")
        powers = c ** -np.arange(3, -1, -1, dtype=float)  # (t/c)^3 .. (t/c)^0
        coeffs = self.coeffs * powers[:, None, None]
        return PiecewiseCubic(self.breaks * c, coeffs, self.knot_times * c)

    def piece_slice(self, start: int, stop: int) -> PiecewiseCubic:
        """Pieces ``start:stop`` as a trajectory of their own, time shifted to start at 0."""
        b = self.breaks[start : stop + 1]
        kt = self.knot_times[(self.knot_times >= b[0]) & (self.knot_times <= b[-1])]
        return PiecewiseCubic(b - b[0], self.coeffs[:, start:stop], kt - b[0])
