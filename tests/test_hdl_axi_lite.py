"""``hdl.axi_lite.AXI4LiteSlave(full_rate=False)`` in the Amaranth simulator: the CSR bus'
write address, data and mask hold through the cycle after each write strobe, under random
back-to-back AW / W / AR traffic and B / R back-pressure (``CSRBank(bare_strobes=...)`` takes
a strobe register's value from there). The protocol itself is checked by the cocotb tests
(``cocotb_tests/test_axil.py``, both rates)."""

from __future__ import annotations

import random

import pytest
from amaranth.sim import Simulator

from hdl.axi_lite import AXI4LiteSlave


@pytest.mark.parametrize("full_rate", [False, True], ids=["half_rate", "full_rate"])
def test_write_beat_holds_through_the_cycle_after_its_strobe(full_rate: bool) -> None:
    dut = AXI4LiteSlave(12, full_rate=full_rate)
    rng = random.Random(5)
    seen = {"strobes": 0, "changed": 0}

    async def bench(ctx) -> None:
        held = None  # (w_addr, w_data, w_mask) of last cycle's strobe
        for _ in range(4000):
            for ch in ("aw", "w", "ar"):
                if not ctx.get(getattr(dut, f"s_axil_{ch}valid")) or ctx.get(
                        getattr(dut, f"s_axil_{ch}ready")):
                    ctx.set(getattr(dut, f"s_axil_{ch}valid"), rng.random() < 0.9)
                    if ch == "w":
                        ctx.set(dut.s_axil_wdata, rng.getrandbits(32))
                        ctx.set(dut.s_axil_wstrb, rng.getrandbits(4))
                    else:
                        ctx.set(getattr(dut, f"s_axil_{ch}addr"), rng.getrandbits(12))
            ctx.set(dut.s_axil_bready, rng.random() < 0.8)
            ctx.set(dut.s_axil_rready, rng.random() < 0.8)
            now = (ctx.get(dut.csr.w_addr), ctx.get(dut.csr.w_data), ctx.get(dut.csr.w_mask))
            if held is not None:
                seen["changed"] += now != held
                if not full_rate:
                    assert now == held, f"the beat changed after its strobe: {held} -> {now}"
            held = now if ctx.get(dut.csr.w_stb) else None
            seen["strobes"] += ctx.get(dut.csr.w_stb)
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-8)
    sim.add_testbench(bench)
    sim.run()
    assert seen["strobes"] > 800, seen
    if full_rate:  # the skid buffers refill at once: the property is the half-rate slave's
        assert seen["changed"] > 100, seen
