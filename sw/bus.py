"""The host's only view of the fabric: 32-bit register reads and writes, and a timer.

Three backends implement it (see the README): the bit-exact golden model (``sim.model``), the RTL
under cocotb through cocotbext-axi's ``AxiLiteMaster`` (``sim.cocotb_bus``), and on real hardware
a memory-mapped window. Host code that needs to know which one it runs on is a bug.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

__all__ = ["BusError", "RegisterBus"]


class BusError(Exception):
    """The fabric answered a transaction with an error response (AXI SLVERR / DECERR)."""

    def __init__(self, op: str, addr: int, resp: int) -> None:
        super().__init__(f"{op} at 0x{addr:04x} answered with error response {resp}")
        self.op = op
        self.addr = addr
        self.resp = resp


@runtime_checkable
class RegisterBus(Protocol):
    """Asynchronous access to the motion core's register map.

    ``addr`` is a byte address, word aligned; values are unsigned 32-bit. A transaction the fabric
    answers with an error raises :class:`BusError`. ``sleep`` waits host time [s]: wall time on
    hardware, simulated time on a simulated fabric (the host never needs to wake every clock).
    """

    async def read(self, addr: int) -> int: ...

    async def write(self, addr: int, value: int) -> None: ...

    async def sleep(self, seconds: float) -> None: ...
