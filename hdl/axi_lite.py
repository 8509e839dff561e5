"""AXI4-Lite slave (32-bit data) bridging to the CSR bus of ``hdl.csr``."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from hdl.csr import CSRSignature

__all__ = ["OKAY", "SLVERR", "AXI4LiteSlave", "axil_members", "forward_axil"]

OKAY = 0b00
SLVERR = 0b10
PREFIX = "s_axil_"


def axil_members(addr_width: int) -> dict[str, In | Out]:
    """The slave's AXI4-Lite ports, named as cocotbext-axi expects with prefix ``s_axil``.

    Flat members (``s_axil_awaddr``, ...) rather than a nested signature so the Verilog port
    names are the conventional ones (a nested group would be flattened to ``s_axil__awaddr``).
    A top that re-exports the bus merges this dict into its signature and calls
    :func:`forward_axil`.
    """
    if not isinstance(addr_width, int) or not 3 <= addr_width <= 32:
        raise ValueError(f"Address width must be an integer in 3..32, not {addr_width!r}")
    p = PREFIX
    return {
        p + "awaddr": In(addr_width), p + "awprot": In(3), p + "awvalid": In(1),
        p + "awready": Out(1),
        p + "wdata": In(32), p + "wstrb": In(4), p + "wvalid": In(1), p + "wready": Out(1),
        p + "bresp": Out(2), p + "bvalid": Out(1), p + "bready": In(1),
        p + "araddr": In(addr_width), p + "arprot": In(3), p + "arvalid": In(1),
        p + "arready": Out(1),
        p + "rdata": Out(32), p + "rresp": Out(2), p + "rvalid": Out(1), p + "rready": In(1),
    }


def forward_axil(m: Module, outer: wiring.Component, inner: wiring.Component) -> None:
    """Connect ``outer``'s AXI4-Lite ports (from :func:`axil_members`) to ``inner``'s."""
    for name, member in inner.signature.members.items():
        if not name.startswith(PREFIX):
            continue
        a, b = getattr(outer, name), getattr(inner, name)
        m.d.comb += (b.eq(a) if member.flow is wiring.In else a.eq(b))


class AXI4LiteSlave(wiring.Component):
    """AXI4-Lite slave in front of a CSR bus.

    Byte addresses; the low two address bits are ignored (word access). AW and W are accepted
    independently, in any order, each into a one-entry holding register; the write is issued on
    the CSR bus once both are present and the B channel is free. One transaction outstanding
    per direction (a read and a write may be in flight together; they share the CSR bus and
    alternate when both are ready in the same cycle). Back-to-back at full rate: with ready
    masters, one read per clock (R one cycle after the AR handshake) and one write per clock
    (B one cycle after the later of AW / W), since ``arready`` / ``awready`` / ``wready`` stay
    high while the response is taken in the same cycle.

    WSTRB is honoured: a partial write changes only the enabled bytes of the register (the bank
    enables only those bytes' flip-flops); a strobe register fires on any enabled byte, with 0
    in the disabled bytes; WSTRB = 0 changes nothing and answers OKAY.

    BRESP / RRESP: SLVERR (0b10) for unmapped addresses and for writes to registers without a
    writable field (nothing changes; unmapped reads return 0); OKAY otherwise. AxPROT is
    accepted and ignored.

    Parameters
    ----------
    addr_width : int
        Byte-address width of AW/AR, 3..32; the CSR bus gets ``addr_width - 2`` word bits.

    Members
    -------
    s_axil_* : AXI4-Lite slave ports (see :func:`axil_members`)
    csr : Out(CSRSignature(addr_width - 2))
        To :class:`hdl.csr.CSRBank`'s ``bus``.
    """

    def __init__(self, addr_width: int = 12) -> None:
        members = axil_members(addr_width)
        self.addr_width = addr_width
        super().__init__({**members, "csr": Out(CSRSignature(addr_width - 2))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        p = {name[len(PREFIX):]: getattr(self, name) for name in self.signature.members
             if name.startswith(PREFIX)}
        csr = self.csr

        aw_held = Signal()
        aw_addr = Signal(self.addr_width)
        w_held = Signal()
        w_data = Signal(32)
        w_strb = Signal(4)
        prefer_read = Signal()  # alternate when a read and a write are ready together

        have_aw = Signal()
        have_w = Signal()
        want_w = Signal()
        want_r = Signal()
        grant_w = Signal()
        grant_r = Signal()
        waddr = Signal(self.addr_width)
        m.d.comb += [
            have_aw.eq(aw_held | p["awvalid"]),
            have_w.eq(w_held | p["wvalid"]),
            waddr.eq(Mux(aw_held, aw_addr, p["awaddr"])),
            want_w.eq(have_aw & have_w & (~p["bvalid"] | p["bready"])),
            want_r.eq(p["arvalid"] & (~p["rvalid"] | p["rready"])),
            grant_r.eq(want_r & (~want_w | prefer_read)),
            grant_w.eq(want_w & ~grant_r),
            # Ready when there is room; arready does not wait for arvalid to lose arbitration.
            p["awready"].eq(~aw_held),
            p["wready"].eq(~w_held),
            p["arready"].eq((~p["rvalid"] | p["rready"]) & (~want_w | prefer_read)),
            # CSR bus: one access per cycle.
            # each direction's own address: the bank decodes both while this arbitrates
            csr.addr.eq(p["araddr"][2:]),
            csr.w_addr.eq(waddr[2:]),
            csr.r_stb.eq(grant_r),
            csr.w_stb.eq(grant_w),
            csr.w_data.eq(Mux(w_held, w_data, p["wdata"])),
            csr.w_mask.eq(Mux(w_held, w_strb, p["wstrb"])),
            # Responses: the bank holds r_data / r_err / w_err until its next strobe.
            p["rdata"].eq(csr.r_data),
            p["rresp"].eq(Mux(csr.r_err, SLVERR, OKAY)),
            p["bresp"].eq(Mux(csr.w_err, SLVERR, OKAY)),
        ]

        with m.If(grant_r):
            m.d.sync += prefer_read.eq(0)
        with m.Elif(grant_w):
            m.d.sync += prefer_read.eq(1)

        # Hold an address or data beat that arrives while the write cannot issue yet.
        with m.If(grant_w):
            m.d.sync += [aw_held.eq(0), w_held.eq(0)]
        with m.Else():
            with m.If(p["awvalid"] & ~aw_held):
                m.d.sync += [aw_held.eq(1), aw_addr.eq(p["awaddr"])]
            with m.If(p["wvalid"] & ~w_held):
                m.d.sync += [w_held.eq(1), w_data.eq(p["wdata"]), w_strb.eq(p["wstrb"])]

        with m.If(grant_w):
            m.d.sync += p["bvalid"].eq(1)
        with m.Elif(p["bready"]):
            m.d.sync += p["bvalid"].eq(0)
        with m.If(grant_r):
            m.d.sync += p["rvalid"].eq(1)
        with m.Elif(p["rready"]):
            m.d.sync += p["rvalid"].eq(0)
        return m
