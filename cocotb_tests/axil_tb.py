"""cocotb tests of the AXI4-Lite slave + CSR bank (wrapper ``AxilBankTop`` in ``test_axil.py``).

Driven by cocotbext-axi's ``AxiLiteMaster`` on the ``s_axil_*`` ports. The wrapper ties the
bank's ``R`` inputs to :func:`tied_word`, runs the ``TICKS`` counter when ``ticks_run`` is high,
takes W1C set pulses on ``set_<reg>`` and counts strobes (``stb_count_<reg>``, last word in
``stb_word_<reg>``). The reference is ``sim.model.regbank.RegBankModel``.

Environment: ``FUZZ_N`` (random transactions, default 2000), ``FUZZ_SEED``.
"""

from __future__ import annotations

import json
import os
import random
import zlib
from itertools import pairwise
from pathlib import Path
from typing import Any

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, Event, RisingEdge, with_timeout
from cocotb.utils import get_sim_time
from cocotbext.axi import AxiLiteBus, AxiLiteMaster
from cocotbext.axi.axil_master import AxiLiteWriteRespCmd

from sim.model.regbank import SLVERR, RegBankModel
from sw.regmap import REGMAP, Access, Register

__all__ = ["TICKS_START", "UNDRIVEN", "tied_word"]

TICKS_START = 0xFFFF_FF00
"""The wrapper's tick counter starts 256 ticks before the low word wraps."""
UNDRIVEN = ("ID", "VERSION", "CONFIG", "CLK_HZ", "TICKS_LO", "TICKS_HI")
"""R registers the wrapper leaves at their init value (or drives from its counter)."""
CLK_NS = 10


def r_mask(reg: Register) -> int:
    return sum(f.mask for f in reg.fields if reg.field_access(f) is Access.R)


def tied_word(name: str) -> int:
    """The word the wrapper drives on the R fields of register ``name`` (a fixed hash)."""
    reg = REGMAP.by_name(name)
    if name in UNDRIVEN:
        return reg.reset
    return zlib.crc32(name.encode()) & r_mask(reg)


UNMAPPED = (0x070, 0x0FC, 0x14C, 0x17C, 0x2CC, 0x3FC, 0xFFC)
STROBE_REGS = [r for r in REGMAP if any(r.field_access(f) is Access.WS for f in r.fields)]
W1C_REGS = [r for r in REGMAP if any(r.field_access(f) is Access.W1C for f in r.fields)]


class TB:
    """Clock, reset, the AXI master, the model and the strobe scoreboard."""

    def __init__(self, dut: Any) -> None:
        self.dut = dut
        self.model = RegBankModel()
        for reg in REGMAP:
            if reg.name not in UNDRIVEN and r_mask(reg):
                self.model.drive(reg.name, tied_word(reg.name))
        self.model.drive_wide("TICKS", TICKS_START)
        self.axi = AxiLiteMaster(AxiLiteBus.from_prefix(dut, "s_axil"), dut.clk, dut.rst)
        cocotb.start_soon(Clock(dut.clk, CLK_NS, unit="ns").start())

    async def reset(self) -> None:
        self.dut.ticks_run.value = 0
        for reg in W1C_REGS:
            getattr(self.dut, f"set_{reg.name.lower()}").value = 0
        self.dut.rst.value = 1
        await ClockCycles(self.dut.clk, 3)
        self.dut.rst.value = 0
        await ClockCycles(self.dut.clk, 2)

    # --- transactions (each bounded by a timeout: a lock-up fails the test) -------------

    async def read(self, addr: int) -> tuple[int, bool]:
        resp = await with_timeout(self.axi.read(addr, 4), 2000, "ns")
        return int.from_bytes(resp.data, "little"), resp.resp == 0

    async def write(self, addr: int, value: int) -> bool:
        resp = await with_timeout(self.axi.write(addr, value.to_bytes(4, "little")), 2000, "ns")
        return resp.resp == 0

    async def write_raw(self, addr: int, value: int, strobe: int, w_delay: int = 0,
                        aw_delay: int = 0) -> bool:
        """A single-beat write with any WSTRB and AW / W offset by the given clock cycles.

        ``AxiLiteMaster.write`` only makes contiguous strobes, so this drives its channels
        directly (cocotbext-axi 0.1.28 internals: the response queue and in-flight count).
        """
        wif = self.axi.write_if
        event = Event()
        wif.in_flight_operations += 1
        wif._idle.clear()
        await wif.int_write_resp_command_queue.put(AxiLiteWriteRespCmd(addr, 4, 1, 0, event))
        aw = wif.aw_channel._transaction_obj()
        aw.awaddr, aw.awprot = addr, 0
        w = wif.w_channel._transaction_obj()
        w.wdata, w.wstrb = value, strobe

        async def send(channel: Any, beat: Any, delay: int) -> None:
            if delay:
                await ClockCycles(self.dut.clk, delay)
            await channel.send(beat)

        cocotb.start_soon(send(wif.aw_channel, aw, aw_delay))
        cocotb.start_soon(send(wif.w_channel, w, w_delay))
        await with_timeout(event.wait(), 2000, "ns")
        return event.data.resp == 0

    async def pulse_set(self, reg: str, bits: int) -> None:
        """One-cycle W1C set pulse from the fabric side."""
        port = getattr(self.dut, f"set_{reg.lower()}")
        await RisingEdge(self.dut.clk)
        port.value = bits
        await RisingEdge(self.dut.clk)
        port.value = 0
        self.model.raise_flags(reg, bits)

    async def strobe_state(self) -> dict[str, tuple[int, int]]:
        """Strobe counters one clock after the last response (they count a cycle later)."""
        await RisingEdge(self.dut.clk)
        return {r.name: (int(getattr(self.dut, f"stb_count_{r.name.lower()}").value),
                         int(getattr(self.dut, f"stb_word_{r.name.lower()}").value))
                for r in STROBE_REGS}

    def model_strobes(self) -> dict[str, tuple[int, int]]:
        state = {r.name: (0, 0) for r in STROBE_REGS}
        for name, word in self.model.strobes:
            state[name] = ((state[name][0] + 1) & 0xFFFF, word)
        return state

    async def snapshot(self) -> dict[str, int]:
        """Every register read once (RW / W1C / R values; TICKS frozen)."""
        return {r.name: (await self.read(r.offset))[0] for r in REGMAP}


def expected_reset(reg: Register) -> int:
    ws = sum(f.mask for f in reg.fields if reg.field_access(f) is Access.WS)
    word = (reg.reset & ~r_mask(reg)) | (tied_word(reg.name) & r_mask(reg))
    if reg.name == "TICKS_LO":
        word = TICKS_START & 0xFFFF_FFFF
    if reg.name == "TICKS_HI":
        word = TICKS_START >> 32
    return word & ~ws


def save(name: str, figures: dict[str, Any]) -> None:
    Path(f"{name}.json").write_text(json.dumps(figures, indent=1))


@cocotb.test()
async def reset_values(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    wrong = []
    for reg in REGMAP:
        data, ok = await tb.read(reg.offset)
        if not ok or data != expected_reset(reg):
            wrong.append(f"{reg.name}: 0x{data:08x} ok={ok}, expected 0x{expected_reset(reg):08x}")
    assert not wrong, "\n".join(wrong)
    assert (await tb.read(0))[0] == 0x504B4D43


@cocotb.test()
async def unmapped_and_read_only_answer_slverr(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    before, strobes = await tb.snapshot(), (await tb.strobe_state())
    for addr in UNMAPPED:
        data, ok = await tb.read(addr)
        assert not ok and data == 0, f"read 0x{addr:03x}: ok={ok}, data 0x{data:x}"
        assert not await tb.write(addr, 0xFFFF_FFFF), f"write 0x{addr:03x} answered OKAY"
    for reg in REGMAP:
        if not reg.writable:
            assert not await tb.write(reg.offset, 0xA5A5_A5A5), f"write {reg.name} OKAY"
        else:
            assert reg.access is not Access.R
    after = await tb.snapshot()
    diff = {n: (hex(before[n]), hex(after[n])) for n in before if before[n] != after[n]}
    assert not diff, f"refused writes changed registers: {diff}"
    assert (await tb.strobe_state()) == strobes, "a refused write fired a strobe"


@cocotb.test()
async def access_kinds(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    rng = random.Random(3)
    for reg in REGMAP:  # RW: every register keeps exactly its RW bits
        if reg.access is not Access.RW:
            continue
        value = rng.getrandbits(32)
        assert await tb.write(reg.offset, value), reg.name
        tb.model.write_word(reg.offset, value)
        if reg.wide is not None and reg.half == 0:
            continue  # read back after HI commits (checked below)
        data, _ = await tb.read(reg.offset)
        rw = sum(f.mask for f in reg.fields)
        want = value & rw
        assert data == want, f"{reg.name}: read 0x{data:08x}, wrote 0x{value:08x}"
    for reg in REGMAP:
        data, _ = await tb.read(reg.offset)
        want, _ = tb.model.read_word(reg.offset)
        assert data == want, f"{reg.name}: 0x{data:08x}, model 0x{want:08x}"
    # W1C: set from the fabric, clear by writing 1, 0 leaves the bit.
    fault = REGMAP.by_name("FAULT")
    await tb.pulse_set("FAULT", 0b1_0000_0101)
    assert (await tb.read(fault.offset))[0] == 0b1_0000_0101
    assert await tb.write(fault.offset, 0b100)
    assert (await tb.read(fault.offset))[0] == 0b1_0000_0001
    assert await tb.write(fault.offset, 0xFFFF_FFFF)
    assert (await tb.read(fault.offset))[0] == 0
    # Strobes: one pulse per write carrying the value, reads 0.
    ctrl = REGMAP.by_name("CTRL")
    before = (await tb.strobe_state())["CTRL"][0]
    assert await tb.write(ctrl.offset, ctrl.pack(start=1, abort=1))
    assert await tb.write(ctrl.offset, 0)
    count, word = (await tb.strobe_state())["CTRL"]
    assert count == before + 2 and word == 0, f"CTRL strobes {count - before}, last 0x{word:x}"
    assert (await tb.read(ctrl.offset)) == (0, True)
    seg = REGMAP.by_name("SEG_DATA")
    assert await tb.write(seg.offset, 0xCAFE_F00D)
    assert (await tb.strobe_state())["SEG_DATA"][1] == 0xCAFE_F00D


@cocotb.test()
async def wstrb_partial_writes_and_channel_order(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    addr = REGMAP.by_name("WDT_PERIOD").offset
    assert await tb.write(addr, 0x1122_3344)
    resp = await tb.axi.write(addr + 1, b"\xbb\xcc")  # contiguous: WSTRB 0b0110
    assert resp.resp == 0
    assert (await tb.read(addr))[0] == 0x11CC_BB44, hex((await tb.read(addr))[0])
    assert await tb.write_raw(addr, 0xAA00_00DD, 0b1001)
    assert (await tb.read(addr))[0] == 0xAACC_BBDD, hex((await tb.read(addr))[0])
    assert await tb.write_raw(addr, 0xFFFF_FFFF, 0b0000)
    assert (await tb.read(addr))[0] == 0xAACC_BBDD, "WSTRB 0 changed the register"
    seg = REGMAP.by_name("SEG_DATA").offset
    n0 = (await tb.strobe_state())["SEG_DATA"][0]
    assert await tb.write_raw(seg, 0x1234_5678, 0b0100)
    seen = (await tb.strobe_state())["SEG_DATA"]
    assert seen == (n0 + 1, 0x0034_0000), f"SEG_DATA strobes {seen}, expected {n0 + 1}, 0x340000"
    assert await tb.write_raw(seg, 0x1234_5678, 0b0000)
    assert (await tb.strobe_state())["SEG_DATA"][0] == n0 + 1, "strobe fired with WSTRB 0"
    # AW and W in either order, with gaps.
    assert await tb.write_raw(addr, 0x0000_0001, 0xF, w_delay=5)
    assert (await tb.read(addr))[0] == 1
    assert await tb.write_raw(addr, 0x0000_0002, 0xF, aw_delay=7)
    assert (await tb.read(addr))[0] == 2
    assert not await tb.write_raw(0x0FC, 1, 0xF, aw_delay=3), "unmapped write OKAY"


@cocotb.test()
async def wide_reads_are_atomic(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    dut.ticks_run.value = 1  # counter runs from 2**32 - 256: its low word wraps soon
    lo, hi = REGMAP.by_name("TICKS_LO").offset, REGMAP.by_name("TICKS_HI").offset
    values = []
    for _ in range(120):
        lo_word, _ = await tb.read(lo)
        await ClockCycles(dut.clk, 1)
        hi_word, _ = await tb.read(hi)
        values.append(hi_word << 32 | lo_word)
    dut.ticks_run.value = 0
    steps = [b - a for a, b in pairwise(values)]
    assert values[0] < 1 << 32 <= values[-1], f"the test must cross the wrap: {values[::40]}"
    assert all(0 < s < 64 for s in steps), f"torn 64-bit read: steps {sorted(set(steps))}"


@cocotb.test()
async def back_to_back_throughput(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    n = 256
    addr = REGMAP.by_name("WDT_PERIOD").offset
    t0 = get_sim_time("ns")
    events = [tb.axi.init_write(addr, i.to_bytes(4, "little")) for i in range(n)]
    for e in events:
        await with_timeout(e.wait(), 20, "us")
    t_write = (get_sim_time("ns") - t0) / CLK_NS
    assert all(e.data.resp == 0 for e in events)
    t0 = get_sim_time("ns")
    events = [tb.axi.init_read(addr, 4) for _ in range(n)]
    for e in events:
        await with_timeout(e.wait(), 20, "us")
    t_read = (get_sim_time("ns") - t0) / CLK_NS
    assert int.from_bytes(events[-1].data.data, "little") == n - 1
    figures = {"transactions": n, "write_cycles": t_write, "read_cycles": t_read,
               "cycles_per_write": t_write / n, "cycles_per_read": t_read / n}
    save("throughput", figures)
    dut._log.info("back-to-back: %s", figures)
    if os.environ.get("AXIL_FULL_RATE", "1") == "1":
        assert t_write / n < 1.1 and t_read / n < 1.1, f"not full rate: {figures}"
    else:  # one-entry buffers: a beat every second cycle, and no slower
        assert 1.9 < t_write / n < 2.1 and 1.9 < t_read / n < 2.1, f"not half rate: {figures}"


def _pauses(rng: random.Random, p: float):
    """An endless pause pattern for a cocotbext-axi channel: bursts of stalls, then runs."""
    while True:
        stall = rng.random() < p
        for _ in range(rng.randint(1, 6)):
            yield stall


@cocotb.test()
async def backpressure_on_every_channel(dut: Any) -> None:
    """Random stalls on all five channels (valid held back on AW / W / AR, ready held low on
    B / R) with writes and reads in flight together, mapped and unmapped addresses mixed: every
    response belongs to its own transaction (OKAY / SLVERR by its address), the reads of a
    register being counted up never go back in time, and every register ends as the model
    says."""
    tb = TB(dut)
    await tb.reset()
    rng = random.Random(977)
    w, r = tb.axi.write_if, tb.axi.read_if
    for channel, p in ((w.aw_channel, 0.3), (w.w_channel, 0.4), (w.b_channel, 0.5),
                       (r.ar_channel, 0.3), (r.r_channel, 0.5)):
        channel.set_pause_generator(_pauses(rng, p))
    counter = REGMAP.by_name("WDT_PERIOD").offset
    plain = [reg for reg in REGMAP if reg.access is Access.RW and reg.wide is None
             and reg.name != "WDT_PERIOD"][:6]
    n = 300
    writes, reads, expect_w, expect_r = [], [], [], []
    value = 0
    for _ in range(n):
        kind = rng.random()
        if kind < 0.4:
            value += 1
            writes.append(tb.axi.init_write(counter, value.to_bytes(4, "little")))
            expect_w.append(True)
        elif kind < 0.6:
            reg = rng.choice(plain)
            word = rng.getrandbits(32)
            writes.append(tb.axi.init_write(reg.offset, word.to_bytes(4, "little")))
            tb.model.write_word(reg.offset, word)
            expect_w.append(True)
        elif kind < 0.7:
            writes.append(tb.axi.init_write(rng.choice(UNMAPPED), bytes(4)))
            expect_w.append(False)
        elif kind < 0.9:
            reads.append(tb.axi.init_read(counter, 4))
            expect_r.append(True)
        else:
            reads.append(tb.axi.init_read(rng.choice(UNMAPPED), 4))
            expect_r.append(False)
    for e in writes + reads:
        await with_timeout(e.wait(), 200, "us")
    for channel in (w.aw_channel, w.w_channel, w.b_channel, r.ar_channel, r.r_channel):
        channel.clear_pause_generator()
        channel.pause = False  # clearing keeps the last value

    def wrong(got: list[bool], want: list[bool]) -> list[int]:
        return [i for i, (a, b) in enumerate(zip(got, want, strict=True)) if a != b][:5]

    got_w = [e.data.resp == 0 for e in writes]
    got_r = [e.data.resp == 0 for e in reads]
    assert got_w == expect_w, f"write responses not their own at {wrong(got_w, expect_w)}"
    assert got_r == expect_r, f"read responses not their own at {wrong(got_r, expect_r)}"
    seen = [int.from_bytes(e.data.data, "little") for e, ok in zip(reads, expect_r, strict=True)
            if ok]
    assert all(a <= b for a, b in pairwise(seen)) and seen[-1] <= value, seen
    unmapped = [int.from_bytes(e.data.data, "little") for e, ok in
                zip(reads, expect_r, strict=True) if not ok]
    assert not any(unmapped), f"unmapped reads returned data: {unmapped[:5]}"
    assert (await tb.read(counter))[0] == value
    for reg in plain:
        assert (await tb.read(reg.offset))[0] == tb.model.read_word(reg.offset)[0], reg.name
    dut._log.info("backpressure: %d writes, %d reads, %d counter values seen",
                  len(writes), len(reads), len(set(seen)))


@cocotb.test()
async def concurrent_reads_and_writes(dut: Any) -> None:
    """Read and write streams at once share the CSR bus: both progress, reads see the writes
    in order (never a value older than one already seen)."""
    tb = TB(dut)
    await tb.reset()
    n = 128
    addr = REGMAP.by_name("WDT_PERIOD").offset
    t0 = get_sim_time("ns")
    writes = [tb.axi.init_write(addr, (i + 1).to_bytes(4, "little")) for i in range(n)]
    reads = [tb.axi.init_read(addr, 4) for _ in range(n)]
    for e in writes + reads:
        await with_timeout(e.wait(), 20, "us")
    cycles = (get_sim_time("ns") - t0) / CLK_NS
    seen = [int.from_bytes(e.data.data, "little") for e in reads]
    assert all(e.data.resp == 0 for e in writes) and all(e.data.resp == 0 for e in reads)
    assert all(a <= b for a, b in pairwise(seen)), f"a read went back in time: {seen}"
    assert 0 < seen[0] and seen[-1] <= n, seen
    assert (await tb.read(addr))[0] == n
    figures = {"writes": n, "reads": n, "cycles": cycles,
               "cycles_per_transaction": cycles / (2 * n), "first_read": seen[0],
               "last_read": seen[-1]}
    save("concurrent", figures)
    dut._log.info("concurrent: %s", figures)
    assert cycles / (2 * n) < 1.1, f"shared CSR bus below one transaction per cycle: {figures}"


@cocotb.test()
async def random_fuzz_against_model(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    n_target = int(os.environ.get("FUZZ_N", "2000"))
    rng = random.Random(int(os.environ.get("FUZZ_SEED", "1")))
    mapped = [r.offset for r in REGMAP]
    # Half the mapped picks go to the registers with the most behaviour (W1C, strobes, pairs).
    focus = [REGMAP.by_name(n).offset for n in (
        "FAULT", "MATERIAL_EVENT", "CTRL", "SEG_DATA", "WDT_KICK", "TICKS_LO", "TICKS_HI",
        "AXIS0_JOG_VEL", "AXIS0_VMAX", "AXIS1_VEL_LO", "AXIS1_VEL_HI", "WDT_PERIOD",
        "AXIS2_STEP_LEN", "AXIS3_AXIS_CTRL", "STATUS")]
    mismatches: list[str] = []
    done = 0

    def addr_pick() -> int:
        u = rng.random()
        if u < 0.4:
            return rng.choice(focus)
        if u < 0.8:
            return rng.choice(mapped)
        if u < 0.9:
            return rng.choice(UNMAPPED)
        return rng.randrange(0, 0x1000, 4)

    while done < n_target:
        kind = rng.random()
        if kind < 0.35:  # burst of back-to-back reads
            addrs = [addr_pick() for _ in range(rng.randint(1, 8))]
            events = [tb.axi.init_read(a, 4) for a in addrs]
            for a, e in zip(addrs, events, strict=True):
                await with_timeout(e.wait(), 20, "us")
                got = (int.from_bytes(e.data.data, "little"), e.data.resp == 0)
                want = tb.model.read_word(a)
                if got != want:
                    mismatches.append(f"#{done} read 0x{a:03x}: {got}, model {want}")
                done += 1
        elif kind < 0.7:  # burst of back-to-back writes, contiguous byte ranges
            ops = []
            for _ in range(rng.randint(1, 8)):
                a, off = addr_pick(), rng.randrange(4)
                length = rng.randint(1, 4 - off)
                data = rng.randbytes(length)
                strobe = ((1 << length) - 1) << off
                word = int.from_bytes(data, "little") << (8 * off)
                ops.append((a, word, strobe, tb.axi.init_write(a + off, data)))
            for a, word, strobe, e in ops:
                await with_timeout(e.wait(), 20, "us")
                want = tb.model.write_word(a, word, strobe)
                if (e.data.resp == 0) != want:
                    mismatches.append(f"#{done} write 0x{a:03x}: resp {e.data.resp}, ok {want}")
                done += 1
        elif kind < 0.85:  # any strobe, AW / W skewed
            a, word, strobe = addr_pick(), rng.getrandbits(32), rng.randrange(16)
            ok = await tb.write_raw(a, word, strobe, rng.choice((0, 0, 1, 3)),
                                    rng.choice((0, 0, 2)))
            if ok != tb.model.write_word(a, word, strobe):
                mismatches.append(f"#{done} raw write 0x{a:03x}: ok {ok}")
            done += 1
        elif kind < 0.95:
            reg = rng.choice(W1C_REGS)
            await tb.pulse_set(reg.name, rng.getrandbits(32))
        else:
            await ClockCycles(dut.clk, rng.randint(1, 20))
        seen = await tb.strobe_state()
        if seen != tb.model_strobes():
            mismatches.append(f"#{done} strobes {seen} model {tb.model_strobes()}")
        if len(mismatches) > 20:
            break
    figures = {"transactions": done, "mismatches": len(mismatches),
               "seed": int(os.environ.get("FUZZ_SEED", "1"))}
    save("fuzz", figures)
    dut._log.info("fuzz: %s", figures)
    assert not mismatches, f"{len(mismatches)} mismatches:\n" + "\n".join(mismatches[:20])
    assert done >= n_target, done
    assert SLVERR == 0b10
