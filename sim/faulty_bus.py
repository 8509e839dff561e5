"""``FaultyBus``: a :class:`sw.bus.RegisterBus` adapter that drops, delays or duplicates
transactions, seeded, for the link-fault tests (issue 5, item 12).

It sits between the host code and any backend (the RTL under cocotb, the golden model, a fake)
and models what an unreliable host ↔ fabric link does to single register transactions:

- **drop**: a write is lost silently (a posted write the host never hears about); a read gets
  no answer, which the host sees as :class:`LinkTimeout` (a :class:`sw.bus.BusError`, so host
  code handles it like any error response);
- **delay**: the transaction reaches the fabric ``delay`` seconds of host time later (the host
  is blocked meanwhile, as on a stalled interconnect);
- **duplicate**: the transaction reaches the fabric twice (a retried write whose first copy
  did arrive; a read returns the second answer).

Which transactions are eligible is chosen by address (``only`` / ``exclude``), and faults can be
switched on and off (``enabled``) so a test scripts clean and lossy phases. Every injected fault
is logged as ``(op, addr, kind)``.
"""

from __future__ import annotations

import random
from collections.abc import Collection, Mapping

from sw.bus import BusError, RegisterBus

__all__ = ["FAULT_KINDS", "FaultyBus", "LinkTimeout"]

FAULT_KINDS = ("drop", "delay", "duplicate")


class LinkTimeout(BusError):
    """A read whose request or answer the link lost: no data came back."""

    def __init__(self, op: str, addr: int) -> None:
        super().__init__(op, addr, -1)
        self.args = (f"{op} at 0x{addr:04x}: no answer (link timeout)",)


def _probability(name: str, p: float) -> float:
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
        raise ValueError(f"{name} must be a probability in 0..1, not {p!r}")
    return float(p)


class FaultyBus:
    """Seeded fault injection around another :class:`sw.bus.RegisterBus`.

    Parameters
    ----------
    inner : RegisterBus
        The real backend.
    seed : int
        Seed of the fault sequence (same seed, same transactions → same faults).
    p_drop, p_delay, p_duplicate : float
        Per eligible transaction, probability of each fault (checked in this order; their sum
        must not exceed 1).
    max_delay_s : float
        Delays are uniform in ``(0, max_delay_s]`` [s of host time].
    only, exclude : collection of int, optional
        Byte addresses eligible for faults (default all) / never faulted.
    script : mapping of int to str, optional
        Deterministic faults: the ``n``-th eligible transaction (0-based, counted while
        ``enabled``) gets ``script[n]`` (a kind) instead of a random draw.

    Attributes
    ----------
    enabled : bool
        Faults are injected only while true.
    log : list of (str, int, str)
        ``(op, addr, kind)`` of every injected fault.
    """

    def __init__(self, inner: RegisterBus, seed: int, *, p_drop: float = 0.0,
                 p_delay: float = 0.0, p_duplicate: float = 0.0, max_delay_s: float = 1e-4,
                 only: Collection[int] | None = None,
                 exclude: Collection[int] = (),
                 script: Mapping[int, str] | None = None) -> None:
        self.inner = inner
        self.p = {"drop": _probability("p_drop", p_drop),
                  "delay": _probability("p_delay", p_delay),
                  "duplicate": _probability("p_duplicate", p_duplicate)}
        if sum(self.p.values()) > 1.0:
            raise ValueError(f"fault probabilities must sum to at most 1, not "
                             f"{sum(self.p.values())!r}")
        if not isinstance(max_delay_s, (int, float)) or not max_delay_s > 0:
            raise ValueError(f"max_delay_s must be a positive number of seconds, "
                             f"not {max_delay_s!r}")
        self.max_delay_s = float(max_delay_s)
        self.only = None if only is None else frozenset(only)
        self.exclude = frozenset(exclude)
        self.script = dict(script or {})
        for n, kind in self.script.items():
            if kind not in FAULT_KINDS:
                raise ValueError(f"script[{n}] must be one of {', '.join(FAULT_KINDS)}, "
                                 f"not {kind!r}")
        self.eligible = 0
        self.rng = random.Random(seed)
        self.enabled = True
        self.log: list[tuple[str, int, str]] = []

    def counts(self) -> dict[str, int]:
        """Injected faults by kind."""
        return {k: sum(1 for _, _, kind in self.log if kind == k) for k in FAULT_KINDS}

    def _pick(self, op: str, addr: int) -> str | None:
        # Draw for every transaction (eligible or not, enabled or not) so the fault sequence
        # depends only on the seed and the transaction order.
        r = self.rng.random()
        if not self.enabled or addr in self.exclude or (self.only is not None
                                                        and addr not in self.only):
            return None
        n, self.eligible = self.eligible, self.eligible + 1
        if n in self.script:
            self.log.append((op, addr, self.script[n]))
            return self.script[n]
        for kind in FAULT_KINDS:
            if r < self.p[kind]:
                self.log.append((op, addr, kind))
                return kind
            r -= self.p[kind]
        return None

    async def read(self, addr: int) -> int:
        kind = self._pick("read", addr)
        if kind == "drop":
            raise LinkTimeout("read", addr)
        if kind == "delay":
            await self.inner.sleep(self.rng.uniform(0, self.max_delay_s) or self.max_delay_s)
        value = await self.inner.read(addr)
        if kind == "duplicate":
            value = await self.inner.read(addr)
        return value

    async def write(self, addr: int, value: int) -> None:
        kind = self._pick("write", addr)
        if kind == "drop":
            return
        if kind == "delay":
            await self.inner.sleep(self.rng.uniform(0, self.max_delay_s) or self.max_delay_s)
        await self.inner.write(addr, value)
        if kind == "duplicate":
            await self.inner.write(addr, value)

    async def sleep(self, seconds: float) -> None:
        await self.inner.sleep(seconds)
