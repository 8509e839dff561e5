"""``hdl.bram``: a collided read is poisoned in simulation, and only there.

A memory with ``no_rw_check`` leaves a read of the word written in the same cycle undefined
(:mod:`hdl.bram`). These tests show that the poison the suite relies on bites: a design that
uses a collided word reads garbage, one that does not is unaffected, and the Verilog that
ships carries the attribute and no poison logic.
"""

from __future__ import annotations

from amaranth import Module
from amaranth.back import verilog
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out
from amaranth.sim import Simulator

from hdl.bram import bram, poison_collisions, poisoned, read_data


class _Ram(wiring.Component):
    """One 8-bit, 4-word memory with a write port and a read port."""

    def __init__(self, undefined: bool = True) -> None:
        self.undefined = undefined
        super().__init__({"w_en": In(1), "w_addr": In(2), "w_data": In(8), "r_addr": In(2),
                          "r_data": Out(8)})

    def elaborate(self, platform) -> Module:
        m = Module()
        m.submodules.mem = mem = bram(8, 4, undefined=self.undefined)
        rp, wp = mem.read_port(), mem.write_port()
        m.d.comb += [wp.en.eq(self.w_en), wp.addr.eq(self.w_addr), wp.data.eq(self.w_data),
                     rp.addr.eq(self.r_addr), self.r_data.eq(read_data(m, rp, wp, "mem"))]
        return m


def _run(dut: _Ram, steps: list[tuple[int, int, int, int]]) -> list[int]:
    """Per step (w_en, w_addr, w_data, r_addr): the read data of the cycle after it."""
    seen: list[int] = []

    async def bench(ctx):
        for w_en, w_addr, w_data, r_addr in steps:
            ctx.set(dut.w_en, w_en)
            ctx.set(dut.w_addr, w_addr)
            ctx.set(dut.w_data, w_data)
            ctx.set(dut.r_addr, r_addr)
            await ctx.tick()
            seen.append(ctx.get(dut.r_data))

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return seen


# write 0x5A to word 1, then read word 1 while writing it again (a collision), then read it
_STEPS = [(1, 1, 0x5A, 0), (1, 1, 0x33, 1), (0, 0, 0, 1), (1, 2, 0x77, 1)]


def test_a_collided_read_is_poisoned_and_the_others_are_not() -> None:
    assert poisoned()  # conftest.py elaborates every test design poisoned
    seen = _run(_Ram(), _STEPS)
    # the collided read (step 2) returns the complement of the old word; the reads before and
    # after (step 3: no write; step 4: a write elsewhere) the stored words
    assert seen[1] == 0x5A ^ 0xFF
    assert seen[2] == 0x33 and seen[3] == 0x33


def test_without_poison_a_collided_read_returns_the_old_word() -> None:
    with poison_collisions(False):
        seen = _run(_Ram(), _STEPS)
    assert seen[1:] == [0x5A, 0x33, 0x33]


def test_an_ordinary_memory_keeps_old_data_and_is_not_poisoned() -> None:
    # undefined=False: no attribute, so Yosys keeps the old-data semantics and so does the
    # simulation, poisoned or not
    assert _run(_Ram(undefined=False), _STEPS)[1:] == [0x5A, 0x33, 0x33]
    text = verilog.convert(_Ram(undefined=False), name="ram", emit_src=False)
    assert "no_rw_check" not in text and "collided" not in text


def test_the_shipped_verilog_has_the_attribute_and_no_poison() -> None:
    with poison_collisions(False):
        shipped = verilog.convert(_Ram(), name="ram", emit_src=False)
    with poison_collisions():
        checked = verilog.convert(_Ram(), name="ram", emit_src=False)
    assert "no_rw_check" in shipped and "collided" not in shipped
    assert "collided" in checked


def test_poisoning_is_undone_after_its_block() -> None:
    with poison_collisions(False):
        assert not poisoned()
        with poison_collisions():
            assert poisoned()
        assert not poisoned()
    assert poisoned()
