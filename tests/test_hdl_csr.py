# amaranth: UnusedElaboratable=no
"""The CSR bank in Amaranth's simulator: reset values and access semantics, through the CSR bus."""

from __future__ import annotations

import random

import pytest
from amaranth.hdl import ClockDomain, Module, Signal
from amaranth.lib.wiring import In, Out
from amaranth.sim import Simulator

from hdl.csr import CSRBank
from sim.model.regbank import RegBankModel, byte_mask
from sw.regmap import REGMAP, Access, Field, Register, RegisterMap

UNMAPPED = (0x070, 0x0FC, 0x14C, 0x17C, 0x2CC, 0x3FC)  # gaps and beyond the map


class Bus:
    """CSR bus driver: one transaction per call, timing as documented in ``CSRSignature``."""

    def __init__(self, ctx, dut: CSRBank) -> None:
        self.ctx, self.dut = ctx, dut

    async def read(self, addr: int) -> tuple[int, bool]:
        b = self.dut.bus
        self.ctx.set(b.addr, addr >> 2)
        self.ctx.set(b.r_stb, 1)
        await self.ctx.tick()
        self.ctx.set(b.r_stb, 0)
        return self.ctx.get(b.r_data), not self.ctx.get(b.r_err)

    async def write(self, addr: int, data: int, mask: int = 0xF) -> bool:
        b = self.dut.bus
        self.ctx.set(b.w_addr, addr >> 2)
        self.ctx.set(b.w_data, data)
        self.ctx.set(b.w_mask, mask)
        self.ctx.set(b.w_stb, 1)
        await self.ctx.tick()
        self.ctx.set(b.w_stb, 0)
        return not self.ctx.get(b.w_err)


def run(testbench, **kwargs) -> None:
    dut = CSRBank(**kwargs)
    sim = Simulator(dut)
    sim.add_clock(1e-8)

    async def bench(ctx) -> None:
        await testbench(ctx, dut, Bus(ctx, dut))

    sim.add_testbench(bench)
    sim.run()


def readable_reset(name: str) -> int:
    reg = REGMAP.by_name(name)
    ws = sum(f.mask for f in reg.fields if reg.field_access(f) is Access.WS)
    return reg.reset & ~ws


def test_every_register_resets_to_the_map() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        for reg in REGMAP:
            data, ok = await bus.read(reg.offset)
            assert ok, f"{reg.name} read answered an error"
            want = readable_reset(reg.name)
            assert data == want, f"{reg.name}: read 0x{data:08x}, reset is 0x{want:08x}"
        data, _ = await bus.read(0x000)
        assert data == 0x504B4D43, hex(data)
        data, _ = await bus.read(REGMAP.by_name("AXIS3_DIR_HOLD").offset)
        assert data == 20, data

    run(tb)


def test_unmapped_and_read_only_writes_change_nothing_and_answer_error() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        before = {r.name: (await bus.read(r.offset))[0] for r in REGMAP}
        for addr in UNMAPPED:
            data, ok = await bus.read(addr)
            assert not ok and data == 0, f"read 0x{addr:03x}: ok={ok} data=0x{data:x}"
            assert not await bus.write(addr, 0xFFFF_FFFF), f"write 0x{addr:03x} answered OKAY"
        for name in ("ID", "STATUS", "AXIS1_POS", "TICKS_LO", "AXIS2_VEL_HI"):
            assert not await bus.write(REGMAP.by_name(name).offset, 0x5A5A_5A5A), name
        after = {r.name: (await bus.read(r.offset))[0] for r in REGMAP}
        changed = {n: (hex(before[n]), hex(after[n])) for n in before if before[n] != after[n]}
        assert not changed, f"registers changed by refused writes: {changed}"
        ok = await bus.write(REGMAP.by_name("OUTPUTS").offset, 1)
        assert ok, "a good write after errors must answer OKAY"

    run(tb)


def test_rw_fields_store_read_back_and_drive_their_ports() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        assert await bus.write(REGMAP.by_name("AXIS1_STEP_LEN").offset, 0xFFFF_1234)
        data, _ = await bus.read(REGMAP.by_name("AXIS1_STEP_LEN").offset)
        assert data == 0x1234, f"16-bit field kept 0x{data:x}, expected 0x1234"
        assert ctx.get(dut.axis1_step_len.cycles) == 0x1234
        assert ctx.get(dut.axis0_step_len.cycles) == 10, "another axis changed"
        assert await bus.write(REGMAP.by_name("ENABLE").offset, 0xFF)
        assert ctx.get(dut.enable.axes) == 0xF
        assert await bus.write(REGMAP.by_name("WDT_PERIOD").offset, 50_000)
        assert ctx.get(dut.wdt_period.cycles) == 50_000

    run(tb)


def test_partial_writes_change_only_enabled_bytes() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        addr = REGMAP.by_name("WDT_PERIOD").offset
        assert await bus.write(addr, 0x1122_3344)
        assert await bus.write(addr, 0xAABB_CCDD, mask=0b0101)
        data, _ = await bus.read(addr)
        assert data == 0x11BB_33DD, f"0x{data:08x} after strobe 0101, expected 0x11bb33dd"
        assert await bus.write(addr, 0xFFFF_FFFF, mask=0)
        data, _ = await bus.read(addr)
        assert data == 0x11BB_33DD, f"strobe 0 changed the register to 0x{data:08x}"

    run(tb)


def test_w1c_set_by_fabric_cleared_by_one_set_wins() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        addr = REGMAP.by_name("FAULT").offset
        ctx.set(dut.fault.estop_set, 1)
        ctx.set(dut.fault.underrun_set, 1)
        await ctx.tick()
        ctx.set(dut.fault.estop_set, 0)
        ctx.set(dut.fault.underrun_set, 0)
        data, _ = await bus.read(addr)
        assert data == 0b10_0001, f"FAULT 0x{data:x} after setting estop and underrun"
        assert ctx.get(dut.fault.estop) == 1
        assert await bus.write(addr, 0b00_0001)  # clear estop only; 0 bits leave flags
        data, _ = await bus.read(addr)
        assert data == 0b10_0000, f"FAULT 0x{data:x} after clearing estop"
        ctx.set(dut.fault.underrun_set, 1)  # set and clear in the same cycle
        assert await bus.write(addr, 0b10_0000)
        ctx.set(dut.fault.underrun_set, 0)
        data, _ = await bus.read(addr)
        assert data == 0b10_0000, f"set lost against a clear in the same cycle: 0x{data:x}"
        assert await bus.write(addr, 0xFFFF_FFFF)
        data, _ = await bus.read(addr)
        assert data == 0, f"FAULT 0x{data:x} after clearing all"

    run(tb)


def test_strobes_pulse_one_cycle_after_the_write_and_read_zero() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        b = dut.bus
        ctx.set(b.w_addr, REGMAP.by_name("CTRL").offset >> 2)
        ctx.set(b.w_data, 0b0101)
        ctx.set(b.w_mask, 0xF)
        ctx.set(b.w_stb, 1)
        assert ctx.get(dut.ctrl.stb) == 0 and ctx.get(dut.ctrl.start) == 0
        await ctx.tick()
        ctx.set(b.w_stb, 0)
        seen = (ctx.get(dut.ctrl.stb), ctx.get(dut.ctrl.start), ctx.get(dut.ctrl.stop),
                ctx.get(dut.ctrl.abort))
        assert seen == (1, 1, 0, 1), f"(stb, start, stop, abort) = {seen} after writing 0b0101"
        await ctx.tick()
        seen = (ctx.get(dut.ctrl.stb), ctx.get(dut.ctrl.start), ctx.get(dut.ctrl.abort))
        assert seen == (0, 0, 0), f"strobe longer than one cycle: {seen}"
        data, ok = await bus.read(REGMAP.by_name("CTRL").offset)
        assert ok and data == 0, f"CTRL reads 0x{data:x}"
        # SEG_DATA carries its value; a write of 0 still strobes; byte strobes zero the rest.
        assert await bus.write(REGMAP.by_name("SEG_DATA").offset, 0)
        assert (ctx.get(dut.seg_data.stb), ctx.get(dut.seg_data.word)) == (1, 0)
        assert await bus.write(REGMAP.by_name("SEG_DATA").offset, 0xDEAD_BEEF, mask=0b0010)
        got = (ctx.get(dut.seg_data.stb), ctx.get(dut.seg_data.word))
        assert got == (1, 0xBE00), f"(stb, word) = ({got[0]}, 0x{got[1]:x}), expected 0xbe00"
        assert await bus.write(REGMAP.by_name("SEG_DATA").offset, 0xDEAD_BEEF, mask=0)
        assert ctx.get(dut.seg_data.stb) == 0, "strobe fired with no byte enabled"
        assert await bus.write(REGMAP.by_name("AXIS2_AXIS_CTRL").offset, 0b001)
        assert ctx.get(dut.axis2_axis_ctrl.jog_start) == 1
        assert ctx.get(dut.axis1_axis_ctrl.jog_start) == 0

    run(tb)


def test_64_bit_reads_are_atomic() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        lo, hi = REGMAP.by_name("TICKS_LO").offset, REGMAP.by_name("TICKS_HI").offset
        ctx.set(dut.ticks.value, 0x0000_0001_FFFF_FFFF)
        data_lo, _ = await bus.read(lo)
        ctx.set(dut.ticks.value, 0x0000_0002_0000_0000)  # carry into HI between the reads
        data_hi, _ = await bus.read(hi)
        assert (data_hi, data_lo) == (1, 0xFFFF_FFFF), f"torn read: 0x{data_hi:x}_{data_lo:08x}"
        data_lo, _ = await bus.read(lo)
        data_hi, _ = await bus.read(hi)
        assert (data_hi, data_lo) == (2, 0), f"0x{data_hi:x}_{data_lo:08x}"
        ctx.set(dut.axis3_vel.value, -5)
        vlo, _ = await bus.read(REGMAP.by_name("AXIS3_VEL_LO").offset)
        vhi, _ = await bus.read(REGMAP.by_name("AXIS3_VEL_HI").offset)
        assert REGMAP.wide["AXIS3_VEL"].join(vlo, vhi) == -5, (hex(vhi), hex(vlo))

    run(tb)


def test_64_bit_rw_writes_commit_on_hi() -> None:
    # The core's map has no RW pair (every host-written quantity fits 32 bits): use a custom one.
    regmap = RegisterMap([
        Register("P_LO", 0x0, Access.RW, (Field("value", 0, 32),), wide="P", half=0),
        Register("P_HI", 0x4, Access.RW, (Field("value", 0, 32, signed=True),), wide="P",
                 half=1),
    ], axes=1)

    async def tb(ctx, dut, bus: Bus) -> None:
        assert await bus.write(0x0, 0x1234_5678)
        assert ctx.get(dut.p.value) == 0, "LO took effect before HI was written"
        assert await bus.write(0x4, 0xFFFF_FFFF)
        value = ctx.get(dut.p.value)
        want = regmap.wide["P"].join(0x1234_5678, 0xFFFF_FFFF)
        assert value == want, f"P {value}, expected {want}"
        data, _ = await bus.read(0x0)
        assert data == 0x1234_5678, hex(data)

    run(tb, regmap=regmap)


def test_random_transactions_match_the_model() -> None:
    rng = random.Random(7)
    offsets = [r.offset for r in REGMAP] + list(UNMAPPED)
    w1c = [(r.name, f.name, f.width) for r in REGMAP for f in r.fields if r.access is Access.W1C]

    async def tb(ctx, dut, bus: Bus) -> None:
        model = RegBankModel()
        mismatches = []
        for i in range(600):
            addr = rng.choice(offsets)
            op = rng.random()
            if op < 0.45:
                data, ok = await bus.read(addr)
                want = model.read_word(addr)
                if (data, ok) != want:
                    mismatches.append((i, hex(addr), hex(data), ok, hex(want[0]), want[1]))
            elif op < 0.9:
                value, mask = rng.getrandbits(32), rng.randrange(16)
                ok = await bus.write(addr, value, mask)
                if ok != model.write_word(addr, value, mask):
                    mismatches.append((i, hex(addr), "write", ok))
            else:
                name, field, width = rng.choice(w1c)
                bits = rng.getrandbits(width)
                ctx.set(getattr(dut.port(name), field + "_set"), bits)
                await ctx.tick()
                ctx.set(getattr(dut.port(name), field + "_set"), 0)
                model.raise_flags(name, bits << REGMAP.by_name(name).field(field).offset)
        assert not mismatches, f"{len(mismatches)} mismatches, first: {mismatches[:5]}"
        assert byte_mask(0b1001) == 0xFF00_00FF

    run(tb)


def test_w1c_clear_pulse_reports_the_written_ones() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        assert await bus.write(REGMAP.by_name("FAULT").offset, 0b1_0000_0110, mask=0b0001)
        got = (ctx.get(dut.fault.limit_clr), ctx.get(dut.fault.alarm_clr),
               ctx.get(dut.fault.timing_wait_clr))
        assert got == (1, 1, 0), f"(limit, alarm, timing_wait) clear pulses {got}, byte 1 off"
        await ctx.tick()
        assert ctx.get(dut.fault.limit_clr) == 0, "clear pulse longer than one cycle"

    run(tb)


def test_external_w1c_reads_the_fabric_and_only_pulses_clears() -> None:
    async def tb(ctx, dut, bus: Bus) -> None:
        addr = REGMAP.by_name("FAULT").offset
        ctx.set(dut.fault.estop, 1)
        ctx.set(dut.fault.watchdog, 1)
        data, ok = await bus.read(addr)
        assert ok and data == 0b1001, f"external FAULT reads 0x{data:x}, fabric drives 0b1001"
        assert await bus.write(addr, 0b1000)
        got = (ctx.get(dut.fault.watchdog_clr), ctx.get(dut.fault.estop_clr))
        assert got == (1, 0), f"(watchdog, estop) clear pulses {got} after writing 0b1000"
        data, _ = await bus.read(addr)
        assert data == 0b1001, "the bank must not store external flags"
        model = RegBankModel(external_w1c=["FAULT"])
        model.drive("FAULT", 0b1001)
        assert model.read_word(addr) == (0b1001, True)
        assert model.write_word(addr, 0b1000) and model.clears == [("FAULT", 0b1000)]
        assert model.read_word(addr) == (0b1001, True)

    run(tb, external_w1c=["FAULT"])


def test_mixed_access_register_and_custom_map() -> None:
    regmap = RegisterMap([
        Register("MIX", 0x0, Access.RW, (
            Field("mode", 0, 4, reset=3, doc="stored"),
            Field("busy", 8, 1, access=Access.R, reset=1, doc="from the fabric"),
            Field("go", 16, 1, access=Access.WS, doc="strobe"),
            Field("err", 24, 2, access=Access.W1C, doc="sticky"),
        )),
        Register("RO", 0x8, Access.R, (Field("v", 0, 32, reset=0x1234),)),
    ], axes=1)

    async def tb(ctx, dut, bus: Bus) -> None:
        data, ok = await bus.read(0x0)
        assert ok and data == 0x103, f"MIX resets to 0x{data:x}, expected 0x103"
        ctx.set(dut.mix.err_set, 0b10)
        assert await bus.write(0x0, 0xFFFF_FF05)  # mode=5, go=1, clear err, busy ignored
        got = (ctx.get(dut.mix.mode), ctx.get(dut.mix.go), ctx.get(dut.mix.stb))
        assert got == (5, 1, 1), f"(mode, go, stb) = {got}"
        ctx.set(dut.mix.err_set, 0)
        ctx.set(dut.mix.busy, 0)
        data, _ = await bus.read(0x0)
        assert data == 0x0200_0005, f"MIX 0x{data:08x}: err set wins, busy 0, go reads 0"
        assert not await bus.write(0x4, 1) and not await bus.write(0x8, 1)
        assert await bus.read(0x8) == (0x1234, True)

    dut = CSRBank(regmap)
    assert dut.addr_width == 2
    sim = Simulator(dut)
    sim.add_clock(1e-8)

    async def bench(ctx) -> None:
        await tb(ctx, dut, Bus(ctx, dut))

    sim.add_testbench(bench)
    sim.run()


def test_bank_arguments_are_validated() -> None:
    with pytest.raises(ValueError, match=r"Address width must be an integer >= 8 for this map, "
                                         r"not 4"):
        CSRBank(REGMAP, addr_width=4)
    with pytest.raises(ValueError, match="External W1C register must have W1C fields, not 'CTRL'"):
        CSRBank(external_w1c=["CTRL"])
    with pytest.raises(TypeError, match="Register map must be a RegisterMap"):
        CSRBank({})  # type: ignore[arg-type]


@pytest.mark.parametrize("readback_ram", [True, False])
def test_reset_between_writes_restores_reset_values_and_partial_writes_keep_them(
    readback_ram: bool,
) -> None:
    # The RW registers' storage is reset, whatever path their read-back takes: after a reset
    # they read their reset values, and a partial write merges with those, not with what was
    # written before the reset.
    regs = {"AXIS2_STEP_LEN": 10, "AXIS0_JOG_VEL": 0, "DEBOUNCE": 100, "WDT_PERIOD": 0,
            "FIFO_LOW_WATER": 32, "ENABLE": 0, "FAULT_STOP_ENABLE": 0x0FF}

    async def tb(ctx, dut, bus: Bus) -> None:
        for name in regs:
            assert await bus.write(REGMAP.by_name(name).offset, 0xA5A5_A5A5)
        ctx.set(cd.rst, 1)
        await ctx.tick()
        ctx.set(cd.rst, 0)
        got = {n: (await bus.read(REGMAP.by_name(n).offset))[0] for n in regs}
        assert got == regs, f"after reset read {got}, reset values {regs}"
        assert await bus.write(REGMAP.by_name("AXIS2_STEP_LEN").offset, 0x0000_5500, mask=0b0010)
        assert await bus.write(REGMAP.by_name("DEBOUNCE").offset, 0x0077_0000, mask=0b0100)
        assert await bus.write(REGMAP.by_name("WDT_PERIOD").offset, 0x1200_0000, mask=0b1000)
        got = {n: (await bus.read(REGMAP.by_name(n).offset))[0]
               for n in ("AXIS2_STEP_LEN", "DEBOUNCE", "WDT_PERIOD")}
        want = {"AXIS2_STEP_LEN": 0x550A, "DEBOUNCE": 0x77_0064, "WDT_PERIOD": 0x1200_0000}
        assert got == want, f"partial writes after reset: {got}, expected {want}"
        assert ctx.get(dut.axis2_step_len.cycles) == 0x550A
        assert ctx.get(dut.debounce.cycles) == 0x77_0064

    dut = CSRBank(readback_ram=readback_ram)
    m = Module()
    m.domains.sync = cd = ClockDomain()
    m.submodules.dut = dut
    sim = Simulator(m)
    sim.add_clock(1e-8)

    async def bench(ctx) -> None:
        await tb(ctx, dut, Bus(ctx, dut))

    sim.add_testbench(bench)
    sim.run()


@pytest.mark.parametrize("readback_ram", [True, False])
def test_read_and_write_in_one_cycle_read_the_old_value(readback_ram: bool) -> None:
    # The bus allows both strobes together (the AXI slave never does it): the read returns the
    # value before the write, the write takes effect on the next cycle as usual.
    async def tb(ctx, dut, bus: Bus) -> None:
        b = dut.bus
        cases = [("AXIS1_JOG_ACCEL", 0x1111_2222, 0xF, 0, 0x1111_2222),
                 ("AXIS1_JOG_ACCEL", 0x3333_4444, 0b0011, 0x1111_2222, 0x1111_4444),
                 ("AXIS3_DIR_SETUP", 0x0000_0777, 0b0001, 20, 0x0077),
                 ("OUTPUTS", 1, 0xF, 0, 1)]
        for name, data, mask, old, new in cases:
            ctx.set(b.addr, REGMAP.by_name(name).offset >> 2)
            ctx.set(b.w_addr, REGMAP.by_name(name).offset >> 2)
            ctx.set(b.w_data, data)
            ctx.set(b.w_mask, mask)
            ctx.set(b.w_stb, 1)
            ctx.set(b.r_stb, 1)
            await ctx.tick()
            ctx.set(b.w_stb, 0)
            ctx.set(b.r_stb, 0)
            seen = (ctx.get(b.r_data), ctx.get(b.r_err), ctx.get(b.w_err))
            assert seen == (old, 0, 0), f"{name}: (r_data, r_err, w_err) = {seen}, old 0x{old:x}"
            data_after, _ = await bus.read(REGMAP.by_name(name).offset)
            assert data_after == new, f"{name} reads 0x{data_after:x}, expected 0x{new:x}"

    run(tb, readback_ram=readback_ram)


def _side_by_side(a: CSRBank, b: CSRBank, seed: int, drive_b=None, hook=None,
                  min_writes: int = 500) -> None:
    """Run two banks under the same random bus and fabric inputs (resets included) for 1500
    cycles: every output port of ``a`` must match ``b``'s port of the same name on every
    cycle. Reads and writes go to map addresses (and unmapped ones); both strobes at once
    only at one address, as CSRSignature requires. ``drive_b(ctx)`` sets ``b``'s extra
    inputs after the shared ones; ``hook(ctx, rng)`` runs before each tick and returns a
    check to run after it. Ports of ``a`` that ``b`` lacks are left to ``hook``."""
    rng = random.Random(seed)
    m = Module()
    m.domains.sync = cd = ClockDomain()
    m.submodules.a, m.submodules.b = a, b
    ports_b = {path: pb for path, _, pb in b.signature.flatten(b)}
    ports = [(pa, ports_b[path], mem.flow) for path, mem, pa in a.signature.flatten(a)
             if path in ports_b]
    words = [r.offset >> 2 for r in REGMAP] + [u >> 2 for u in UNMAPPED]
    addrs = [(a.bus.addr, b.bus.addr), (a.bus.w_addr, b.bus.w_addr)]
    writes = 0

    async def bench(ctx) -> None:
        nonlocal writes
        diffs = []
        for cycle in range(1500):
            for pa, pb, flow in ports:
                if flow is In and all(pa is not x for x, _ in addrs):
                    v = rng.getrandbits(len(pa)) if rng.random() < 0.3 else ctx.get(pa)
                    ctx.set(pa, v)
                    ctx.set(pb, v)
            both = ctx.get(a.bus.r_stb) and ctx.get(a.bus.w_stb)
            addr = rng.choice(words)
            for addr_a, addr_b in addrs:
                ctx.set(addr_a, addr)
                ctx.set(addr_b, addr)
                addr = addr if both else rng.choice(words)
            if drive_b is not None:
                drive_b(ctx)
            rst = rng.random() < 0.01
            ctx.set(cd.rst, rst)
            after = hook(ctx, rng, rst) if hook is not None else None
            writes += ctx.get(a.bus.w_stb)
            await ctx.tick()
            for pa, pb, flow in ports:
                if flow is Out and ctx.get(pa) != ctx.get(pb):
                    diffs.append((cycle, pa.name, ctx.get(pa), ctx.get(pb)))
            if after is not None:
                diffs += [(cycle, *d) for d in after(ctx)]
        assert not diffs, f"{len(diffs)} differences (cycle, port, a, b), first {diffs[:5]}"

    sim = Simulator(m)
    sim.add_clock(1e-8)
    sim.add_testbench(bench)
    sim.run()
    assert writes > min_writes, f"only {writes} writes"


def test_readback_ram_and_read_mux_agree_on_every_port_every_cycle() -> None:
    _side_by_side(CSRBank(external_w1c=["FAULT"]),
                  CSRBank(external_w1c=["FAULT"], readback_ram=False), seed=11)


def test_readback_ram_argument_is_validated() -> None:
    with pytest.raises(TypeError, match="Read-back RAM must be a bool, not 1"):
        CSRBank(readback_ram=1)  # type: ignore[arg-type]


def test_predecoded_writes_match_the_bank_decoding_itself() -> None:
    # A bank fed the initiator's decoded lines (as the AXI slave makes them) against one that
    # decodes w_addr itself; w_sel always carries the lines of this cycle's w_addr.
    a = CSRBank(external_w1c=["FAULT"])
    c = CSRBank(external_w1c=["FAULT"], predecoded_writes=True)
    extra = ({path for path, _, _ in c.signature.flatten(c)}
             - {path for path, _, _ in a.signature.flatten(a)})
    assert extra == {("bus", "w_sel")}, extra

    def drive(ctx) -> None:
        ctx.set(c.bus.w_sel, c.encode_address_lines(ctx.get(c.bus.w_addr)))

    _side_by_side(a, c, seed=12, drive_b=drive)


def test_address_lines_encode_like_the_hardware_decoder() -> None:
    bank = CSRBank(predecoded_writes=True)
    m = Module()
    addr = Signal(bank.addr_width)
    lines = Signal(bank.address_lines_width)
    m.d.comb += lines.eq(bank.address_lines(addr))
    seen = []

    async def bench(ctx) -> None:
        for word in range(1 << bank.addr_width):
            ctx.set(addr, word)
            seen.append((ctx.get(lines), bank.encode_address_lines(word)))

    sim = Simulator(m)
    sim.add_testbench(bench)
    sim.run()
    assert all(hw == sw for hw, sw in seen) and len(seen) == 1 << bank.addr_width
    mapped = {r.offset >> 2 for r in REGMAP}
    # a mapped word lights exactly one block line and one offset line
    assert all(bin(sw).count("1") == 2 for word, (_, sw) in enumerate(seen) if word in mapped)


#: The ramp registers, in the read-back RAM only.
RAM_ONLY = [f"AXIS{i}_{n}" for i in range(4) for n in ("JOG_ACCEL", "JOG_JERK", "STOP_DECEL")]
#: What the area-first core keeps in RAM only, and what each of its three fabric ports reads
#: (the ramp's two, the jog starts' raw one: hdl.top).
PORT_REGS = [[f"AXIS{i}_{n}" for i in range(4) for n in regs]
             for regs in (("JOG_ACCEL", "STOP_DECEL"), ("JOG_JERK",), ("JOG_VEL",))]
RAM_ONLY_ICE40 = [n for regs in PORT_REGS for n in regs]


def test_ram_only_registers_read_by_the_fabric_as_flip_flops_would_hold_them() -> None:
    """A bank keeping the ramp registers in RAM only, beside the flip-flop bank under the same
    random bus traffic and resets: every common port matches every cycle, the bus reads them
    back alike, and each fabric read port returns, a cycle after its address, the register's
    value of the address cycle (the flip-flop bank's port then), 0 elsewhere and after a reset
    cycle."""
    a = CSRBank(external_w1c=["FAULT"], ram_only=RAM_ONLY, ram_read_ports=2)
    b = CSRBank(external_w1c=["FAULT"])
    ram_words = {REGMAP.by_name(n).offset >> 2: b.port(n).value for n in RAM_ONLY}
    others = [*[r.offset >> 2 for r in REGMAP if r.name not in RAM_ONLY][:20], 15 + 64, 255]
    seen = {"hit": 0, "nonzero": 0}

    def hook(ctx, rng, rst):
        expect = []
        for k in range(2):
            port = getattr(a, f"ram_rd{k}")
            word = rng.choice(list(ram_words)) if rng.random() < 0.8 else rng.choice(others)
            ctx.set(port.addr, word)
            value = 0 if rst or word not in ram_words else ctx.get(ram_words[word])
            expect.append((k, word, value))

        def after(ctx):
            bad = []
            for k, word, value in expect:
                got = ctx.get(getattr(a, f"ram_rd{k}").data)
                seen["hit"] += word in ram_words
                seen["nonzero"] += value != 0
                if got != value:
                    bad.append((f"ram_rd{k} word {word}", got, value))
            return bad
        return after

    _side_by_side(a, b, seed=12, hook=hook)
    assert seen["hit"] > 1500 and seen["nonzero"] > 500, seen


def test_early_ram_writes_read_as_flip_flops_would_hold_them() -> None:
    """The read-back RAM written in the strobe's own cycle (``early_ram_writes``) with the
    iCE40 build's three fabric ports (each decoding only its own registers, the third raw),
    with undefined collisions, beside the flip-flop bank under the same random traffic and
    resets, within the mode's rules (never both strobes, bus writes and enabled fabric reads
    each at least two cycles apart): every common port matches in every cycle, and each
    enabled fabric read returns, a cycle later, the register's value of its cycle, held until
    the next, with ``valid`` only for the port's own words; the raw port's data equals it
    where ``valid`` is 1, and ``valid`` is 0 only where the value is 0. Every collided read
    is poisoned (conftest), so one that reached a port would show."""
    a = CSRBank(external_w1c=["FAULT"], ram_only=RAM_ONLY_ICE40, ram_read_ports=3,
                ram_read_regs=PORT_REGS, raw_ports=[2], early_ram_writes=True)
    b = CSRBank(external_w1c=["FAULT"])
    ram_words = {REGMAP.by_name(n).offset >> 2: b.port(n).value for n in RAM_ONLY_ICE40}
    port_words = [[REGMAP.by_name(n).offset >> 2 for n in regs] for regs in PORT_REGS]
    others = [*[r.offset >> 2 for r in REGMAP if r.name not in RAM_ONLY_ICE40][:20], 15 + 64,
              255]
    seen = {"reads": 0, "nonzero": 0, "held_writes": 0, "same_word": 0, "raw_valid": 0}
    held_word = [0, 0, 0]
    last = {"w": False, "en": False}
    held = [0, 0, 0]

    def hook(ctx, rng, rst):
        w = not last["w"] and not ctx.get(a.bus.r_stb) and rng.random() < 0.6
        for bank in (a, b):  # at most every second cycle, never with a read
            ctx.set(bank.bus.w_stb, w)
        last["w"] = bool(ctx.get(a.bus.w_stb))
        en = not last["en"] and rng.random() < 0.6
        last["en"] = en
        seen["held_writes"] += en and last["w"]
        expect = []
        for k in range(3):
            port = getattr(a, f"ram_rd{k}")
            word = rng.choice(port_words[k]) if rng.random() < 0.8 else rng.choice(
                others + list(ram_words))
            ctx.set(port.addr, word)
            ctx.set(port.en, en)
            if en and w and rng.random() < 0.5:  # a write to the word being read: deferred
                seen["same_word"] += 1
                for bank in (a, b):
                    ctx.set(bank.bus.w_addr, word)
            if en:
                held[k] = (0 if rst or word not in port_words[k]
                           else ctx.get(ram_words[word]) & 0xFFFF_FFFF)
                held_word[k] = word
            elif rst:
                held[k] = 0
            expect.append((k, held_word[k], held[k]))
        seen["reads"] += en

        def after(ctx):
            bad = []
            for k, word, value in expect:
                port = getattr(a, f"ram_rd{k}")
                got, valid = ctx.get(port.data), ctx.get(port.valid)
                seen["nonzero"] += value != 0
                seen["raw_valid"] += k == 2 and valid and value != 0
                if valid and word not in port_words[k]:
                    bad.append((f"ram_rd{k} word {word}: valid for another port's word", valid))
                if (got if k != 2 or valid else 0) != value or (not valid and value):
                    bad.append((f"ram_rd{k} word {word}", got, valid, value))
            return bad
        return after

    _side_by_side(a, b, seed=13, hook=hook, min_writes=250)
    assert seen["reads"] > 400 and seen["nonzero"] > 200 and seen["held_writes"] > 50, seen
    assert seen["same_word"] > 30 and seen["raw_valid"] > 100, seen


def test_zero_flags_follow_the_registers() -> None:
    """The iCE40 build's zero flags of the 16 step timing registers, beside the flip-flop
    bank under the same random traffic and resets (bus words with zero bytes often, and
    partial writes): each flag is 1 exactly when its register on the other bank is 0, in
    every cycle."""
    names = [f"AXIS{i}_{r}" for i in range(4)
             for r in ("STEP_LEN", "STEP_SPACE", "DIR_SETUP", "DIR_HOLD")]
    a = CSRBank(external_w1c=["FAULT"], zero_flags=names)
    b = CSRBank(external_w1c=["FAULT"])
    seen = {"zero": 0, "nonzero": 0}

    def hook(ctx, rng, rst):
        value = rng.choice([0, 0x100, 0x1, 0xFFFF_0000, rng.getrandbits(32)])
        for bank in (a, b):
            ctx.set(bank.bus.w_data, value)

        def after(ctx):
            bad = []
            for n in names:
                want = int(ctx.get(b.port(n).cycles) == 0)
                seen["zero" if want else "nonzero"] += 1
                if ctx.get(a.port(n).zero) != want:
                    bad.append((f"{n} zero", ctx.get(a.port(n).zero), want))
            return bad
        return after

    _side_by_side(a, b, seed=14, hook=hook)
    assert seen["zero"] > 2000 and seen["nonzero"] > 2000, seen
    with pytest.raises(ValueError, match=r"A zero flag needs a plain RW register .* 'AXIS0_POS'"):
        CSRBank(zero_flags=["AXIS0_POS"])


def test_ram_only_registers_are_refused_where_they_cannot_work() -> None:
    with pytest.raises(ValueError, match=r"RAM-only register must be .* not 'AXIS0_STEP_LEN'"):
        CSRBank(ram_only=["AXIS0_STEP_LEN"])  # reset value 10
    with pytest.raises(ValueError, match=r"RAM-only register must be .* not 'AXIS0_JOG_ACCEL'"):
        CSRBank(ram_only=["AXIS0_JOG_ACCEL"], readback_ram=False)
    with pytest.raises(ValueError, match=r"RAM read ports must be an integer in 0..4 .* not 5"):
        CSRBank(ram_only=RAM_ONLY, ram_read_ports=5)
    with pytest.raises(ValueError, match=r"RAM read ports .* not 1"):
        CSRBank(ram_read_ports=1, readback_ram=False)
    with pytest.raises(ValueError, match=r"serve RAM-only registers: name at least one .* not 2"):
        CSRBank(ram_read_ports=2)  # nothing for them to read: they would be left undriven
    with pytest.raises(ValueError, match=r"RAM read registers must name, for each of the 2 "):
        CSRBank(ram_only=RAM_ONLY, ram_read_ports=2, ram_read_regs=[RAM_ONLY])
    with pytest.raises(ValueError, match=r"RAM read registers .* ports, RAM-only registers"):
        CSRBank(ram_only=RAM_ONLY, ram_read_ports=1, ram_read_regs=[["AXIS0_VMAX"]])
    with pytest.raises(ValueError, match=r"Raw ports must be port numbers in 0..1, not \[2\]"):
        CSRBank(ram_only=RAM_ONLY, ram_read_ports=2, raw_ports=[2])
