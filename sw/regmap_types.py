"""Register map data model: access kinds, fields, registers, 64-bit pairs and the validated map.

:class:`Field` (bits of one register, with their encoding), :class:`Register` (a 32-bit word at
a byte offset), :class:`WideValue` (a 64-bit quantity as a ``_LO`` / ``_HI`` pair) and
:class:`RegisterMap` (all registers, checked for consistency on construction). The concrete
map of the motion core, and the bus semantics of each :class:`Access` kind, are in
:mod:`sw.regmap`, which re-exports every name here.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

__all__ = [
    "Access",
    "Field",
    "RegMapError",
    "Register",
    "RegisterMap",
    "WideValue",
]

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class RegMapError(ValueError):
    """The map itself is inconsistent, or a value does not fit a field."""


class Access(enum.Enum):
    R = "R"
    RW = "RW"
    W1C = "W1C"
    WS = "WS"

    @property
    def readable_storage(self) -> bool:
        """Whether a read returns something other than 0 (every kind except ``WS``)."""
        return self is not Access.WS

    @property
    def writable(self) -> bool:
        return self is not Access.R


@dataclass(frozen=True)
class Field:
    """A bit field of a register.

    Parameters
    ----------
    name : str
        Identifier, unique within its register (lower case by convention).
    offset : int
        Lowest bit, 0..31.
    width : int
        Bits, 1..32; ``offset + width <= 32``.
    access : Access or None
        Overrides the register's access kind; ``None`` inherits it.
    reset : int
        Value after reset (for ``R`` fields: the value read while the fabric does not drive it).
        Signed fields take a signed reset value.
    doc : str
        One line for the generated documentation; include the unit.
    signed : bool
        Two's complement; ``pack`` accepts negative values and ``unpack`` returns them.
    enum : mapping of str to int
        Named values of the field, for the documentation and the C header.
    """

    name: str
    offset: int
    width: int
    access: Access | None = None
    reset: int = 0
    doc: str = ""
    signed: bool = False
    enum: Mapping[str, int] = field(default_factory=dict)

    @property
    def mask(self) -> int:
        """Mask of the field in the register word (already shifted)."""
        return ((1 << self.width) - 1) << self.offset

    @property
    def limits(self) -> tuple[int, int]:
        """Smallest and largest value the field holds."""
        if self.signed:
            return -(1 << (self.width - 1)), (1 << (self.width - 1)) - 1
        return 0, (1 << self.width) - 1

    def encode(self, value: int, register: str = "?") -> int:
        """The field's bits for ``value``, shifted into place; range-checked."""
        lo, hi = self.limits
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise RegMapError(
                f"{register}.{self.name} must be an integer in {lo}..{hi}, not {value!r}"
            )
        return (value & ((1 << self.width) - 1)) << self.offset

    def decode(self, word: int) -> int:
        """The field's value in a register word (sign-extended for signed fields)."""
        raw = (word >> self.offset) & ((1 << self.width) - 1)
        if self.signed and raw >> (self.width - 1):
            raw -= 1 << self.width
        return raw


@dataclass(frozen=True)
class WideValue:
    """A 64-bit quantity split over a ``_LO`` / ``_HI`` register pair (see module docstring)."""

    name: str
    lo: Register
    hi: Register
    signed: bool

    @property
    def access(self) -> Access:
        return self.lo.access

    @property
    def reset(self) -> int:
        return self.join(self.lo.reset, self.hi.reset)

    @property
    def limits(self) -> tuple[int, int]:
        return (-(1 << 63), (1 << 63) - 1) if self.signed else (0, (1 << 64) - 1)

    def split(self, value: int) -> tuple[int, int]:
        """``(lo_word, hi_word)`` for ``value``; range-checked."""
        lo, hi = self.limits
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise RegMapError(f"{self.name} must be an integer in {lo}..{hi}, not {value!r}")
        value &= (1 << 64) - 1
        return value & 0xFFFF_FFFF, value >> 32

    def join(self, lo_word: int, hi_word: int) -> int:
        """The value of a pair of register words (signed if the quantity is)."""
        value = (lo_word & 0xFFFF_FFFF) | (hi_word & 0xFFFF_FFFF) << 32
        if self.signed and value >> 63:
            value -= 1 << 64
        return value


@dataclass(frozen=True)
class Register:
    """One 32-bit register.

    Parameters
    ----------
    name : str
        Unique name (upper case), e.g. ``"CTRL"`` or ``"AXIS2_POS"``.
    offset : int
        Byte offset, a multiple of 4.
    access : Access
        Default access kind of the fields.
    fields : tuple of Field
    reset : int or None
        Reset word; ``None`` computes it from the fields' resets (a given one is checked).
    doc : str
    axis : int or None
        Axis index for registers of a per-axis block.
    wide : str or None
        Name of the 64-bit quantity this register is a half of; ``half`` is 0 (LO) or 1 (HI).
    """

    name: str
    offset: int
    access: Access
    fields: tuple[Field, ...]
    reset: int | None = None
    doc: str = ""
    axis: int | None = None
    wide: str | None = None
    half: int = 0

    def __post_init__(self) -> None:
        computed = 0
        for f in self.fields:
            computed |= f.encode(f.reset, self.name)
        if self.reset is None:
            object.__setattr__(self, "reset", computed)
        elif self.reset != computed:
            raise RegMapError(
                f"{self.name}: reset 0x{self.reset:08x} disagrees with its fields' resets "
                f"0x{computed:08x}"
            )

    def field_access(self, f: Field) -> Access:
        return f.access or self.access

    @property
    def writable(self) -> bool:
        """A write changes something (or fires a strobe); otherwise it answers an error."""
        return any(self.field_access(f).writable for f in self.fields)

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(
            f"{self.name} has no field {name!r}; fields: {', '.join(f.name for f in self.fields)}"
        )

    def pack(self, **values: int) -> int:
        """The register word with the given field values; omitted fields are 0."""
        word = 0
        for name, value in values.items():
            word |= self.field(name).encode(value, self.name)
        return word

    def unpack(self, word: int) -> dict[str, int]:
        """Field values of a register word."""
        if isinstance(word, bool) or not isinstance(word, int) or not 0 <= word <= 0xFFFF_FFFF:
            raise RegMapError(
                f"{self.name} word must be an integer in 0..{0xFFFF_FFFF}, not {word!r}"
            )
        return {f.name: f.decode(word) for f in self.fields}


class RegisterMap:
    """All registers of the core, validated on construction.

    Checks: unique names and offsets, word alignment, fields inside 32 bits without overlap,
    resets that fit, ``WS`` fields resetting to 0, wide pairs at consecutive offsets with equal
    access.
    """

    def __init__(self, registers: list[Register], axes: int) -> None:
        self.axes = axes
        self.registers: tuple[Register, ...] = tuple(sorted(registers, key=lambda r: r.offset))
        self._by_name: dict[str, Register] = {}
        self._by_offset: dict[int, Register] = {}
        for r in self.registers:
            self._check(r)
            self._by_name[r.name] = r
            self._by_offset[r.offset] = r
        self.wide: dict[str, WideValue] = {}
        for r in self.registers:
            if r.wide is not None and r.half == 0:
                hi = self._by_offset.get(r.offset + 4)
                if hi is None or hi.wide != r.wide or hi.half != 1 or hi.access != r.access:
                    raise RegMapError(f"{r.name}: its _HI half must follow at 0x{r.offset + 4:03x}")
                self.wide[r.wide] = WideValue(r.wide, r, hi, hi.fields[0].signed)
        for r in self.registers:
            if r.wide is not None and r.wide not in self.wide:
                raise RegMapError(f"{r.name}: half of {r.wide} without its _LO register")

    def _check(self, r: Register) -> None:
        if not _NAME.match(r.name):
            raise RegMapError(f"Register name must be an identifier, not {r.name!r}")
        if r.name in self._by_name:
            raise RegMapError(f"Register name {r.name} is used twice")
        if not isinstance(r.offset, int) or r.offset < 0 or r.offset % 4:
            raise RegMapError(f"{r.name}: offset must be a multiple of 4, not {r.offset!r}")
        if r.offset in self._by_offset:
            other = self._by_offset[r.offset].name
            raise RegMapError(f"{r.name}: offset 0x{r.offset:03x} already used by {other}")
        if not r.fields:
            raise RegMapError(f"{r.name}: a register needs at least one field")
        used = 0
        names: set[str] = set()
        for f in r.fields:
            if not _NAME.match(f.name) or f.name in names:
                raise RegMapError(f"{r.name}: field name {f.name!r} invalid or used twice")
            names.add(f.name)
            if not 1 <= f.width <= 32 or not 0 <= f.offset or f.offset + f.width > 32:
                raise RegMapError(
                    f"{r.name}.{f.name}: bits {f.offset}+{f.width} must lie inside 0..31"
                )
            if used & f.mask:
                raise RegMapError(f"{r.name}.{f.name}: overlaps another field")
            used |= f.mask
            if r.field_access(f) is Access.WS and f.reset != 0:
                raise RegMapError(f"{r.name}.{f.name}: a strobe field must reset to 0")
            for label, value in f.enum.items():
                f.encode(value, f"{r.name}.{f.name}.{label}")

    def __iter__(self) -> Iterator[Register]:
        return iter(self.registers)

    def __len__(self) -> int:
        return len(self.registers)

    def by_name(self, name: str) -> Register:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"No register named {name!r}") from None

    def at(self, offset: int) -> Register | None:
        """The register at byte ``offset`` (word aligned), or ``None`` if unmapped."""
        return self._by_offset.get(offset)

    def axis(self, axis: int, name: str) -> Register:
        """Register ``name`` (without the ``AXISn_`` prefix) of axis ``axis``."""
        if not isinstance(axis, int) or not 0 <= axis < self.axes:
            raise RegMapError(f"Axis must be an integer in 0..{self.axes - 1}, not {axis!r}")
        return self.by_name(f"AXIS{axis}_{name}")

    @property
    def size(self) -> int:
        """Bytes spanned from offset 0 to the end of the last register."""
        return self.registers[-1].offset + 4
