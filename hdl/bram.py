"""Block RAMs whose read/write collisions are left undefined, and a check that none matters.

A synchronous read port of :class:`amaranth.lib.memory.Memory` that is not transparent returns
the old word when the write port writes the address it reads in the same cycle. The iCE40
SB_RAM40_4K does not promise that, so Yosys builds it around the RAM from logic cells: a
register of the write data and address, a compare and a multiplexer per read bit (about three
cells per bit: 523 logic cells on the 4-axis iCE40 build for the ramp's three memories and the
segment FIFO's, ``python -m sim.synth --target ice40-hx8k`` before and after). A
memory whose collisions are never read does not need them: :func:`bram` gives it Yosys'
``no_rw_check`` attribute, which drops that logic.

That is only sound if no design reads a collided word and uses it. So in simulation every
such word can be made garbage (the read data inverted), and the behaviour tests of a block
show whether it ever uses one: a design elaborated inside ``with poison_collisions():``
(:func:`poisoned` is then true) returns, on every port made through :func:`read_data`, the
complement of the stored word in the cycle after a collision.
Outside it (synthesis, the generated Verilog) :func:`read_data` is the port's data.

The test suite elaborates every design poisoned (``conftest.py``), and so does
:func:`sim.runner.write_verilog` (the Verilog the cocotb tests simulate); ``hdl.build``,
``make verilog`` and ``python -m sim.synth`` do not. A port whose ``en`` is low holds its
word, and a collided word stays poisoned as long as it is held.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from amaranth import Module, Mux, Signal
from amaranth.lib.memory import Memory

__all__ = ["bram", "poison_collisions", "poisoned", "read_data"]

_POISON = [False]


@contextlib.contextmanager
def poison_collisions(enabled: bool = True) -> Iterator[None]:
    """Elaborate the designs made inside this block with collided reads poisoned (or, with
    ``enabled`` false, as they ship)."""
    before = _POISON[0]
    _POISON[0] = bool(enabled)
    try:
        yield
    finally:
        _POISON[0] = before


def poisoned() -> bool:
    """True inside :func:`poison_collisions` (read at elaboration time)."""
    return _POISON[0]


def bram(shape: int, depth: int, *, block: bool = False, undefined: bool = True) -> Memory:
    """A memory with undefined read/write collisions (``block``: ask Yosys for a block RAM
    even when it is small; ``undefined=False``: an ordinary memory, old data on a collision).
    Read it through :func:`read_data`."""
    attrs = {"no_rw_check": True} if undefined else {}
    if block:
        attrs["ram_style"] = "block"
    return Memory(shape=shape, depth=depth, init=[], attrs=attrs)


def read_data(m: Module, read_port, write_port, name: str) -> Signal:
    """The data of ``read_port`` (a synchronous, non-transparent port), poisoned in the cycle
    after ``write_port`` wrote the address it read when :func:`poisoned` (see the module doc).
    """
    if not poisoned() or "no_rw_check" not in read_port.memory.attrs:
        return read_port.data
    hit = Signal(name=f"{name}_collided")  # with the word: held while the port is not enabled
    with m.If(read_port.en):
        m.d.sync += hit.eq(write_port.en.any() & (write_port.addr == read_port.addr))
    data = Signal.like(read_port.data, name=f"{name}_poisoned")
    m.d.comb += data.eq(Mux(hit, ~read_port.data, read_port.data))
    return data
