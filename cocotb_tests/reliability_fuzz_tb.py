"""Reliability item 7 (+ 9) on the whole MotionCore: random AXI4-Lite transactions.

``PM_FUZZ_N`` seeded random transactions: writes (full and partial byte lanes, random values)
and reads of every mapped register, of unmapped addresses and of read-only registers, issued in
back-to-back bursts of up to 8 (pipelined by the ``AxiLiteMaster``) with random idle gaps. The
only thing never written is a command that arms motion (``CTRL.start``, ``AXISn_AXIS_CTRL.
jog_start``), so: 0 step edges may appear; every response must be OKAY or SLVERR exactly as
the register map says; every RW register must read back what an independent shadow (byte-lane
read-modify-write of the writable fields) predicts; constant registers never change; and at
the end a known sequence (abort, configure, a short program) still works exactly.
"""

from __future__ import annotations

import random
from typing import Any

import cocotb
from cocotbext.axi.constants import AxiResp

from cocotb_tests.reliability_tb import (
    AXES,
    CLK_HZ,
    SEED,
    TICK,
    RelTB,
    env_int,
    random_program,
    record_figures,
)
from sw.regmap import REGMAP, Access, Register

ARMING = {"CTRL": "start", **{f"AXIS{a}_AXIS_CTRL": "jog_start" for a in range(AXES)}}
CONSTANT = ("ID", "VERSION", "CONFIG", "CLK_HZ")


def rw_mask(reg: Register) -> int:
    """Bits a write stores and a read returns (RW fields)."""
    m = 0
    for f in reg.fields:
        if reg.field_access(f) is Access.RW:
            m |= f.mask
    return m


def arming_mask(reg: Register) -> int:
    name = ARMING.get(reg.name)
    return reg.field(name).mask if name else 0


class Fuzzer:
    """Generates transactions and keeps the shadow of every RW register."""

    def __init__(self, rng: random.Random) -> None:
        self.rng = rng
        self.regs = list(REGMAP)
        self.shadow = {r.offset: r.reset for r in self.regs if rw_mask(r) and r.wide is None}
        self.read_only = [r for r in self.regs if not r.writable]
        mapped = {r.offset for r in self.regs}
        self.unmapped = [o for o in range(0, 4096, 4) if o not in mapped]
        self.counts = {"writes": 0, "reads": 0, "partial": 0, "slverr": 0, "unmapped": 0,
                       "read_only_writes": 0}

    def value(self) -> int:
        r = self.rng.random()
        if r < 0.1:
            return 0
        if r < 0.2:
            return 0xFFFF_FFFF
        if r < 0.5:
            return self.rng.randint(0, 255)
        return self.rng.getrandbits(32)

    def transaction(self) -> tuple[str, int, bytes | int, bool]:
        """``(op, byte address, data or length, SLVERR expected)``; updates the shadow."""
        rng, c = self.rng, self.counts
        k = rng.random()
        if k < 0.1:
            c["unmapped"] += 1
            addr = rng.choice(self.unmapped)
            if rng.random() < 0.5:
                return "read", addr, 4, True
            return "write", addr, self.value().to_bytes(4, "little"), True
        if k < 0.2:
            c["read_only_writes"] += 1
            reg = rng.choice(self.read_only)
            return "write", reg.offset, self.value().to_bytes(4, "little"), True
        reg = rng.choice(self.regs)
        if k < 0.4:
            return "read", reg.offset, 4, False
        start, length = 0, 4
        if rng.random() < 0.3:
            c["partial"] += 1
            start = rng.randint(0, 3)
            length = rng.randint(1, 4 - start)
        value = self.value() & ~arming_mask(reg)
        lanes = 0
        for b in range(start, start + length):
            lanes |= 0xFF << (8 * b)
        if reg.offset in self.shadow:
            keep = self.shadow[reg.offset] & ~lanes
            self.shadow[reg.offset] = (keep | (value & lanes)) & rw_mask(reg) | (
                self.shadow[reg.offset] & ~rw_mask(reg))
        data = (value >> (8 * start)).to_bytes(4, "little")[:length]
        return "write", reg.offset + start, data, not reg.writable


async def check_shadow(tb: RelTB, fz: Fuzzer, constants: dict[int, int]) -> int:
    """Read every RW and constant register; return the number of registers checked."""
    for off, want in fz.shadow.items():
        reg = REGMAP.at(off)
        got = await tb.bus.read(off)
        m = rw_mask(reg)
        assert got & m == want & m, (
            f"{reg.name}: reads 0x{got:08x}, shadow 0x{want:08x} (RW mask 0x{m:08x})")
    for off, want in constants.items():
        got = await tb.bus.read(off)
        assert got == want, f"{REGMAP.at(off).name} changed: 0x{got:08x}, was 0x{want:08x}"
    return len(fz.shadow) + len(constants)


@cocotb.test()
async def register_fuzz(dut: Any) -> None:
    rng = random.Random(SEED * 707)
    tb = RelTB(dut)
    await tb.reset()
    master = tb.bus.master
    constants = {REGMAP.by_name(n).offset: await tb.bus.read(REGMAP.by_name(n).offset)
                 for n in CONSTANT}
    assert constants[REGMAP.by_name("CLK_HZ").offset] == CLK_HZ
    assert constants[REGMAP.by_name("ID").offset] == REGMAP.by_name("ID").reset
    fz = Fuzzer(rng)
    n_total = env_int("PM_FUZZ_N", 1500)
    done = checks = bursts = 0
    next_check = 200
    while done < n_total:
        size = min(rng.choice([1, 1, 2, 3, 4, 8]), n_total - done)
        txs = [fz.transaction() for _ in range(size)]
        tasks = []
        for op, addr, arg, _ in txs:
            coro = master.write(addr, arg) if op == "write" else master.read(addr, arg)
            tasks.append(cocotb.start_soon(coro))
        for (op, addr, _, err), task in zip(txs, tasks, strict=True):
            resp = await task
            fz.counts[op + "s"] += 1
            want = AxiResp.SLVERR if err else AxiResp.OKAY
            assert resp.resp == want, f"{op} 0x{addr:03x}: response {resp.resp!r}, want {want!r}"
            fz.counts["slverr"] += err
            if op == "read" and err:
                assert int.from_bytes(resp.data, "little") == 0, f"unmapped 0x{addr:03x} read"
        done += size
        bursts += 1
        gap = rng.choice([0, 0, 0, 1, 2, 5, 20, 60])
        await tb.cycles(gap)
        assert tb.mon.total_rises() == 0, f"step without an armed command after {done} tx"
        if done >= next_check:
            checks += await check_shadow(tb, fz, constants)
            next_check += 200
    checks += await check_shadow(tb, fz, constants)
    assert tb.mon.total_rises() == 0 and await tb.drv.positions() == [0] * AXES
    # A known sequence still works: back to a sane configuration, flush, run a program.
    for name in ("WDT_PERIOD", "INPUT_POLARITY", "FAULT_REACTION", "FAULT_STOP_ENABLE"):
        reg = REGMAP.by_name(name)
        await tb.bus.write(reg.offset, reg.reset)
    await tb.drv.abort()
    await tb.configure()
    await tb.cycles(300)  # a random DEBOUNCE up to 2^24 was overwritten; inputs settle
    assert not await tb.drv.clear_faults(), "faults left after the fuzz and a clear"
    prog = random_program(rng, 6, 3.0)
    await tb.drv.push_words(prog.words)
    await tb.drv.start()
    await tb.cycles((prog.ticks + 4) * TICK)
    pos = await tb.drv.positions()
    assert pos == prog.end_steps, f"after the fuzz a program ends at {pos}, planned " \
        f"{prog.end_steps}"
    tb.assert_no_violations()
    record_figures("fuzz", {"scenarios": done, "transactions": done, "bursts": bursts,
                            "faults": fz.counts["slverr"], "violations": 0,
                            "pulses_checked": tb.mon.checked_pulses,
                            "registers_checked": checks, **fz.counts})
