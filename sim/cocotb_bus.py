"""`RegisterBus` over the RTL: cocotbext-axi's ``AxiLiteMaster`` against the core's AXI4-Lite slave.

Only imported inside a running cocotb simulation. The host code that drives it is the same code
that drives the golden model (:mod:`sim.model`) or, on hardware, a memory-mapped window.
"""

from __future__ import annotations

import logging
from typing import Any

from cocotb.triggers import Timer
from cocotbext.axi import AxiLiteBus, AxiLiteMaster
from cocotbext.axi.constants import AxiResp

from sw.bus import BusError

__all__ = ["CocotbAxiLiteBus"]


class CocotbAxiLiteBus:
    """A :class:`sw.bus.RegisterBus` backed by an ``AxiLiteMaster``.

    Parameters
    ----------
    dut : cocotb handle
        The simulated top; its AXI4-Lite slave ports carry the prefix ``prefix``.
    clock, reset :
        The handles cocotbext-axi needs (reset active high, as Amaranth's ``rst``).
    """

    def __init__(self, dut: Any, clock: Any, reset: Any, prefix: str = "s_axil") -> None:
        self.master = AxiLiteMaster(_sampled_bus(dut, prefix), clock, reset)
        # cocotbext-axi logs every transaction at INFO: thousands of lines per second of motion.
        for channel in (self.master.write_if, self.master.read_if):
            channel.log.setLevel(logging.WARNING)
        self.reads = 0
        self.writes = 0

    async def read(self, addr: int) -> int:
        resp = await self.master.read(addr, 4)
        self.reads += 1
        if resp.resp != AxiResp.OKAY:
            raise BusError("read", addr, int(resp.resp))
        return int.from_bytes(resp.data, "little")

    async def write(self, addr: int, value: int) -> None:
        if not 0 <= value < 1 << 32:
            raise ValueError(f"Register value must be an unsigned 32-bit integer, not {value!r}")
        resp = await self.master.write(addr, value.to_bytes(4, "little"))
        self.writes += 1
        if resp.resp != AxiResp.OKAY:
            raise BusError("write", addr, int(resp.resp))

    async def sleep(self, seconds: float) -> None:
        # Simulated time: one trigger for the whole wait, never a callback per clock.
        if seconds > 0:
            await Timer(round(seconds * 1e9), unit="ns")


def _sampled_bus(dut: Any, prefix: str) -> AxiLiteBus:
    """The slave's ports, its outputs replaced by their pre-edge copies where the design has them.

    cocotbext-axi samples ready / valid / data at ``RisingEdge(clock)``; see
    :func:`sim.runner.clocked_wrapper` for why, with a Verilog clock, the outputs must be read
    from the wrapper's ``sampled_*`` copies.
    """
    bus = AxiLiteBus.from_prefix(dut, prefix)
    channels = (bus.write.aw, bus.write.w, bus.write.b, bus.read.ar, bus.read.r)
    for channel in channels:
        for attr in list(channel._signals):
            if attr not in _SLAVE_OUTPUTS:
                continue
            copy = getattr(dut, f"sampled_{prefix}_{attr}", None)
            if copy is not None:
                setattr(channel, attr, copy)
                channel._signals[attr] = copy
    return bus


# what the slave drives; the master drives the rest
_SLAVE_OUTPUTS = frozenset({"awready", "wready", "bvalid", "bresp", "arready", "rvalid",
                            "rdata", "rresp"})
