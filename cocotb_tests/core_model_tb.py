"""cocotb testbench: the whole MotionCore RTL against the full-core golden model, bit-exact.

A scripted host session (the project's :class:`sw.driver.MotionDriver` over the AXI4-Lite bus)
runs on the RTL: configuration, >= 200 random seeded segments of all axes with sign changes,
zero moves and occasional position jumps, streamed with refill, then jogs (trapezoid and
S-curve), a controlled stop, a limit switch, an E-stop pin event and fault clears, and a read
of every register. The testbench records the CSR strobe cycle of every transaction (from the
rising edges of ``bvalid`` / ``rvalid``, which come one cycle after the strobe: no callback per
clock), every pin change and every step / dir edge. The same transactions and pin changes are
then replayed into :class:`sim.model.core.CoreModel`, which must answer every read with the same
word and produce every step rise and dir change of every axis in the same cycle.

Parameters come from the environment (set by ``cocotb_tests/test_core_model.py``).
"""

from __future__ import annotations

import json
import logging
import os
import random
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cocotb
from cocotb.triggers import ClockCycles, RisingEdge, Timer
from cocotb.utils import get_sim_time

from sim.cocotb_bus import CocotbAxiLiteBus
from sim.model.core import CoreModel
from sim.pins import StepMonitor
from sw.bus import BusError
from sw.driver import AxisConfig, MotionDriver
from sw.formats import ACC_FRAC, D1, D2, D3, P0, record_words
from sw.regmap import REGMAP
from sw.segments import SegmentRecord, pack

CLK_HZ = int(os.environ.get("PM_CLK_HZ", "1000000"))
TICK_LOG2 = int(os.environ.get("PM_TICK_LOG2", "6"))
FIFO_DEPTH = int(os.environ.get("PM_FIFO_DEPTH", "32"))
N_SEG = int(os.environ.get("PM_N_SEGMENTS", "200"))
SEED = int(os.environ.get("PM_SEED", "1"))
JUMPS = os.environ.get("PM_JUMPS", "0") == "1"
FIGURES = os.environ.get("PM_FIGURES", "")
PERIOD_NS = round(1e9 / CLK_HZ)
AXES = 4
T = 1 << TICK_LOG2
TIMING = {"step_len": 2, "step_space": 3, "dir_setup": 4, "dir_hold": 3}
VMAX_STEPS_TICK = 4.0  # [steps/tick] largest record velocity; 1 step per 5 cycles is legal


@dataclass
class Tx:
    """One bus transaction as the host issued it and the RTL answered it."""

    op: str
    addr: int
    value: int  # written value, or read data
    ok: bool
    cycle: int = -1  # CSR strobe cycle, from the response edge


@dataclass
class Session:
    txs: list[Tx] = field(default_factory=list)
    pins: list[tuple[int, str, int]] = field(default_factory=list)  # (cycle, pin, value)


class RecordingBus:
    """A :class:`sw.bus.RegisterBus` that logs every transaction of the inner bus."""

    def __init__(self, inner: CocotbAxiLiteBus, log: list[Tx]) -> None:
        self.inner, self.log = inner, log

    async def read(self, addr: int) -> int:
        try:
            data = await self.inner.read(addr)
        except BusError:
            self.log.append(Tx("read", addr, 0, False))
            raise
        self.log.append(Tx("read", addr, data, True))
        return data

    async def write(self, addr: int, value: int) -> None:
        try:
            await self.inner.write(addr, value)
        except BusError:
            self.log.append(Tx("write", addr, value, False))
            raise
        self.log.append(Tx("write", addr, value, True))

    async def sleep(self, seconds: float) -> None:
        await self.inner.sleep(seconds)


class TB:
    """Clock (made in Verilog), reset, recording host bus, driver, response and pin monitors."""

    def __init__(self, dut: Any) -> None:
        self.dut = dut
        self.session = Session()
        self.axil = CocotbAxiLiteBus(dut, dut.clk, dut.rst)
        # cocotbext-axi logs every transaction at INFO: thousands of lines slow the run down.
        for obj in (self.axil.master.write_if, self.axil.master.read_if):
            obj.log.setLevel(logging.WARNING)
        self.bus = RecordingBus(self.axil, self.session.txs)
        self.driver = MotionDriver(self.bus)
        self.pins = StepMonitor(dut, AXES, PERIOD_NS)
        self.b_cycles: list[int] = []
        self.r_cycles: list[int] = []
        self.pin_state = {"estop_n": 1, "limit_min": 15, "limit_max": 15, "alarm": 15,
                          "material": 0}

    async def reset(self) -> None:
        d = self.dut
        d.rst.value = 1
        for name, v in self.pin_state.items():
            getattr(d, name).value = v
        for name in ("awvalid", "wvalid", "arvalid", "bready", "rready"):
            getattr(d, f"s_axil_{name}").value = 0
        await ClockCycles(d.clk, 4)
        d.rst.value = 0
        await RisingEdge(d.clk)  # the first edge that samples rst low ends cycle 0
        self.pins.origin_ns = get_sim_time("ns")
        self.pins.start()
        cocotb.start_soon(self._watch(d.s_axil_bvalid, self.b_cycles))
        cocotb.start_soon(self._watch(d.s_axil_rvalid, self.r_cycles))

    async def _watch(self, sig: Any, out: list[int]) -> None:
        while True:
            await RisingEdge(sig)
            out.append(self.pins.cycle_now() - 1)  # the response is one cycle after the strobe

    async def set_pin(self, name: str, value: int) -> None:
        """Change a pin a quarter period after an edge: it holds from the current cycle on."""
        await RisingEdge(self.dut.clk)
        await Timer(PERIOD_NS // 4, unit="ns")
        getattr(self.dut, name).value = value
        self.pin_state[name] = value
        self.session.pins.append((self.pins.cycle_now(), name, value))

    def stamp(self) -> None:
        """Give every logged transaction its strobe cycle (responses come in order)."""
        writes = [t for t in self.session.txs if t.op == "write"]
        reads = [t for t in self.session.txs if t.op == "read"]
        assert len(writes) == len(self.b_cycles) and len(reads) == len(self.r_cycles), (
            f"{len(writes)} writes / {len(self.b_cycles)} B, {len(reads)} reads / "
            f"{len(self.r_cycles)} R")
        for t, c in zip(writes, self.b_cycles, strict=True):
            t.cycle = c
        for t, c in zip(reads, self.r_cycles, strict=True):
            t.cycle = c


def random_records(rng: random.Random, n: int, vmax: float, jumps: bool) -> list[SegmentRecord]:
    """Random cubic records chained at their exact end positions: sign changes, zero moves,
    very short and long segments, and (``jumps``) occasional position jumps."""
    pos = [0.0] * AXES
    recs = []
    for i in range(n):
        nt = rng.choice([1, 2, 3, 5, 8, 13, 20, 40]) if rng.random() > 0.1 else rng.randint(60,
                                                                                          120)
        p0, d1, d2, d3 = [], [], [], []
        for a in range(AXES):
            if rng.random() < 0.15:  # zero move on this axis
                v = acc = jrk = 0.0
            else:
                v = rng.uniform(-0.8, 0.8) * vmax * rng.choice([0.05, 0.3, 1.0])
                acc = rng.uniform(-1, 1) * min(0.5, 0.15 * vmax / nt)
                jrk = rng.uniform(-1, 1) * min(2**-12, 0.1 * vmax / (nt * nt))
            jump = rng.choice([0.0] * 12 + [rng.uniform(-2, 2)]) if jumps else 0.0
            p0.append(P0.to_int(pos[a] + jump + 0.5))
            d1.append(D1.to_int(v))
            d2.append(D2.to_int(acc))
            d3.append(D3.to_int(jrk))
        rec = SegmentRecord(nt, i == n - 1, tuple(p0), tuple(d1), tuple(d2), tuple(d3))
        for a in range(AXES):  # the exact end position, as the next record's start
            j = nt
            p = ((rec.p0[a] << (ACC_FRAC - P0.frac)) + j * (rec.d1[a] << (ACC_FRAC - D1.frac))
                 + j * (j - 1) // 2 * (rec.d2[a] << (ACC_FRAC - D2.frac))
                 + j * (j - 1) * (j - 2) // 6 * rec.d3[a])
            pos[a] = p / 2**ACC_FRAC - 0.5
        recs.append(rec)
    return recs


async def snapshot(drv: MotionDriver) -> None:
    """Read every register once, in address order (64-bit pairs LO then HI): positions,
    velocities, axis status, ticks, IRQ status... all compared with the model."""
    for reg in REGMAP:
        await drv.bus.read(reg.offset)


async def stream(drv: MotionDriver, recs: list[SegmentRecord], poll_s: float) -> dict:
    """Keep the FIFO topped up (never overflowing) until every record is queued; unlike
    ``play`` it carries on through faults (it clears them and restarts), so the session stays
    long whatever the datapath flags do."""
    words = pack(recs)
    w = record_words(AXES)
    depth = drv.info.fifo_depth_records
    pos, started, faults, polls = 0, False, [], 0
    while pos < len(words):
        polls += 1
        if polls % 25 == 5:
            await snapshot(drv)
        level = await drv.fifo_level()
        n = min((depth - level) * w, len(words) - pos)
        await drv.push_words(words[pos:pos + n])
        pos += n
        st = await drv.status()
        if not started or st["state"] == 0:
            await drv.start()
            started = True
        await drv.kick()
        f = await drv.faults()
        if f:
            faults.append(sorted(f))
            await drv.clear_faults()
        await drv.bus.sleep(poll_s)
    return {"faults": faults}


async def wait_idle(drv: MotionDriver, poll_s: float, limit: int = 4000) -> None:
    for _ in range(limit):
        if (await drv.status())["state"] == 0:
            return
        await drv.bus.sleep(poll_s)
    raise AssertionError("core never became idle")


async def host_session(tb: TB) -> dict:
    drv = tb.driver
    rng = random.Random(SEED)
    info = await drv.connect()
    tick_hz = info.tick_hz
    for a in range(AXES):
        await drv.configure_axis(a, AxisConfig(**TIMING, max_rate_steps_s=VMAX_STEPS_TICK
                                               * 1.25 * tick_hz,
                                               stop_decel_steps_s2=0.02 * tick_hz**2))
    await drv.configure_inputs(3)
    await drv.write("IRQ_ENABLE", **{f.name: 1 for f in REGMAP.by_name("IRQ_ENABLE").fields})
    if JUMPS:
        # Jumps make steps wait for pulse timing; in hdl/top.py the datapath's timing_wait
        # lands on FAULT bit 7 (stop-enabled): keep it flag-only so the stream runs on.
        await drv.write("FAULT_STOP_ENABLE", **{n: 1 for n in ("estop", "limit", "alarm",
                                                                "watchdog", "wiring",
                                                                "underrun", "overflow")})
    await drv.set_enable(0xF)
    await drv.set_watchdog(0.05)
    await drv.kick()
    recs = random_records(rng, N_SEG, VMAX_STEPS_TICK, JUMPS)
    rep = await stream(drv, recs, poll_s=0.0007)
    await wait_idle(drv, 0.001)
    await drv.kick()
    # Jogs: trapezoid on axis 0, S-curve on axis 1, then a controlled stop of both.
    await drv.jog(0, 0.5 * tick_hz, 0.01 * tick_hz**2)
    await drv.jog(1, -0.3 * tick_hz, 0.01 * tick_hz**2, 0.0005 * tick_hz**3)
    await drv.bus.sleep(0.002)
    await snapshot(drv)  # mid-ramp
    await drv.bus.sleep(0.002)
    await drv.kick()
    await drv.stop()
    await drv.bus.sleep(0.0002)
    await snapshot(drv)  # decelerating
    await wait_idle(drv, 0.0005)
    # A limit switch (axis 2, max side) trips during a positive jog; clear, jog away.
    await drv.jog(2, 0.4 * tick_hz, 0.02 * tick_hz**2)
    await drv.bus.sleep(0.002)
    await tb.set_pin("limit_max", 0b1011)
    await drv.bus.sleep(0.001)
    await snapshot(drv)  # tripped
    await drv.kick()
    await drv.clear_faults()
    await drv.jog(2, -0.2 * tick_hz, 0.02 * tick_hz**2)
    await drv.bus.sleep(0.001)
    await tb.set_pin("limit_max", 0b1111)
    await drv.kick()
    # E-stop during the jog: immediate stop; released, cleared, motion stays stopped.
    await tb.set_pin("estop_n", 0)
    await drv.bus.sleep(0.0003)
    await snapshot(drv)  # E-stop held
    await tb.set_pin("estop_n", 1)
    await drv.bus.sleep(0.0003)
    await drv.kick()
    await drv.clear_faults()
    await drv.fault_cause()
    # A material pulse and its event clear, a bad jog (beyond VMAX) and an unmapped read.
    await tb.set_pin("material", 1)
    await drv.bus.sleep(0.0001)
    await tb.set_pin("material", 0)
    await drv.write("MATERIAL_EVENT", event=1)
    await drv.write("AXIS3_JOG_VEL", value=(1 << 31) - 1)
    await drv.write("AXIS3_AXIS_CTRL", jog_start=1)
    try:
        await drv.bus.read(0xFFC)
    except BusError:
        pass
    # A zero step timing (bad_value while it lasts), an alarm on axis 1 with a longer
    # debounce, and a watchdog that expires during a jog (the host falls silent).
    await drv.faults()  # the refused jog's bad_value
    await drv.write("AXIS1_STEP_LEN", cycles=0)
    await drv.bus.sleep(0.0001)
    await drv.faults()
    await drv.write("AXIS1_STEP_LEN", cycles=TIMING["step_len"])
    await drv.clear_faults()
    await drv.configure_inputs(40)
    await tb.set_pin("alarm", 0b1101)
    await drv.bus.sleep(0.0002)
    await tb.set_pin("alarm", 0b1111)
    await drv.fault_cause()
    await drv.clear_faults()
    await drv.set_watchdog(0.0005)
    await drv.kick()
    await drv.jog(0, 0.2 * tick_hz, 0.02 * tick_hz**2)
    await drv.bus.sleep(0.002)
    await snapshot(drv)  # expired
    await drv.kick()
    await drv.clear_faults()
    await drv.set_watchdog(0)
    # timing_wait made a stopping fault: records starting away from the axes' positions make
    # steps wait for pulse timing, and the first wait kills the motion in that very cycle.
    await drv.write("FAULT_STOP_ENABLE", **{f.name: 1 for f in REGMAP.by_name("FAULT").fields})
    await stream(drv, random_records(rng, 8, VMAX_STEPS_TICK, True), poll_s=0.0005)
    await wait_idle(drv, 0.0005)
    rep["wait_stop_faults"] = sorted(await drv.faults())
    rep["wait_stop_cause"] = (await drv.fault_cause())["source"]
    await drv.clear_faults()
    await drv.bus.sleep(0.0002)
    await snapshot(drv)  # the final state
    return rep


def replay(session: Session, end_cycle: int) -> tuple[CoreModel, list[str]]:
    """The same transactions and pin changes into the model; mismatching answers."""
    core = CoreModel(CLK_HZ, TICK_LOG2, AXES, FIFO_DEPTH)
    events: list[tuple[int, int, object]] = [(c, 0, (n, v)) for c, n, v in session.pins]
    events += [(t.cycle, 1, t) for t in session.txs]
    events.sort(key=lambda e: (e[0], e[1]))
    bad = []
    for c, kind, ev in events:
        if kind == 0:
            core.set_pin(c, *ev)
        elif ev.op == "write":
            ok = core.write(c, ev.addr, ev.value)
            if ok != ev.ok:
                bad.append(f"write 0x{ev.addr:03x}=0x{ev.value:08x} at {c}: model ok={ok}, "
                           f"RTL ok={ev.ok}")
        else:
            data, ok = core.read(c, ev.addr)
            if (data, ok) != (ev.value, ev.ok):
                reg = REGMAP.at(ev.addr & ~3)
                bad.append(f"read {reg.name if reg else hex(ev.addr)} at {c}: model "
                           f"0x{data:08x} ok={ok}, RTL 0x{ev.value:08x} ok={ev.ok}")
    core.run_until(end_cycle)
    return core, bad


@cocotb.test()
async def bus_timing(dut: Any) -> None:
    """The transaction timing ``sim.model.bus.ModelBus`` assumes: back-to-back transactions 3
    cycles apart with the strobe 1 cycle after the call's edge; after a timer, on that edge."""
    tb = TB(dut)
    await tb.reset()
    calls = []
    for _ in range(3):
        calls.append(tb.pins.cycle_now())
        await tb.bus.write(0x30, 7)
        calls.append(tb.pins.cycle_now())
        await tb.bus.read(0x30)
    await tb.bus.sleep(10 * PERIOD_NS * 1e-9)
    calls.append(tb.pins.cycle_now())
    await tb.bus.read(0x30)
    await tb.bus.sleep(PERIOD_NS // 4 * 1e-9)  # mid-cycle: the next edge
    calls.append(tb.pins.cycle_now())
    await tb.bus.read(0x30)
    tb.stamp()
    strobes = [t.cycle for t in tb.session.txs]
    want = [c + 1 for c in calls[:-2]] + [calls[-2], calls[-1] + 1]
    assert strobes == want, f"strobe cycles {strobes}, ModelBus assumes {want} (calls {calls})"


@cocotb.test()
async def rtl_equals_model(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    rep = await host_session(tb)
    await ClockCycles(dut.clk, 50)
    end = tb.pins.cycle_now()
    tb.stamp()
    core, bad = replay(tb.session, end)
    mism = []
    n_edges = 0
    for a in range(AXES):
        tr = tb.pins.traces[a]
        rises = [c for c in tr.rises if c < end]
        dirs = [d for d in tr.dir_changes if d[0] < end]
        m_rises, m_dirs = core.step_edges(a), core.dir_edges(a)
        n_edges += len(rises) + len(dirs)
        if rises != m_rises:
            i = next((k for k, (x, y) in enumerate(zip(rises, m_rises, strict=False))
                      if x != y),
                     min(len(rises), len(m_rises)))
            mism.append(f"axis {a} step rises: RTL {len(rises)}, model {len(m_rises)}, first "
                        f"difference #{i}: RTL {rises[i:i + 3]} model {m_rises[i:i + 3]}")
        if dirs != m_dirs:
            mism.append(f"axis {a} dir changes: RTL {dirs[:3]}... ({len(dirs)}), model "
                        f"{m_dirs[:3]}... ({len(m_dirs)})")
    fault_reg = REGMAP.by_name("FAULT")
    seen = 0
    for t in tb.session.txs:
        if t.op == "read" and t.addr == fault_reg.offset:
            seen |= t.value
    figures = {"clk_hz": CLK_HZ, "tick_log2": TICK_LOG2, "fifo_depth": FIFO_DEPTH,
               "segments": N_SEG, "jumps": JUMPS, "cycles": end,
               "transactions": len(tb.session.txs), "pin_events": len(tb.session.pins),
               "edges_compared": n_edges, "read_mismatches": len(bad),
               "edge_mismatches": len(mism), "stream_faults": len(rep["faults"]),
               "wait_stop_faults": rep["wait_stop_faults"],
               "wait_stop_cause": rep["wait_stop_cause"],
               "faults_seen": sorted(k for k, v in fault_reg.unpack(seen).items() if v),
               "steps_per_axis": [len(t.rises) for t in tb.pins.traces]}
    dut._log.info("FIGURES %s", json.dumps(figures))
    if FIGURES:
        Path(FIGURES).write_text(json.dumps(figures, indent=1))
        # the whole session, to replay into the model offline (debugging)
        Path(FIGURES).with_suffix(".session.json").write_text(json.dumps({
            "txs": [[t.op, t.addr, t.value, t.ok, t.cycle] for t in tb.session.txs],
            "pins": tb.session.pins, "end": end}))
    assert min(figures["steps_per_axis"]) > 100, f"too little motion to compare: {figures}"
    want_seen = {"estop", "limit", "alarm", "watchdog", "bad_value", "timing_wait"}
    assert want_seen <= set(figures["faults_seen"]), f"session missed faults: {figures}"
    tw_source = [f.name for f in fault_reg.fields].index("timing_wait") + 1
    assert figures["wait_stop_cause"] == tw_source, f"timing_wait did not stop: {figures}"
    assert not bad, f"{len(bad)} reads differ, first: {bad[:5]}"
    assert not mism, f"edge mismatches: {mism}"
