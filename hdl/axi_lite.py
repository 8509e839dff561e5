"""AXI4-Lite slave (32-bit data) bridging to the CSR bus of ``hdl.csr``."""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Mux, Signal, Value
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from hdl.csr import CSRBank, CSRSignature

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

    Byte addresses; the low two address bits are ignored (word access). Every input channel
    (AW, W, AR) lands in a two-entry skid buffer, and every output comes from a flip-flop
    (``awready`` / ``wready`` / ``arready`` are "skid entry free", B and R are registers): no
    combinational path from an input to an output (AXI's rule for interfaces), and the CSR
    bus is driven from registers, so the handshake logic and the bank's address decoding
    never share a clock cycle. AW and W are accepted independently, in any order; a write is
    issued on the CSR bus once both are held and its two-entry B queue has room (so
    ``bready`` does not reach the write strobe); a read once it is held and the R channel is
    free or being freed. One access per cycle on the CSR bus: a read and a write ready
    together alternate.

    Timing: a beat handshaken in cycle ``h`` is held from ``h + 1``; the CSR strobe comes in
    ``h + 1`` at the earliest (for a write, ``h`` = the later of the AW / W handshakes) and the
    response (B or R) is valid one cycle after the strobe. Back to back at full rate: with
    ready masters, one read and one write per clock in steady state (the readies stay high
    while the head entry leaves in the same cycle).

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
    bank : CSRBank or None
        A bank built with ``predecoded_writes``: each write address is decoded
        (``bank.address_lines``) as it enters the AW buffer and the lines travel with it to
        ``csr.w_sel``, so the decode sits between the AXI input and a register, not between the
        buffer and the bank's write enables.
    full_rate : bool
        Two-entry skid buffers (default), or one-entry buffers (the area-first build): their
        ``ready`` is "the entry is free", so each channel takes a beat every second cycle at
        most; one transaction's timing is the same (strobe one cycle after the handshake,
        response one after the strobe), and a master that waits for each response (as
        cocotbext-axi's ``AxiLiteMaster`` does, 4 cycles apart) never sees the difference.
        The CSR bus' ``w_addr``, ``w_data`` and ``w_mask`` then hold through the cycle after
        ``w_stb`` (an entry is refilled only at the end of a cycle in which it is empty,
        and the strobe empties it at its own end), which ``CSRBank(bare_strobes=...)``
        relies on.

    Members
    -------
    s_axil_* : AXI4-Lite slave ports (see :func:`axil_members`)
    csr : Out(CSRSignature(addr_width - 2, w_sel_width))
        To :class:`hdl.csr.CSRBank`'s ``bus``.
    """

    def __init__(self, addr_width: int = 12, bank: CSRBank | None = None,
                 full_rate: bool = True) -> None:
        members = axil_members(addr_width)
        if bank is not None and not (isinstance(bank, CSRBank) and bank.predecoded_writes):
            raise TypeError(f"Bank must be a CSRBank with predecoded_writes, not {bank!r}")
        if not isinstance(full_rate, bool):
            raise TypeError(f"Full rate must be a bool, not {full_rate!r}")
        self.addr_width = addr_width
        self.bank = bank
        self.full_rate = full_rate
        lines = bank.address_lines_width if bank is not None else 0
        super().__init__({**members, "csr": Out(CSRSignature(addr_width - 2, lines))})

    def elaborate(self, platform: object) -> Module:
        m = Module()
        p = {name[len(PREFIX):]: getattr(self, name) for name in self.signature.members
             if name.startswith(PREFIX)}
        csr = self.csr
        take_w, take_r = Signal(), Signal()
        aw_in = p["awaddr"]
        if self.bank is not None:  # the address and its decoded lines travel together
            aw_in = Cat(aw_in, self.bank.address_lines(aw_in[2:]))
        buffer = _skid if self.full_rate else _single
        aw_ready, aw_v_next, aw_beat = buffer(m, "aw", p["awvalid"], aw_in, take_w)
        aw_addr = aw_beat[:self.addr_width]
        if self.bank is not None:
            m.d.comb += csr.w_sel.eq(aw_beat[self.addr_width:])
        w_ready, w_v_next, w_beat = buffer(m, "w", p["wvalid"], Cat(p["wdata"], p["wstrb"]),
                                           take_w)
        ar_ready, ar_v_next, ar_addr = buffer(m, "ar", p["arvalid"], p["araddr"], take_r)
        b_full_next, b_resp = _response_queue(m, "b", take_w, p["bvalid"], p["bready"],
                                              csr.w_err)

        # Arbitration. A write waits for room in the B queue (its second entry free), not for
        # bready. A read waits for the R channel: the bank holds the read data (and the
        # read-back RAM its output) until the next read strobe, and a copy of them would put
        # the RAM's clock-to-output in front of a register. A read and a write ready together
        # alternate (prefer_read). With r_free = ~rvalid | rready:
        #   want_w = aw_v & w_v & ~b_full
        #   take_r = ar_v & r_free & (~want_w | prefer_read)
        #   take_w = want_w & ~take_r
        # Everything but r_free is a register, so both decisions are prepared a cycle ahead,
        # from those registers' next values, for either value of r_free (r_a: the read if R is
        # free; w_a / w_b: the write if R is free / not), and r_free only chooses: the strobes,
        # which fan out to every register's enable in the bank, are one LUT from flip-flops.
        prefer_read, prefer_next = Signal(), Signal()
        want_w_next = Signal()
        r_a, w_a, w_b = Signal(), Signal(), Signal()
        r_a_next = Signal()
        r_free = Signal()
        m.d.comb += [
            prefer_next.eq(Mux(take_r, 0, Mux(take_w, 1, prefer_read))),
            want_w_next.eq(aw_v_next & w_v_next & ~b_full_next),
            r_a_next.eq(ar_v_next & (~want_w_next | prefer_next)),
            r_free.eq(~p["rvalid"] | p["rready"]),
            take_r.eq(r_free & r_a),
            take_w.eq(Mux(r_free, w_a, w_b)),
        ]
        m.d.sync += [prefer_read.eq(prefer_next), r_a.eq(r_a_next),
                     w_a.eq(want_w_next & ~r_a_next), w_b.eq(want_w_next)]
        m.d.comb += [
            p["awready"].eq(aw_ready), p["wready"].eq(w_ready), p["arready"].eq(ar_ready),
            # CSR bus, one access per cycle, every address and data from a register; each
            # direction's own address: the bank decodes both while this arbitrates
            csr.addr.eq(ar_addr[2:]),
            csr.w_addr.eq(aw_addr[2:]),
            csr.r_stb.eq(take_r),
            csr.w_stb.eq(take_w),
            csr.w_data.eq(w_beat[:32]),
            csr.w_mask.eq(w_beat[32:]),
            p["rdata"].eq(csr.r_data),
            p["rresp"].eq(Mux(csr.r_err, SLVERR, OKAY)),
            p["bresp"].eq(Mux(b_resp, SLVERR, OKAY)),
        ]
        with m.If(take_r):
            m.d.sync += p["rvalid"].eq(1)
        with m.Elif(p["rready"]):
            m.d.sync += p["rvalid"].eq(0)
        return m


def _response_queue(m: Module, name: str, issue: Value, valid: Signal, ready: Value,
                    result: Value):
    """A two-entry queue of B responses: ``(full_next, head)``; drives ``valid``.

    A strobe (``issue``) in cycle c reserves an entry at the end of c: the head if it is free
    or being taken, else the second. The bank holds the access' ``result`` from c + 1 until
    its next strobe, so an entry reads it live in the cycle after its issue ("fresh") and keeps
    a copy from then on. ``full`` (the second entry taken) is the only thing the issue waits
    for: a flip-flop, so the master's ``ready`` never reaches the CSR strobe, and with a ready
    master the second entry stays free (one response per cycle). ``full_next`` is what that
    flip-flop will hold in the next cycle.
    """
    w = len(result)
    head, head_fresh = Signal(w, name=f"{name}_head"), Signal(name=f"{name}_head_fresh")
    second, second_v = Signal(w, name=f"{name}_second"), Signal(name=f"{name}_second_valid")
    second_fresh = Signal(name=f"{name}_second_fresh")
    now_head, now_second = Signal(w), Signal(w)  # each entry's response this cycle
    m.d.comb += [now_head.eq(Mux(head_fresh, result, head)),
                 now_second.eq(Mux(second_fresh, result, second))]
    m.d.sync += [head.eq(now_head), second.eq(now_second), head_fresh.eq(0),
                 second_fresh.eq(0)]
    leave = valid & ready
    with m.If(issue):  # the second entry is free here (full blocks the issue)
        with m.If(~valid | ready):
            m.d.sync += [valid.eq(1), head_fresh.eq(1)]
        with m.Else():
            m.d.sync += [second_v.eq(1), second_fresh.eq(1)]
    with m.Elif(leave):
        with m.If(second_v):
            m.d.sync += [head.eq(now_second), second_v.eq(0)]
        with m.Else():
            m.d.sync += valid.eq(0)
    full_next = Signal(name=f"{name}_full_next")
    m.d.comb += full_next.eq(Mux(issue, second_v | (valid & ~ready), second_v & ~leave))
    return full_next, now_head


def _skid(m: Module, name: str, valid: Value, data: Value, take: Value):
    """A two-entry skid buffer on one input channel: ``(ready, head_valid_next, head)``;
    ``head_valid_next`` is what the head's valid flag will be in the next cycle.

    ``ready`` is "the skid entry is free" (a flip-flop); a beat arriving while the head is
    held and not taken waits in the skid entry, so ``ready`` can stay high while the head
    leaves in the same cycle (full rate) without depending on ``take``.
    """
    head = Signal(len(data), name=f"{name}_head")
    head_v = Signal(name=f"{name}_head_valid")
    skid = Signal(len(data), name=f"{name}_skid")
    skid_v = Signal(name=f"{name}_skid_valid")
    accept = Signal(name=f"{name}_accept")
    m.d.comb += accept.eq(valid & ~skid_v)
    with m.If(head_v & ~take):
        with m.If(accept):
            m.d.sync += [skid.eq(data), skid_v.eq(1)]
    with m.Elif(skid_v):
        m.d.sync += [head.eq(skid), head_v.eq(1), skid_v.eq(0)]
    with m.Elif(accept):
        m.d.sync += [head.eq(data), head_v.eq(1)]
    with m.Else():
        m.d.sync += head_v.eq(0)
    head_v_next = Signal(name=f"{name}_head_valid_next")
    m.d.comb += head_v_next.eq((head_v & ~take) | skid_v | accept)
    return ~skid_v, head_v_next, head


def _single(m: Module, name: str, valid: Value, data: Value, take: Value):
    """A one-entry buffer on one input channel, as :func:`_skid` returns it: ``ready`` is
    "the entry is free" (a flip-flop), so a channel takes a beat every second cycle at most."""
    head = Signal(len(data), name=f"{name}_head")
    head_v = Signal(name=f"{name}_head_valid")
    accept = Signal(name=f"{name}_accept")
    m.d.comb += accept.eq(valid & ~head_v)
    with m.If(accept):
        m.d.sync += [head.eq(data), head_v.eq(1)]
    with m.Elif(take):
        m.d.sync += head_v.eq(0)
    head_v_next = Signal(name=f"{name}_head_valid_next")
    m.d.comb += head_v_next.eq((head_v & ~take) | accept)
    return ~head_v, head_v_next, head
