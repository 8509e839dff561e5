"""The CSR bank: every register of ``sw.regmap`` as storage and field ports, behind a CSR bus.

A small subset of amaranth-soc's ``csr`` (not installable here), keeping its names and its bus
timing, plus a byte mask and an error flag (which the AXI4-Lite slave turns into SLVERR).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from amaranth.hdl import Cat, Const, Module, Mux, Signal, Value, signed, unsigned
from amaranth.lib import wiring
from amaranth.lib.memory import Memory
from amaranth.lib.wiring import In, Out

from sw.regmap import REGMAP, Access, Field, Register, RegisterMap, WideValue

from .bram import bram, read_data

__all__ = ["CSRBank", "CSRSignature", "min_addr_width"]

_BLOCK_BITS = 5  # word-address bits inside one block (sw.regmap.AXIS_STRIDE = 32 words)


class CSRSignature(wiring.Signature):
    """The CSR bus, from the initiator's point of view (as ``amaranth_soc.csr.Signature``).

    Members
    -------
    addr : Out(addr_width)
        Read word address (byte address >> 2), sampled with ``r_stb``.
    w_addr : Out(addr_width)
        Write word address, sampled with ``w_stb``. A separate line (amaranth-soc has one
        ``addr``) so the bank decodes both while the AXI slave still arbitrates: the
        read/write select then acts on the decoded lines, not before the decoder. ``r_stb``
        and ``w_stb`` together only with ``addr == w_addr`` (the AXI slave never raises both).
    r_stb : Out(1)
        Read strobe. ``r_data`` and ``r_err`` are valid on the cycle after ``r_stb`` and hold
        until the next ``r_stb``.
    r_data : In(32)
    r_err : In(1)
        The read address is unmapped (``r_data`` is 0).
    w_stb : Out(1)
        Write strobe: ``w_addr``, ``w_data`` and ``w_mask`` are sampled in the same cycle. The
        register's new value, and any strobe pulse, appear on the cycle after ``w_stb``; so does
        ``w_err``, which holds until the next ``w_stb``.
    w_data : Out(32)
    w_mask : Out(4)
        Byte enables (AXI WSTRB): only enabled bytes are written; 0 writes nothing.
    w_err : In(1)
        The write address is unmapped or its register has no writable field; nothing changed.
    w_sel : Out(w_sel_width), only with ``w_sel_width > 0``
        ``w_addr`` already decoded (:meth:`CSRBank.address_lines` of it), sampled with
        ``w_stb``: the initiator decodes each address as it arrives and keeps the lines with
        it, so the bank's write enables are one AND of registered lines and the strobe.
    """

    def __init__(self, addr_width: int, w_sel_width: int = 0) -> None:
        if not isinstance(addr_width, int) or addr_width <= 0:
            raise TypeError(f"Address width must be a positive integer, not {addr_width!r}")
        if not isinstance(w_sel_width, int) or w_sel_width < 0:
            raise TypeError(f"w_sel width must be a non-negative integer, not {w_sel_width!r}")
        self.addr_width = addr_width
        self.w_sel_width = w_sel_width
        members = {
            "addr": Out(addr_width), "w_addr": Out(addr_width),
            "r_stb": Out(1), "r_data": In(32), "r_err": In(1),
            "w_stb": Out(1), "w_data": Out(32), "w_mask": Out(4), "w_err": In(1),
        }
        if w_sel_width:
            members["w_sel"] = Out(w_sel_width)
        super().__init__(members)


def min_addr_width(regmap: RegisterMap) -> int:
    """Fewest word-address bits that reach every register of ``regmap``."""
    return max(1, (regmap.size // 4 - 1).bit_length())


def _shape(f: Field) -> object:
    return signed(f.width) if f.signed else unsigned(f.width)


def _group_name(reg: Register) -> str:
    return (reg.wide or reg.name).lower()


def _members(regmap: RegisterMap, external_w1c: frozenset[str],
             ram_only: frozenset[str] = frozenset(),
             zero_flags: frozenset[str] = frozenset()) -> dict[str, Out]:
    """One port group per register (one per 64-bit pair), one member per field; none for
    the ``ram_only`` registers; a ``zero`` member for the ``zero_flags`` ones."""
    groups: dict[str, Out] = {}
    for reg in regmap:
        if reg.name in ram_only:
            continue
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
        if reg.name in zero_flags:
            if "zero" in members:
                raise ValueError(f"{reg.name}: a zero-flag register cannot have a field named "
                                 f"zero")
            members["zero"] = Out(1, init=int(_reset_word(reg) == 0))
        groups[_group_name(reg)] = Out(wiring.Signature(members))
    return groups


def _lane_bits(reg: Register, lane: int) -> int:
    """The bits of byte ``lane`` that ``reg``'s fields cover, as a mask of 8."""
    return sum(f.mask for f in reg.fields) >> (8 * lane) & 0xFF


def _reset_word(reg: Register) -> int:  # as a 32-bit word
    return sum((f.reset & ((1 << f.width) - 1)) << f.offset for f in reg.fields)


def _mirrorable(reg: Register) -> bool:
    """A plain register whose RW fields fill whole bytes: its RAM copy needs no bit masks."""
    return (reg.wide is None and all(reg.field_access(f) is Access.RW for f in reg.fields)
            and all(_lane_bits(reg, k) in (0, 0xFF) for k in range(4)))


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
    predecoded_writes : bool
        Take the write address decoded by the initiator as well (``bus.w_sel``, see
        :meth:`address_lines`) and build the write enables from those lines instead of decoding
        ``w_addr`` here (the AXI slave decodes each address as it lands in its buffer).
    readback_ram : bool
        Read the registers made of whole-byte ``RW`` fields back from a block-RAM copy, and
        keep the read-only pairs' shadows there, instead of a read multiplexer and 32 flip-flops
        per shadow (the 4-axis map: a 256 x 32 RAM, two iCE40 SB_RAM40_4K or one ECP5 DP16KD,
        for ~460 LUT4 and ~65 FF less). Same behaviour in every cycle either way;
        ``r_data`` is an OR of registers (and the RAM's output), a few LUTs deep.
    ram_only : iterable of str
        Registers kept only in the read-back RAM (no flip-flops, no port group): the fabric
        reads them through ``ram_rd<k>`` (needs ``readback_ram``; each must be a whole-byte
        ``RW`` register with reset value 0).
    ram_read_ports : int
        Number of ``ram_rd<k>`` ports (default 0). Each port is another copy of the RAM.
    ram_read_regs : sequence of iterables of str, or None
        Per port, the ``ram_only`` registers it reads (default: any of them): its ``valid``
        decodes only their words (another word reads as an unmapped one: ``valid`` 0).
    raw_ports : iterable of int
        Ports whose ``data`` is the RAM's output as it is, not cleared where ``valid`` is 0
        (32 LUTs fewer each, for a reader that takes ``valid`` instead).
    bare_strobes : iterable of str
        Strobe registers (every field ``WS``) whose written value the bank does not keep: a
        field output is the bus' word (disabled bytes 0) in every cycle, which is the written
        value in the ``stb`` cycle if the initiator holds ``w_data`` and ``w_mask`` through
        the cycle after ``w_stb`` (the area-first ``AXI4LiteSlave(full_rate=False)`` does),
        and means nothing otherwise: 32 flip-flops fewer for a 32-bit field.
    zero_flags : iterable of str
        Plain ``RW`` registers whose group gets a ``zero`` output: 1 exactly when every field
        is 0, from flags the bank keeps per byte lane as it writes them (one flip-flop a
        lane, set from a zero test of the bus byte shared by all), not from a compare of the
        stored value.
    early_ram_writes : bool
        Write the read-back RAM in the write strobe's own cycle (default: a cycle later, from
        registers, with every port transparent to that late write, which Yosys builds from
        logic cells around an iCE40 block RAM: about 300 cells for the three ports of the
        4-axis iCE40 build). The RAM's read/write collisions are then left undefined
        (:mod:`hdl.bram`) and none is ever read: the bus reads in no write's cycle (this mode
        needs an initiator that never raises ``r_stb`` with ``w_stb``), and the fabric's
        ports read only when enabled (``ram_rd<k>.en``) from a copy of their own, whose write
        is put off by a cycle when it meets an enabled read. That needs enabled reads at
        least two cycles apart, and bus writes at least two cycles apart (the area-first
        ``AXI4LiteSlave(full_rate=False)``). The same values in every cycle either way.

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

    ram_rd<k> : Out(Signature)
        ``addr`` input (a word address, ``offset // 4``) and ``data`` output: in the cycle
        after ``addr``, the value the register at ``addr`` had in that cycle, as its
        flip-flops would (a write takes effect on the cycle after ``w_stb``); 0 for a word
        that holds no ``ram_only`` register, and in the cycle after a reset. ``valid``
        (with ``data``): the word is a ``ram_only`` register's, written since reset (else
        ``data`` is 0, or undefined on a ``raw_ports`` port). With ``early_ram_writes``
        also an ``en`` input: only a cycle with ``en`` reads, and ``data`` and ``valid``
        hold until the cycle after the next.

    A read of ``<pair>_LO`` latches the fabric's high half into a shadow that the next read of
    ``<pair>_HI`` returns (64-bit atomic read). A write of an ``RW`` ``<pair>_LO`` goes to a
    holding register that the next ``<pair>_HI`` write commits together with the high half.
    """

    def __init__(
        self,
        regmap: RegisterMap = REGMAP,
        addr_width: int | None = None,
        external_w1c: Iterable[str] = (),
        readback_ram: bool = True,
        predecoded_writes: bool = False,
        ram_only: Iterable[str] = (),
        ram_read_ports: int = 0,
        ram_read_regs: Sequence[Iterable[str]] | None = None,
        raw_ports: Iterable[int] = (),
        early_ram_writes: bool = False,
        bare_strobes: Iterable[str] = (),
        zero_flags: Iterable[str] = (),
    ) -> None:
        if not isinstance(regmap, RegisterMap):
            raise TypeError(f"Register map must be a RegisterMap, not {regmap!r}")
        external = frozenset(external_w1c)
        for name in sorted(external):
            reg = regmap.by_name(name)
            if not any(reg.field_access(f) is Access.W1C for f in reg.fields):
                raise ValueError(f"External W1C register must have W1C fields, not {name!r}")
        if not isinstance(readback_ram, bool):
            raise TypeError(f"Read-back RAM must be a bool, not {readback_ram!r}")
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
        if not isinstance(predecoded_writes, bool):
            raise TypeError(f"Pre-decoded writes must be a bool, not {predecoded_writes!r}")
        self.readback_ram = readback_ram
        self.predecoded_writes = predecoded_writes
        self.ram_only = frozenset(ram_only)
        for name in sorted(self.ram_only):
            reg = regmap.by_name(name)
            if not (readback_ram and _mirrorable(reg) and _reset_word(reg) == 0):
                raise ValueError(
                    f"RAM-only register must be a whole-byte RW register with reset 0 on a bank "
                    f"with readback_ram, not {name!r}")
        if (not isinstance(ram_read_ports, int) or isinstance(ram_read_ports, bool)
                or not 0 <= ram_read_ports <= (4 if readback_ram else 0)):
            raise ValueError(f"RAM read ports must be an integer in 0..4 (0 without readback_ram), "
                             f"not {ram_read_ports!r}")
        if ram_read_ports and not self.ram_only:
            raise ValueError(f"RAM read ports serve RAM-only registers: name at least one in "
                             f"ram_only, or ask for 0 ports, not {ram_read_ports!r}")
        self.ram_read_ports = ram_read_ports
        regs_by_port = ([self.ram_only] * ram_read_ports if ram_read_regs is None
                        else [frozenset(r) for r in ram_read_regs])
        if len(regs_by_port) != ram_read_ports or any(not r <= self.ram_only
                                                      for r in regs_by_port):
            raise ValueError(f"RAM read registers must name, for each of the {ram_read_ports} "
                             f"ports, RAM-only registers, not {ram_read_regs!r}")
        self.ram_read_regs = regs_by_port
        self.raw_ports = frozenset(raw_ports)
        if not self.raw_ports <= set(range(ram_read_ports)):
            raise ValueError(f"Raw ports must be port numbers in 0..{ram_read_ports - 1}, "
                             f"not {sorted(self.raw_ports)!r}")
        self.zero_flags = frozenset(zero_flags)
        for name in sorted(self.zero_flags):
            reg = regmap.by_name(name)
            if reg.wide is not None or not all(reg.field_access(f) is Access.RW
                                               for f in reg.fields) or name in self.ram_only:
                raise ValueError(f"A zero flag needs a plain RW register with flip-flops, "
                                 f"not {name!r}")
        self.bare_strobes = frozenset(bare_strobes)
        for name in sorted(self.bare_strobes):
            reg = regmap.by_name(name)
            if not all(reg.field_access(f) is Access.WS for f in reg.fields):
                raise ValueError(f"A bare strobe register must have only strobe fields, "
                                 f"not {name!r}")
        if not isinstance(early_ram_writes, bool):
            raise TypeError(f"Early RAM writes must be a bool, not {early_ram_writes!r}")
        self.early_ram_writes = early_ram_writes
        abits = self.readback_addr_width(regmap) if readback_ram else 1
        rd_members = {"addr": In(abits), "data": Out(32), "valid": Out(1)}
        if early_ram_writes:
            rd_members["en"] = In(1)
        ram_rd = {f"ram_rd{k}": Out(wiring.Signature(rd_members))
                  for k in range(ram_read_ports)}
        nb = min(_BLOCK_BITS, addr_width)
        self._nb = nb
        # (block, offset) of every register: the address decode's two one-hot halves
        self._where = {reg.name: divmod(reg.offset // 4, 1 << nb) for reg in regmap}
        self._blocks = sorted({b for b, _ in self._where.values()})
        self._offsets = sorted({o for _, o in self._where.values()})
        sel_w = self.address_lines_width if predecoded_writes else 0
        super().__init__({"bus": In(CSRSignature(addr_width, sel_w)),
                          **_members(regmap, external, self.ram_only, self.zero_flags),
                          **ram_rd})

    @staticmethod
    def readback_addr_width(regmap: RegisterMap) -> int:
        """Word-address bits of the read-back RAM (and of ``ram_rd<k>.addr``)."""
        words = [r.offset // 4 for r in regmap if _mirrorable(r)]
        words += [w.hi.offset // 4 for w in regmap.wide.values() if w.access is Access.R]
        return max(words, default=0).bit_length() or 1

    @property
    def address_lines_width(self) -> int:
        """Width of :meth:`address_lines` (``bus.w_sel`` with ``predecoded_writes``)."""
        return len(self._blocks) + len(self._offsets)

    def address_lines(self, addr: Value) -> Value:
        """The decoded lines of word address ``addr``, as ``bus.w_sel`` carries them: one per
        address block in use (the global block, each axis), then one per offset in use."""
        offset, block = addr[:self._nb], addr[self._nb:]
        blk = [block == b if len(block) else Const(1, 1) for b in self._blocks]
        return Cat(*blk, *(offset == o for o in self._offsets))

    def encode_address_lines(self, word_addr: int) -> int:
        """:meth:`address_lines` of a constant address, as an integer (for testbenches)."""
        block, offset = divmod(word_addr, 1 << self._nb)
        lines = [int(block == b) for b in self._blocks] + [int(offset == o)
                                                           for o in self._offsets]
        return sum(bit << i for i, bit in enumerate(lines))

    def port(self, name: str) -> object:
        """The port group of register (or 64-bit pair) ``name``, e.g. ``port("AXIS0_POS")``."""
        return getattr(self, name.lower())

    def elaborate(self, platform: object) -> Module:
        m = Module()
        bus = self.bus
        regs = list(self.regmap)

        # Holding registers of the 64-bit pairs; with the read-back RAM, the read-only pairs'
        # shadows are RAM words (see _readback_ram).
        shadow_hi: dict[str, Signal] = {}
        pending_lo: dict[str, Signal] = {}
        ram_pairs = [w for w in self.regmap.wide.values()
                     if self.readback_ram and w.access is Access.R]
        for wide in self.regmap.wide.values():
            name = wide.name.lower()
            if wide.access is not Access.R:
                pending_lo[wide.name] = Signal(32, init=wide.lo.reset, name=f"{name}_pending_lo")
            elif wide not in ram_pairs:
                shadow_hi[wide.name] = Signal(32, init=wide.hi.reset & 0xFFFF_FFFF,
                                              name=f"{name}_shadow_hi")

        # --- address decode --------------------------------------------------------------
        # Shared, not one comparator per register: the word address splits into a block
        # (the global block, one per axis) and an offset inside it, each decoded once to
        # one-hot; a register's select is then one AND of the two. Reads and writes have their
        # own address and decoder (see CSRSignature).
        where = self._where  # (block, offset) per register

        def decoder(lines: Value, kind: str) -> tuple[dict[str, Signal],
                                                      Callable[[Iterable[str]], Value],
                                                      dict[int, Signal], dict[int, Signal]]:
            blk_hot = {b: Signal(name=f"{kind}_block_is_{b}") for b in self._blocks}
            off_hot = {o: Signal(name=f"{kind}_off_is_{o}") for o in self._offsets}
            hot = list(blk_hot.values()) + list(off_hot.values())
            m.d.comb += [h.eq(lines[i]) for i, h in enumerate(hot)]
            sel = {r.name: Signal(name=f"{r.name.lower()}_{kind}_sel") for r in regs}
            for name, (b, o) in where.items():
                m.d.comb += sel[name].eq(blk_hot[b] & off_hot[o])

            def any_of(names: Iterable[str]) -> Value:
                # The address is one of these registers: per block an OR of offset lines
                # (the axis blocks share theirs), not an OR of every register's select.
                offs: dict[int, set[int]] = {}
                for name in names:
                    offs.setdefault(where[name][0], set()).add(where[name][1])
                return Cat(*(blk_hot[b] & Cat(*(off_hot[o] for o in sorted(os))).any()
                             for b, os in sorted(offs.items()))).any()

            return sel, any_of, blk_hot, off_hot

        sel, any_of, r_blk_hot, r_off_hot = decoder(self.address_lines(bus.addr), "r")
        w_lines = bus.w_sel if self.predecoded_writes else self.address_lines(bus.w_addr)
        sel_w, any_w, _, _ = decoder(w_lines, "w")

        mapped, writable = Signal(), Signal()
        m.d.comb += [mapped.eq(any_of(where)),
                     writable.eq(any_w(r.name for r in regs if r.writable))]
        wd = Signal(32)  # the written data with disabled bytes zeroed (strobes, W1C clears)
        m.d.comb += wd.eq(bus.w_data & Cat(*(bus.w_mask[i].replicate(8) for i in range(4))))

        # --- reads -----------------------------------------------------------------------
        # One AND-OR per data bit over only the registers that have a non-constant bit there
        # (unused bits and strobe fields cost nothing), in two halves: per address block
        # (global, each axis) an AND-OR over the offset lines, registered on r_stb with the
        # block's line; after the registers, the OR over the blocks. So the data is valid the
        # cycle after r_stb and holds, and the address decoding and the wide OR do not share
        # a clock cycle. An unmapped address selects nothing: reads 0. Registers of
        # whole-byte RW fields and the read-only pairs' high halves read back from a RAM
        # instead (_readback_ram).
        mirror = [reg for reg in regs if self.readback_ram and _mirrorable(reg)]
        held = [w.hi for w in ram_pairs]
        written = {reg.name: Signal(name=f"{reg.name.lower()}_written")
                   for reg in mirror + held}
        terms: dict[int, list[list[object]]] = {}  # per block, per bit
        for reg in regs:
            if reg.name in written:  # not written since reset: the reset value, a constant
                ones = _reset_word(reg)
                bits = [(i, ~written[reg.name]) for i in range(32) if ones >> i & 1]
            else:
                bits = self._read_bits(reg, shadow_hi)
            b, o = where[reg.name]
            block_terms = terms.setdefault(b, [[] for _ in range(32)])
            for bit, value in bits:
                block_terms[bit].append(r_off_hot[o] & value)
        r_word = Signal(32)  # the registered halves, ORed
        halves = []
        for b, block_terms in sorted(terms.items()):
            part = Signal(32, name=f"r_block{b}")
            hot = Signal(name=f"r_block{b}_hot")
            with m.If(bus.r_stb):
                m.d.sync += [hot.eq(r_blk_hot[b]),
                             part.eq(Cat(*(Cat(*t).any() if t else Const(0, 1)
                                           for t in block_terms)))]
            halves.append(part & hot.replicate(32))
        m.d.comb += r_word.eq(_or_all(halves))
        with m.If(bus.r_stb):
            m.d.sync += bus.r_err.eq(~mapped)
        if mirror or held:
            self._readback_ram(m, mirror, ram_pairs, (sel, sel_w), (any_of, any_w), written,
                               r_word)
        else:
            m.d.comb += bus.r_data.eq(r_word)
        for wide in self.regmap.wide.values():
            if wide.name in shadow_hi:  # reading LO latches HI: an atomic 64-bit read
                with m.If(bus.r_stb & sel[wide.lo.name]):
                    m.d.sync += shadow_hi[wide.name].eq(self.port(wide.name).value[32:])

        # --- writes ----------------------------------------------------------------------
        tests: dict[tuple[int, int], Signal] = {}

        def byte_zero(k: int, bits: int) -> Signal:  # bus byte k's bits ``bits`` are all 0
            if (k, bits) not in tests:
                tests[k, bits] = Signal(name=f"w_byte{k}_zero_{bits:02x}")
                m.d.comb += tests[k, bits].eq((bus.w_data[8 * k:8 * k + 8] & bits) == 0)
            return tests[k, bits]

        with m.If(bus.w_stb):
            m.d.sync += bus.w_err.eq(~writable)
        for reg in regs:
            hit = Signal(name=f"{reg.name.lower()}_w_hit")
            m.d.comb += hit.eq(bus.w_stb & sel_w[reg.name])
            if reg.name in self.ram_only:  # stored in the read-back RAM only
                continue
            self._write_rw(m, reg, hit, pending_lo)
            if reg.wide is None:
                self._strobes_and_flags(m, reg, hit, wd)
            if reg.name in self.zero_flags:
                self._zero_flag(m, reg, hit, byte_zero)
        return m

    def _zero_flag(self, m: Module, reg: Register, hit: Signal,
                   byte_zero: Callable[[int, int], Value]) -> None:
        """``zero``: one flag per byte lane the fields cover, each set by a write of that lane
        to whether its bits are 0 (the test of the bus byte, shared), ANDed."""
        lanes = []
        for k in range(4):
            bits = _lane_bits(reg, k)
            if not bits:
                continue
            flag = Signal(name=f"{reg.name.lower()}_zero{k}",
                          init=int(_reset_word(reg) >> (8 * k) & bits == 0))
            test = byte_zero(k, bits)  # (made here, outside the If: a comb assignment)
            with m.If(hit & self.bus.w_mask[k]):
                m.d.sync += flag.eq(test)
            lanes.append(flag)
        m.d.comb += self.port(reg.name).zero.eq(Cat(*lanes).all())

    def _readback_ram(
        self, m: Module, mirror: list[Register], pairs: list[WideValue],
        sels: tuple[dict[str, Signal], dict[str, Signal]],
        anys: tuple[Callable[[Iterable[str]], Value], Callable[[Iterable[str]], Value]],
        written: dict[str, Signal], r_word: Signal,
    ) -> None:
        """A RAM for reads: no 32-bit read mux for the whole-byte RW registers, no shadows.

        The flip-flops stay the RW registers' storage (they drive the fabric), except for the
        ``ram_only`` registers, which have none and reach the fabric through the ``ram_rd<k>``
        copies of this RAM; every write to them also goes to the RAM, whose synchronous read
        port (enabled by ``r_stb``) has the same timing as ``r_data``. The RAM is not reset,
        so each register has a ``written`` flag (cleared by reset): until its first write the
        register reads its reset value from the read mux, and that first write fills every
        byte of the RAM word, the disabled ones with the reset value, so RAM and flip-flops
        agree from then on.

        A read-only pair's shadow is its ``_HI`` word in the RAM: a read of ``_LO`` writes the
        fabric's high half there (the bus writes nothing in that cycle: ``_LO`` is read-only),
        and ``written`` of ``_HI`` tells the shadow's reset value apart until then.
        """
        bus = self.bus
        (sel, sel_w), (any_of, any_w) = sels, anys  # read side, write side
        held = [w.hi for w in pairs]
        words = {reg.name: reg.offset // 4 for reg in mirror + held}
        abits = max(words.values()).bit_length() or 1
        was_written, hit_lane, ram_valid, latch = Signal(), Signal(4), Signal(), Signal()
        w_was_written = Signal()  # the same for the write address
        m.d.comb += [
            was_written.eq(Cat(*(sel[r.name] & written[r.name] for r in mirror + held)).any()),
            w_was_written.eq(Cat(*(sel_w[r.name] & written[r.name] for r in mirror)).any()),
            latch.eq(bus.r_stb & any_of(w.lo.name for w in pairs)),
        ]
        for reg in mirror:
            with m.If(bus.w_stb & sel_w[reg.name]):
                m.d.sync += written[reg.name].eq(1)
        for w in pairs:
            with m.If(bus.r_stb & sel[w.lo.name]):
                m.d.sync += written[w.hi.name].eq(1)
        lanes = [any_w(r.name for r in mirror if _lane_bits(r, k)) for k in range(4)]
        reset_one = [any_w(r.name for r in mirror if _reset_word(r) >> i & 1) for i in range(32)]
        bus_data = Cat(*(Mux(bus.w_mask[i // 8], bus.w_data[i], reset_one[i])
                         for i in range(32)))
        shadow_addr = Cat(*(any_of(w.lo.name for w in pairs if words[w.hi.name] >> j & 1)
                            for j in range(abits)))
        shadow_data = Cat(*(Cat(*(sel[w.lo.name] & self.port(w.name).value[32 + i]
                                  for w in pairs)).any() for i in range(32)))
        m.d.comb += hit_lane.eq(Cat(*(bus.w_stb & lanes[k] & (bus.w_mask[k] | ~w_was_written)
                                      for k in range(4))))
        ports = [getattr(self, f"ram_rd{k}") for k in range(self.ram_read_ports)]
        # a fabric port reads 0 for a word not written since reset (or no RAM-only register's)
        ons = [Signal(name=f"ram_rd{k}_on") for k in range(self.ram_read_ports)]
        m.d.comb += [on.eq(Cat(*((port.addr == words[n]) & written[n]
                                 for n in sorted(regs))).any())
                     for on, port, regs in zip(ons, ports, self.ram_read_regs, strict=True)]
        write = (bus.w_addr[:abits], bus_data, hit_lane)
        shadow = (shadow_addr, shadow_data, latch)
        if self.early_ram_writes:
            rd_bus, rd_fabric = self._readback_early(m, abits, write, shadow, ports)
        else:
            rd_bus, rd_fabric = self._readback_late(m, abits, write, shadow, ports)
        with m.If(bus.r_stb):
            m.d.sync += ram_valid.eq(was_written)
        m.d.comb += bus.r_data.eq(r_word | (rd_bus & ram_valid.replicate(32)))
        for k, (port, on, data) in enumerate(zip(ports, ons, rd_fabric, strict=True)):
            on_q = Signal(name=f"ram_rd{k}_on_q")
            m.d.comb += [port.valid.eq(on_q),
                         port.data.eq(data if k in self.raw_ports else data & on_q.replicate(32))]
            if self.early_ram_writes:
                with m.If(port.en):
                    m.d.sync += on_q.eq(on)
            else:
                m.d.sync += on_q.eq(on)

    def _readback_late(self, m: Module, abits: int, write: tuple, shadow: tuple,
                       ports: list) -> tuple[Value, list[Value]]:
        """The read-back RAM written a cycle after the strobe, every port transparent to it;
        the bus port's data and the fabric ports' (each another copy of the RAM)."""
        bus = self.bus
        (w_addr, w_data, w_lanes), (sh_addr, sh_data, latch) = write, shadow
        m.submodules.readback = mem = Memory(shape=32, depth=1 << abits, init=[])
        wp = mem.write_port(granularity=8)
        # The write reaches the RAM one cycle late (from registers: the bus arbitration and the
        # address decode stay off the RAM's address pins), so the read port is transparent to
        # it: a read in the cycle after a write sees the new value, a read in a write's own
        # cycle the old one, as with flip-flops.
        rp = mem.read_port(transparent_for=(wp,))
        m.d.comb += [rp.addr.eq(bus.addr[:abits]), rp.en.eq(bus.r_stb)]
        # both sources registered and chosen after the registers: the read strobe (late, from
        # the AXI handshake) reaches one flip-flop, not the select of 37 multiplexers
        wp_addr, wp_data = Signal(abits, name="readback_w_addr"), Signal(32, name="readback_w_data")
        latch_q, hit_q = Signal(name="readback_latch"), Signal(4, name="readback_hit")
        sh_addr_q, sh_data_q = Signal(abits, name="shadow_w_addr"), Signal(32, name="shadow_w_data")
        m.d.sync += [latch_q.eq(latch), hit_q.eq(w_lanes), sh_addr_q.eq(sh_addr),
                     wp_addr.eq(w_addr), sh_data_q.eq(sh_data), wp_data.eq(w_data)]
        m.d.comb += [
            wp.addr.eq(Mux(latch_q, sh_addr_q, wp_addr)),
            wp.en.eq(hit_q | latch_q.replicate(4)),
            wp.data.eq(Mux(latch_q, sh_data_q, wp_data)),
        ]
        # the fabric's read ports: copies of the RAM, transparent to its (late) write like the
        # bus's, so a word read in cycle c is the value of c
        fabric = []
        for port in ports:
            fp = mem.read_port(transparent_for=(wp,))
            m.d.comb += fp.addr.eq(port.addr)
            fabric.append(fp.data)
        return rp.data, fabric

    def _readback_early(self, m: Module, abits: int, write: tuple, shadow: tuple,
                        ports: list) -> tuple[Value, list[Value]]:
        """The read-back RAM written in the strobe's cycle, with undefined collisions that are
        never read (``early_ram_writes``); the bus port's data and the fabric ports'."""
        bus = self.bus
        (w_addr, w_data, w_lanes), (sh_addr, sh_data, latch) = write, shadow
        # The bus copy: a bus read never shares a cycle with a bus write (the initiator's rule
        # in this mode), and the shadow a _LO read latches goes to its _HI word, another
        # address, in the read's own cycle (the bus writes nothing then): the read of any
        # later cycle sees every earlier write, as with flip-flops, and no collision is read.
        m.submodules.readback = mem = bram(32, 1 << abits)
        wp = mem.write_port(granularity=8)
        rp = mem.read_port()
        m.d.comb += [
            rp.addr.eq(bus.addr[:abits]), rp.en.eq(bus.r_stb),
            wp.addr.eq(Mux(latch, sh_addr, w_addr)),
            wp.en.eq(w_lanes | latch.replicate(4)),
            wp.data.eq(Mux(latch, sh_data, w_data)),
        ]
        if not ports:
            return read_data(m, rp, wp, "readback"), []
        # The fabric's copy, read only when a port is enabled. A write in a cycle with an
        # enabled read would collide, and must not be seen by it (with flip-flops it takes
        # effect a cycle later): it is held and written in the next cycle, which has neither
        # an enabled read nor another bus write (the preconditions in the class doc), so a
        # read of any later cycle sees it.
        m.submodules.readback_fabric = fmem = bram(32, 1 << abits)
        fwp = fmem.write_port(granularity=8)
        reading = Signal(name="ram_rd_reading")
        held_v = Signal(name="ram_rd_write_held")
        held_addr, held_data = Signal(abits, name="ram_rd_held_addr"), Signal(
            32, name="ram_rd_held_data")
        held_lanes = Signal(4, name="ram_rd_held_lanes")
        m.d.comb += reading.eq(Cat(*(port.en for port in ports)).any())
        m.d.sync += held_v.eq(reading & w_lanes.any())
        with m.If(reading):
            m.d.sync += [held_addr.eq(w_addr), held_data.eq(w_data), held_lanes.eq(w_lanes)]
        m.d.comb += [
            fwp.addr.eq(Mux(held_v, held_addr, w_addr)),
            fwp.en.eq(Mux(held_v, held_lanes, Mux(reading, 0, w_lanes))),
            fwp.data.eq(Mux(held_v, held_data, w_data)),
        ]
        fabric = []
        for k, port in enumerate(ports):
            fp = fmem.read_port()
            m.d.comb += [fp.addr.eq(port.addr), fp.en.eq(port.en)]
            fabric.append(read_data(m, fp, fwp, f"ram_rd{k}"))
        return read_data(m, rp, wp, "readback"), fabric

    def _read_bits(
        self, reg: Register, shadow_hi: dict[str, Signal]
    ) -> list[tuple[int, object]]:
        """(bit, value) of every readable bit of ``reg``'s word; strobe fields read 0."""
        if reg.wide is not None:
            wide = self.regmap.wide[reg.wide]
            value = self.port(reg.wide).value.as_unsigned()
            if wide.access is not Access.R:
                word = value[32 * reg.half:32 * reg.half + 32]
            else:
                word = value[:32] if reg.half == 0 else shadow_hi[reg.wide]
            return [(i, word[i]) for i in range(32)]
        group = self.port(reg.name)
        bits = []
        for f in reg.fields:
            if reg.field_access(f) is Access.WS:
                continue
            v = getattr(group, f.name).as_unsigned()
            bits += [(f.offset + i, v[i]) for i in range(f.width) if f.offset + i < 32]
        return bits

    def _write_rw(
        self, m: Module, reg: Register, hit: Signal, pending_lo: dict[str, Signal]
    ) -> None:
        """RW storage: a flip-flop enable per written byte, no read-modify-write."""
        bus = self.bus

        def store(q: object, lo: int, hi: int, shift: int = 0) -> None:
            # Bits lo..hi-1 of the bus word into q[lo - shift ...], one If per enabled byte.
            for k in range(lo // 8, (hi + 7) // 8):
                a, b = max(lo, 8 * k), min(hi, 8 * k + 8)
                with m.If(hit & bus.w_mask[k]):
                    m.d.sync += q[a - shift:b - shift].eq(bus.w_data[a:b])

        if reg.wide is not None:
            if reg.access is not Access.RW:
                return
            if reg.half == 0:
                store(pending_lo[reg.wide], 0, 32)
            else:
                port = self.port(reg.wide).value
                with m.If(hit):  # HI commits the held LO, whatever its own byte enables
                    m.d.sync += port[:32].eq(pending_lo[reg.wide])
                store(port[32:], 0, 32)
            return
        group = self.port(reg.name)
        for f in reg.fields:
            if reg.field_access(f) is Access.RW:
                store(getattr(group, f.name), f.offset, f.offset + f.width, f.offset)

    def _strobes_and_flags(self, m: Module, reg: Register, hit: Signal, wd: Signal) -> None:
        """Strobes and W1C flags act on every cycle (pulses end, set inputs), not only on hit."""
        group = self.port(reg.name)
        ws = [f for f in reg.fields if reg.field_access(f) is Access.WS]
        w1c = [f for f in reg.fields if reg.field_access(f) is Access.W1C]
        if ws:
            m.d.sync += group.stb.eq(hit & (self.bus.w_mask != 0))
            for f in ws:
                if reg.name in self.bare_strobes:  # the held bus word, read with stb
                    m.d.comb += getattr(group, f.name).eq(wd[f.offset:f.offset + f.width])
                else:
                    m.d.sync += getattr(group, f.name).eq(
                        Mux(hit, wd[f.offset:f.offset + f.width], 0))
        for f in w1c:
            clear = Mux(hit, wd[f.offset:f.offset + f.width], 0)
            m.d.sync += getattr(group, f.name + "_clr").eq(clear)
            if reg.name not in self.external_w1c:
                level = getattr(group, f.name)
                m.d.sync += level.eq((level & ~clear) | getattr(group, f.name + "_set"))


def _or_all(values: list[Value]) -> Value:
    """The bitwise OR of 32-bit ``values``."""
    out = Const(0, 32)
    for v in values:
        out = out | v
    return out
