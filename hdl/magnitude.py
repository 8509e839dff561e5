"""``|x| > limit * 2**shift`` for a signed ``x`` and an unsigned ``limit`` in one carry chain.

The datapath checks every velocity increment against its axis' ``VMAX`` (records, forward
differences, jog targets). Written as ``(x > L) | (x < -L)`` that is a negation and two
comparisons, three carry chains per check and axis; this form needs one, ``shift`` bits
narrower, and no negation:

- ``u = x ^ sign(x)`` is ``x`` for ``x >= 0`` and ``-x - 1`` for ``x < 0``, so
  ``|x| = u + s`` with ``s`` the sign bit;
- ``u + s > L * 2**k`` with ``u = hi * 2**k + lo`` holds exactly when
  ``hi + c > L`` with ``c = s | (lo != 0)``: both sides are multiples of ``2**k`` apart
  from ``lo + s`` (``0 <= lo + s <= 2**k``), which only decides whether ``hi`` reaches
  ``L`` or must pass it;
- ``hi + c > L`` is the borrow of ``(2L + 1 - c) - (2hi + 1)``, one subtraction.
"""

from __future__ import annotations

from amaranth import Cat, Const, Module, Signal, Value

__all__ = ["beyond"]


def beyond(m: Module, x: Value, limit: Value, shift: int = 0, name: str = "beyond") -> Signal:
    """A signal that is 1 exactly when ``abs(x) > limit << shift`` (combinational).

    Parameters
    ----------
    m : Module
        Module to add the logic to.
    x : Value
        Signed value (any width).
    limit : Value
        Unsigned limit (any width).
    shift : int
        ``limit`` is scaled by ``2**shift`` (``x`` has ``shift`` more fraction bits).
    """
    if not isinstance(shift, int) or shift < 0 or shift >= len(x):
        raise ValueError(f"Shift must be an integer in 0..{len(x) - 1}, not {shift!r}")
    sign = x[-1]
    u = Signal(len(x) - 1, name=f"{name}_u")  # |x| - sign(x), never negative
    m.d.comb += u.eq(x[:-1] ^ sign.replicate(len(x) - 1))
    hi = u[shift:]
    carry = Signal(name=f"{name}_c")
    if shift:
        m.d.comb += carry.eq(sign | (u[:shift] != 0))
    else:
        m.d.comb += carry.eq(sign)
    width = max(len(hi), len(limit)) + 2
    a = Signal(width, name=f"{name}_a")
    b = Signal(width, name=f"{name}_b")
    m.d.comb += [a.eq(Cat(~carry, limit)), b.eq(Cat(Const(1, 1), hi))]
    out = Signal(name=name)
    diff = Signal(width + 1, name=f"{name}_d")
    m.d.comb += [diff.eq(a - b), out.eq(diff[-1])]
    return out
