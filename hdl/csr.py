"""The CSR bank: every register of ``sw.regmap`` as storage and field ports, behind a CSR bus.

A small subset of amaranth-soc's ``csr`` (not installable here), keeping its names and its bus
timing, plus a byte mask and an error flag (which the AXI4-Lite slave turns into SLVERR).
"""

from __future__ import annotations

from collections.abc import Iterable

from amaranth.hdl import Cat, Const, Module, Mux, Signal, signed, unsigned
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from sw.regmap import REGMAP, Access, Field, Register, RegisterMap

__all__ = ["CSRBank", "CSRSignature", "min_addr_width"]


class CSRSignature(wiring.Signature):
    """The CSR bus, from the initiator's point of view (as ``amaranth_soc.csr.Signature``).

    Members
    -------
    addr : Out(addr_width)
        Word address (byte address >> 2).
    r_stb : Out(1)
        Read strobe. ``r_data`` and ``r_err`` are valid on the cycle after ``r_stb`` and hold
        until the next ``r_stb``.
    r_data : In(32)
    r_err : In(1)
        The read address is unmapped (``r_data`` is 0).
    w_stb : Out(1)
        Write strobe: ``addr``, ``w_data`` and ``w_mask`` are sampled in the same cycle. The
        register's new value, and any strobe pulse, appear on the cycle after ``w_stb``; so does
        ``w_err``, which holds until the next ``w_stb``.
    w_data : Out(32)
    w_mask : Out(4)
        Byte enables (AXI WSTRB): only enabled bytes are written; 0 writes nothing.
    w_err : In(1)
        The write address is unmapped or its register has no writable field; nothing changed.
    """

    def __init__(self, addr_width: int) -> None:
        if not isinstance(addr_width, int) or addr_width <= 0:
            raise TypeError(f"Address width must be a positive integer, not {addr_width!r}")
        self.addr_width = addr_width
        super().__init__({
            "addr": Out(addr_width), "r_stb": Out(1), "r_data": In(32), "r_err": In(1),
            "w_stb": Out(1), "w_data": Out(32), "w_mask": Out(4), "w_err": In(1),
        })


def min_addr_width(regmap: RegisterMap) -> int:
    """Fewest word-address bits that reach every register of ``regmap``."""
    return max(1, (regmap.size // 4 - 1).bit_length())


def _shape(f: Field) -> object:
    return signed(f.width) if f.signed else unsigned(f.width)


def _group_name(reg: Register) -> str:
    return (reg.wide or reg.name).lower()


def _members(regmap: RegisterMap, external_w1c: frozenset[str]) -> dict[str, Out]:
    """One port group per register (one per 64-bit pair), one member per field."""
    groups: dict[str, Out] = {}
    for reg in regmap:
        if reg.wide is not None:
            if reg.half == 1:
                continue
            wide = regmap.wide[reg.wide]
            shape = signed(64) if wide.signed else unsigned(64)
            member = (In if wide.access is Access.R else Out)(shape, init=wide.reset)
            groups[_group_name(reg)] = Out(wiring.Signature({"value": member}))
            continue
        members = {}
        for f in reg.fields:
            acc = reg.field_access(f)
            if acc is Access.R:
                members[f.name] = In(_shape(f), init=f.reset)
            elif acc is Access.RW:
                members[f.name] = Out(_shape(f), init=f.reset)
            elif acc is Access.W1C and reg.name in external_w1c:
                members[f.name] = In(f.width, init=f.reset)
                members[f.name + "_clr"] = Out(f.width)
            elif acc is Access.W1C:
                members[f.name] = Out(f.width, init=f.reset)
                members[f.name + "_set"] = In(f.width)
                members[f.name + "_clr"] = Out(f.width)
            else:
                members[f.name] = Out(_shape(f))
        if any(reg.field_access(f) is Access.WS for f in reg.fields):
            if "stb" in members:
                raise ValueError(f"{reg.name}: a strobe register cannot have a field named stb")
            members["stb"] = Out(1)
        groups[_group_name(reg)] = Out(wiring.Signature(members))
    return groups


class CSRBank(wiring.Component):
    """The register bank, built from a :class:`sw.regmap.RegisterMap`.

    Parameters
    ----------
    regmap : RegisterMap
        Default: the 4-axis :data:`sw.regmap.REGMAP`.
    addr_width : int or None
        Word-address bits of ``bus``; ``None`` takes :func:`min_addr_width`. Addresses beyond
        the map are unmapped (error). An AXI slave with byte-address width ``n`` needs ``n - 2``.
    external_w1c : iterable of str
        Names of ``W1C`` registers whose flags live in the fabric (see below).

    Members
    -------
    bus : In(CSRSignature(addr_width))
        The register bus; timing in :class:`CSRSignature`: read data is valid on the cycle after
        ``r_stb``; writes take effect on the cycle after ``w_stb``.
    <register> : Out(Signature)
        One group per register, named after it in lower case (``ctrl``, ``axis0_step_len``);
        one group per 64-bit pair named without ``_LO``/``_HI`` (``ticks``,
        ``axis0_jog_vel``), with a single 64-bit member ``value``. Fields, by access kind:

        - ``R``: ``<field>`` input from the fabric; its init value is the field's reset, so an
          undriven input (``ID``, ``VERSION``) reads as documented.
        - ``RW``: ``<field>`` output, the stored value (reset value after reset).
        - ``W1C``: ``<field>`` output, the sticky level; ``<field>_set`` input, bits to set
          (a pulse or a level; set wins over a clear in the same cycle); ``<field>_clr``
          output, the bits a write cleared, for one cycle, on the cycle after ``w_stb``.
        - ``W1C`` registers named in ``external_w1c`` keep their flags in the fabric (e.g. the
          interlocks' sticky fault register): ``<field>`` is an input read back as is and
          ``<field>_clr`` the clear mask pulse to apply there; the bank stores nothing.
        - ``WS``: ``<field>`` output, the written field value for one cycle (0 otherwise), and
          ``stb``, a one-cycle pulse per write with at least one enabled byte (so a written 0
          is seen too), both on the cycle after ``w_stb``.

    A read of ``<pair>_LO`` latches the fabric's high half into a shadow that the next read of
    ``<pair>_HI`` returns (64-bit atomic read). A write of an ``RW`` ``<pair>_LO`` goes to a
    holding register that the next ``<pair>_HI`` write commits together with the high half.
    """

    def __init__(
        self,
        regmap: RegisterMap = REGMAP,
        addr_width: int | None = None,
        external_w1c: Iterable[str] = (),
    ) -> None:
        if not isinstance(regmap, RegisterMap):
            raise TypeError(f"Register map must be a RegisterMap, not {regmap!r}")
        external = frozenset(external_w1c)
        for name in sorted(external):
            reg = regmap.by_name(name)
            if not any(reg.field_access(f) is Access.W1C for f in reg.fields):
                raise ValueError(f"External W1C register must have W1C fields, not {name!r}")
        need = min_addr_width(regmap)
        if addr_width is None:
            addr_width = need
        if not isinstance(addr_width, int) or addr_width < need:
            raise ValueError(
                f"Address width must be an integer >= {need} for this map, not {addr_width!r}"
            )
        self.regmap = regmap
        self.addr_width = addr_width
        self.external_w1c = external
        super().__init__({"bus": In(CSRSignature(addr_width)), **_members(regmap, external)})

    def port(self, name: str) -> object:
        """The port group of register (or 64-bit pair) ``name``, e.g. ``port("AXIS0_POS")``."""
        return getattr(self, name.lower())

    def elaborate(self, platform: object) -> Module:
        m = Module()
        bus = self.bus
        bm = Signal(32)  # byte enables widened to bits
        m.d.comb += bm.eq(Cat(*(bus.w_mask[i].replicate(8) for i in range(4))))

        # Holding registers of the 64-bit pairs.
        shadow_hi: dict[str, Signal] = {}
        pending_lo: dict[str, Signal] = {}
        for wide in self.regmap.wide.values():
            if wide.access is Access.R:
                shadow_hi[wide.name] = Signal(32, init=wide.hi.reset & 0xFFFF_FFFF,
                                              name=f"{wide.name.lower()}_shadow_hi")
            else:
                pending_lo[wide.name] = Signal(32, init=wide.lo.reset,
                                               name=f"{wide.name.lower()}_pending_lo")

        # Address decode once per register; the storage logic below uses plain Ifs on these
        # (not a Switch per signal) so the Verilog has no incomplete case statements.
        sel_vec = Signal(len(self.regmap))  # one-hot: the register at bus.addr
        with m.Switch(bus.addr):
            for i, reg in enumerate(self.regmap):
                with m.Case(reg.offset // 4):
                    m.d.comb += sel_vec.eq(1 << i)
            with m.Default():
                m.d.comb += sel_vec.eq(0)
        sel = {reg.name: sel_vec[i] for i, reg in enumerate(self.regmap)}
        writable = Signal()
        m.d.comb += writable.eq(Cat(*(sel[r.name] for r in self.regmap if r.writable)).any())

        # Strobes and W1C flags act on every cycle (pulses end, set inputs), outside the If.
        for reg in self.regmap:
            if reg.wide is not None:
                continue
            group = self.port(reg.name)
            ws = [f for f in reg.fields if reg.field_access(f) is Access.WS]
            w1c = [f for f in reg.fields if reg.field_access(f) is Access.W1C]
            if not ws and not w1c:
                continue
            hit = Signal(name=f"{reg.name.lower()}_w_hit")
            m.d.comb += hit.eq(bus.w_stb & sel[reg.name])
            if ws:
                m.d.sync += group.stb.eq(hit & (bus.w_mask != 0))
                for f in ws:
                    sl = slice(f.offset, f.offset + f.width)
                    m.d.sync += getattr(group, f.name).eq(Mux(hit, (bus.w_data & bm)[sl], 0))
            for f in w1c:
                sl = slice(f.offset, f.offset + f.width)
                clear = Mux(hit, (bus.w_data & bm)[sl], 0)
                m.d.sync += getattr(group, f.name + "_clr").eq(clear)
                if reg.name not in self.external_w1c:
                    level = getattr(group, f.name)
                    m.d.sync += level.eq((level & ~clear) | getattr(group, f.name + "_set"))

        # Reads: data and error registered, so they are valid the cycle after r_stb and hold.
        with m.If(bus.r_stb):
            m.d.sync += bus.r_err.eq(0)
            with m.Switch(bus.addr):
                for reg in self.regmap:
                    with m.Case(reg.offset // 4):
                        m.d.sync += bus.r_data.eq(self._read_word(reg, shadow_hi))
                with m.Default():
                    m.d.sync += [bus.r_data.eq(0), bus.r_err.eq(1)]
        for wide in self.regmap.wide.values():
            if wide.access is Access.R:  # reading LO latches HI: an atomic 64-bit read
                with m.If(bus.r_stb & sel[wide.lo.name]):
                    m.d.sync += shadow_hi[wide.name].eq(self.port(wide.name).value[32:])

        # Writes: RW storage (read-modify-write of the enabled bytes); errors change nothing.
        with m.If(bus.w_stb):
            m.d.sync += bus.w_err.eq(~writable)
        for reg in self.regmap:
            with m.If(bus.w_stb & sel[reg.name]):
                self._write_rw(m, reg, bm, pending_lo)
        return m

    def _read_word(self, reg: Register, shadow_hi: dict[str, Signal]) -> object:
        if reg.wide is not None:
            wide = self.regmap.wide[reg.wide]
            value = self.port(reg.wide).value.as_unsigned()
            if wide.access is not Access.R:
                return value[32 * reg.half:32 * reg.half + 32]
            return value[:32] if reg.half == 0 else shadow_hi[reg.wide]
        word = Const(0, 32)
        group = self.port(reg.name)
        for f in reg.fields:
            if reg.field_access(f) is Access.WS:
                continue  # strobes read 0
            word = word | (getattr(group, f.name).as_unsigned() << f.offset)
        return word[:32]

    def _write_rw(
        self, m: Module, reg: Register, bm: Signal, pending_lo: dict[str, Signal]
    ) -> None:
        bus = self.bus
        if reg.wide is not None:
            if reg.access is not Access.RW:
                return
            port = self.port(reg.wide).value
            if reg.half == 0:
                pend = pending_lo[reg.wide]
                m.d.sync += pend.eq((pend & ~bm) | (bus.w_data & bm))
            else:
                hi = port.as_unsigned()[32:]
                m.d.sync += port.eq(Cat(pending_lo[reg.wide], (hi & ~bm) | (bus.w_data & bm)))
            return
        group = self.port(reg.name)
        for f in reg.fields:
            if reg.field_access(f) is not Access.RW:
                continue
            sl = slice(f.offset, f.offset + f.width)
            q = getattr(group, f.name)
            m.d.sync += q.eq((q.as_unsigned() & ~bm[sl]) | (bus.w_data[sl] & bm[sl]))
