"""Bit-exact pure-Python model of the register bank (``hdl.csr.CSRBank`` behind the AXI slave).

Transaction level: one call is one bus transaction; the fabric side is set between calls. The
semantics are those documented in ``sw.regmap``:

- unmapped addresses: reads return 0 with an error, writes change nothing and answer an error;
- ``R``: the value the fabric drives (:meth:`RegBankModel.drive`); writes to a register without
  any writable field answer an error and change nothing;
- ``RW``: stored, read back; partial writes change only the enabled bytes;
- ``W1C``: set by the fabric (:meth:`RegBankModel.raise_flags`), cleared by writing 1 (or,
  for ``external_w1c`` registers, kept by the fabric and only the clear mask reported);
- ``WS``: a write with at least one enabled byte fires the register's strobe with the written
  value (disabled bytes 0); reads return 0; fired strobes go to ``on_strobe`` and ``strobes``;
- 64-bit pairs: reading ``_LO`` latches the ``R`` high half into a shadow that ``_HI`` returns;
  an ``RW`` ``_LO`` write is held until the next ``_HI`` write commits both.

Imports neither amaranth nor cocotb; integers only.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

from sw.bus import BusError
from sw.regmap import REGMAP, Access, Register, RegisterMap

__all__ = ["SLVERR", "RegBankModel", "byte_mask"]

SLVERR = 0b10
"""The AXI response code the slave answers for errors."""

_WORD = 0xFFFF_FFFF


def byte_mask(strobe: int) -> int:
    """32-bit mask of the bytes enabled by a 4-bit write strobe."""
    return sum(0xFF << (8 * i) for i in range(4) if strobe >> i & 1)


@dataclass(frozen=True)
class _Masks:
    r: int
    rw: int
    w1c: int
    ws: int


def _masks(reg: Register) -> _Masks:
    acc = {a: 0 for a in Access}
    for f in reg.fields:
        acc[reg.field_access(f)] |= f.mask
    return _Masks(acc[Access.R], acc[Access.RW], acc[Access.W1C], acc[Access.WS])


class RegBankModel:
    """The register bank's state and its answers to bus transactions.

    Parameters
    ----------
    regmap : RegisterMap
    on_strobe : callable(name, word) or None
        Called for every fired strobe with the register name and the written word (only the
        ``WS`` field bits of the enabled bytes).
    external_w1c : iterable of str
        ``W1C`` registers whose flags live in the fabric (as ``hdl.csr.CSRBank``'s argument):
        reads return the driven bits (:meth:`drive`), writes only report the clear mask.
    on_clear : callable(name, bits) or None
        Called for every write that clears ``W1C`` bits, with the bits written 1 (enabled
        bytes only), whether or not they were set.

    Attributes
    ----------
    strobes : list of (str, int)
        Every fired strobe, in order (clear it when you have consumed it).
    clears : list of (str, int)
        Every non-zero W1C clear mask written, in order.
    """

    def __init__(
        self,
        regmap: RegisterMap = REGMAP,
        on_strobe: Callable[[str, int], None] | None = None,
        external_w1c: Iterable[str] = (),
        on_clear: Callable[[str, int], None] | None = None,
    ) -> None:
        self.regmap = regmap
        self.on_strobe = on_strobe
        self.on_clear = on_clear
        self.external_w1c = frozenset(regmap.by_name(n).name for n in external_w1c)
        self._masks = {r.name: _masks(r) for r in regmap}
        for name in self.external_w1c:  # the fabric's bits are read like R fields
            m = self._masks[name]
            self._masks[name] = _Masks(m.r | m.w1c, m.rw, 0, m.ws)
        self._ext_w1c = {n: _masks(regmap.by_name(n)).w1c for n in self.external_w1c}
        self.strobes: list[tuple[str, int]] = []
        self.clears: list[tuple[str, int]] = []
        self.reset()

    def reset(self) -> None:
        """Every register to its reset word (inputs included), shadows to the HI resets."""
        resets = {r.name: r.reset & _WORD for r in self.regmap}
        self._inputs = dict(resets)
        self._store = dict(resets)
        self.clears.clear()
        self._shadow = {w.name: w.hi.reset & _WORD for w in self.regmap.wide.values()}
        self._pending_lo = {w.name: w.lo.reset & _WORD for w in self.regmap.wide.values()}
        self.strobes.clear()

    # --- fabric side ---------------------------------------------------------------------

    def drive(self, name: str, word: int) -> None:
        """The fabric drives the ``R`` fields of register ``name`` with the bits of ``word``."""
        self._inputs[self.regmap.by_name(name).name] = word & _WORD

    def drive_fields(self, name: str, **values: int) -> None:
        """Like :meth:`drive`, from field values (range-checked)."""
        self.drive(name, self.regmap.by_name(name).pack(**values))

    def drive_wide(self, name: str, value: int) -> None:
        """The fabric drives 64-bit ``R`` quantity ``name`` (e.g. ``"TICKS"``)."""
        wide = self.regmap.wide[name]
        lo, hi = wide.split(value)
        self.drive(wide.lo.name, lo)
        self.drive(wide.hi.name, hi)

    def raise_flags(self, name: str, bits: int) -> None:
        """The fabric sets ``W1C`` bits (a set pulse on those bits)."""
        self._store[name] |= bits & self._masks[name].w1c

    def value(self, name: str) -> int:
        """The word the fabric sees from register ``name`` (``RW`` / ``W1C`` fields)."""
        m = self._masks[name]
        return self._store[name] & (m.rw | m.w1c)

    def field(self, name: str, field: str) -> int:
        """Decoded value of one field as the fabric sees it."""
        return self.regmap.by_name(name).field(field).decode(self.value(name))

    def wide_value(self, name: str) -> int:
        """A 64-bit ``RW`` quantity as the fabric sees it (committed halves)."""
        wide = self.regmap.wide[name]
        return wide.join(self.value(wide.lo.name), self.value(wide.hi.name))

    # --- bus side ------------------------------------------------------------------------

    def read_word(self, addr: int) -> tuple[int, bool]:
        """One read: ``(data, ok)``. ``addr`` is a byte address; its low 2 bits are ignored."""
        reg = self.regmap.at(addr & ~3)
        if reg is None:
            return 0, False
        m = self._masks[reg.name]
        r_word = self._inputs[reg.name]
        if reg.wide is not None and m.r:
            wide = self.regmap.wide[reg.wide]
            if reg.half == 0:
                self._shadow[reg.wide] = self._inputs[wide.hi.name]
            else:
                r_word = self._shadow[reg.wide]
        return (r_word & m.r) | (self._store[reg.name] & (m.rw | m.w1c)), True

    def write_word(self, addr: int, data: int, strobe: int = 0xF) -> bool:
        """One write with a 4-bit byte strobe: ``ok``. Errors change nothing."""
        reg = self.regmap.at(addr & ~3)
        if reg is None or not reg.writable:
            return False
        m = self._masks[reg.name]
        bm = byte_mask(strobe)
        data &= _WORD
        old = self._store[reg.name]
        if reg.wide is not None and m.rw and reg.half == 0:
            pend = self._pending_lo[reg.wide]
            self._pending_lo[reg.wide] = (pend & ~(bm & m.rw)) | (data & bm & m.rw)
        else:
            new = (old & ~(bm & m.rw)) | (data & bm & m.rw)
            if reg.wide is not None and m.rw:
                wide = self.regmap.wide[reg.wide]
                self._store[wide.lo.name] = self._pending_lo[reg.wide]
            new &= ~(data & bm & m.w1c)
            self._store[reg.name] = new
        cleared = data & bm & (m.w1c | self._ext_w1c.get(reg.name, 0))
        if cleared:
            self.clears.append((reg.name, cleared))
            if self.on_clear is not None:
                self.on_clear(reg.name, cleared)
        if m.ws and bm:
            word = data & bm & m.ws
            self.strobes.append((reg.name, word))
            if self.on_strobe is not None:
                self.on_strobe(reg.name, word)
        return True

    async def read(self, addr: int) -> int:
        """:class:`sw.bus.RegisterBus`-style read; an error raises :class:`BusError`."""
        data, ok = self.read_word(addr)
        if not ok:
            raise BusError("read", addr, SLVERR)
        return data

    async def write(self, addr: int, value: int) -> None:
        """:class:`sw.bus.RegisterBus`-style full-word write; an error raises :class:`BusError`."""
        if not self.write_word(addr, value):
            raise BusError("write", addr, SLVERR)
