"""``ModelBus``: :class:`sw.bus.RegisterBus` over the full-core golden model.

The host driver runs unchanged against :class:`sim.model.core.CoreModel`: every transaction
takes the clock cycles the same transaction takes through :class:`sim.cocotb_bus.CocotbAxiLiteBus`
(cocotbext-axi's ``AxiLiteMaster``) on the RTL, so polling loops, FIFO refills and watchdog
kicks land on the same cycles as in co-simulation; ``sleep`` advances model time.

Timing of one ``AxiLiteMaster`` transaction (measured under Icarus by
``cocotb_tests/core_model_tb.py::bus_timing``), with host time ``t`` [ns] counted from the
rising edge that ends cycle 0 (cycle ``c`` spans ``[(c - 1) P, c P)``, ``P`` the period):

- the master drives the request after the next rising edge it sees: right after an edge (a
  transaction just returned) that is the following edge, so the handshake is in cycle
  ``t / P + 2``; at an edge reached by a timer (``sleep``) it is that very edge, handshake in
  cycle ``t / P + 1``; mid-cycle, handshake in ``floor(t / P) + 2``;
- the slave registers the beat (``hdl/axi_lite.py``): the CSR strobe is one cycle after the
  handshake;
- B / R arrive one cycle after the strobe and the call returns on the next edge: two cycles
  after the strobe cycle began, i.e. at ``t = (strobe + 1) P``.

So back-to-back transactions are 4 cycles apart, a transaction after a ``sleep`` starts 1 cycle
sooner. Imports neither amaranth nor cocotb.
"""

from __future__ import annotations

from sw.bus import BusError

from .core import PINS, CoreModel
from .regbank import SLVERR

__all__ = ["ModelBus"]

_BEAT_REGISTER = 1  # cycles from the AXI handshake to the CSR strobe in the slave


class ModelBus:
    """A :class:`sw.bus.RegisterBus` on a :class:`CoreModel`.

    Parameters
    ----------
    core : CoreModel
        The model; it must not have been driven past cycle 1 by anyone else.

    Attributes
    ----------
    core : CoreModel
    reads, writes : int
        Transactions done.
    log : list of (str, int, int, int, bool) or None
        With ``log=True``: every transaction as ``(op, strobe cycle, addr, value, ok)``.
    """

    def __init__(self, core: CoreModel, log: bool = False) -> None:
        if not isinstance(core, CoreModel):
            raise TypeError(f"Core must be a CoreModel, not {core!r}")
        self.core = core
        self.period_ns = round(1e9 / core.clk_hz)
        self.t_ns = 0  # host time since the edge ending cycle 0
        self._after_edge = True  # the host woke on a clock edge (a transaction returned)
        self.reads = 0
        self.writes = 0
        self.log: list[tuple[str, int, int, int, bool]] | None = [] if log else None
        self._pins: list[tuple[int, str, int]] = []  # future pin changes, applied in order

    @property
    def cycle(self) -> int:
        """The cycle the host is in now."""
        return self.t_ns // self.period_ns + 1

    @property
    def time_s(self) -> float:
        """Host time since reset [s]."""
        return self.t_ns * 1e-9

    def _strobe_cycle(self) -> int:
        q, r = divmod(self.t_ns, self.period_ns)
        if r == 0 and not self._after_edge:
            return q + 1 + _BEAT_REGISTER
        return q + 2 + _BEAT_REGISTER

    def _apply_pins(self, upto: int) -> None:
        """Hand every scheduled pin change at a cycle <= ``upto`` to the model."""
        while self._pins and self._pins[0][0] <= upto:
            c, name, value = self._pins.pop(0)
            self.core.set_pin(c, name, value)

    def _finish(self, strobe: int) -> None:
        self.t_ns = (strobe + 1) * self.period_ns
        self._after_edge = True

    async def read(self, addr: int) -> int:
        if not isinstance(addr, int) or not 0 <= addr < 1 << 32:
            raise ValueError(f"Address must be an unsigned 32-bit integer, not {addr!r}")
        c = self._strobe_cycle()
        self._apply_pins(c)
        data, ok = self.core.read(c, addr)
        self._finish(c)
        self.reads += 1
        if self.log is not None:
            self.log.append(("read", c, addr, data, ok))
        if not ok:
            raise BusError("read", addr, SLVERR)
        return data

    async def write(self, addr: int, value: int) -> None:
        if not 0 <= value < 1 << 32:
            raise ValueError(f"Register value must be an unsigned 32-bit integer, not {value!r}")
        if not isinstance(addr, int) or not 0 <= addr < 1 << 32:
            raise ValueError(f"Address must be an unsigned 32-bit integer, not {addr!r}")
        c = self._strobe_cycle()
        self._apply_pins(c)
        ok = self.core.write(c, addr, value)
        self._finish(c)
        self.writes += 1
        if self.log is not None:
            self.log.append(("write", c, addr, value, ok))
        if not ok:
            raise BusError("write", addr, SLVERR)

    async def sleep(self, seconds: float) -> None:
        """Advance host time by ``seconds`` (rounded to whole ns, as the cocotb bus does)."""
        ns = round(seconds * 1e9)
        if ns > 0:
            self.t_ns += ns
            self._after_edge = False

    def run_to_now(self) -> None:
        """Let the model process every cycle before the host's current one."""
        self._apply_pins(self.cycle)
        self.core.run_until(self.cycle)

    def set_pin(self, name: str, value: int, at_s: float | None = None) -> int:
        """Drive pin ``name`` (one of :data:`sim.model.core.PINS`) from host time ``at_s``
        (default: now; never in the past); returns the cycle of the change.

        The change reaches the model before the next transaction at or after its cycle (or at
        :meth:`run_to_now`), so the host may schedule a pin ahead and keep working."""
        if name not in PINS:
            raise ValueError(f"Pin must be one of {', '.join(PINS)}, not {name!r}")
        c = self.cycle if at_s is None else round(at_s * 1e9) // self.period_ns + 1
        if c < self.cycle:
            raise ValueError(f"Pin change time must not be before now ({self.time_s!r} s), "
                             f"not {at_s!r}")
        self._pins.append((c, name, value))
        self._pins.sort(key=lambda p: p[0])  # stable: same-cycle changes keep their order
        return c
