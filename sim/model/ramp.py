"""Bit-exact model of :mod:`hdl.ramp`: one ramp tick on Python integers.

All values in the interpolator's internal scale (ACC_FRAC fraction bits per tick).
"""

from __future__ import annotations

__all__ = ["RAMP_LATENCY", "SEQ_RAMP_LATENCY", "ramp_tick"]

#: Cycles from a ramp's operands to its result in the gateware (``hdl.ramp.RAMP_LATENCY``).
RAMP_LATENCY = 6
#: The same for the area-first build's sequential ramp (``hdl.ramp_seq.SEQ_RAMP_LATENCY``),
#: which also takes one axis per that many cycles.
SEQ_RAMP_LATENCY = 16


def ramp_tick(
    vel: int, target: int, accel: int, jerk: int, a: int, brake: int
) -> tuple[int, int, int]:
    """Return ``(vel_next, a_next, brake_next)`` exactly as the gateware computes them.

    Parameters
    ----------
    vel, target : int
        Current and target velocity [steps/tick · 2**ACC_FRAC].
    accel, jerk : int
        Limits (magnitudes), 0 = no limit / trapezoid.
    a, brake : int
        S-curve state (signed acceleration, pending ramp-down velocity change).
    """
    dv = target - vel
    neg = dv < 0
    r = -dv if neg else dv
    if jerk == 0:
        if accel == 0 or r <= accel:
            return target, a, brake
        return (vel - accel if neg else vel + accel), a, brake
    ms = -a if neg else a
    j = jerk
    if r == 0:
        m_new, b_new = 0, 0
    elif ms < 0:
        m_new, b_new = min(ms + j, 0), 0
    elif ms + j <= accel and r >= (ms + j) + brake + ms:
        m_new, b_new = ms + j, brake + ms
    elif r >= ms + brake:
        m_new, b_new = ms, brake
    else:
        m_new = ms - j if ms >= j else 0
        b_new = brake - m_new if brake > m_new else 0
    applied = (r if r < j else j) if m_new == 0 else m_new
    if r == 0 or (applied >= 0 and applied >= r):
        return target, 0, 0
    return (vel - applied if neg else vel + applied), (-m_new if neg else m_new), b_new
