"""One-hot selection, the multiplexer the datapath and the sequential ramp build their
operand and address choices from."""

from __future__ import annotations

from amaranth import Mux, Value

__all__ = ["and_or"]


def and_or(terms: list[tuple[Value, Value]]) -> Value:
    """The OR of ``value if enable else 0`` over ``terms`` (one-hot enables: a multiplexer
    whose select lines already carry the per-input conditions; none enabled: 0)."""
    out = 0
    for en, value in terms:
        out = out | Mux(en, value, 0)
    return out
