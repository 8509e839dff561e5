"""cocotb testbench: the whole MotionCore RTL against the full-core golden model, bit-exact.

A scripted host session (:mod:`cocotb_tests.core_model_session`: the project's
:class:`sw.driver.MotionDriver` over the AXI4-Lite bus) runs on the RTL: configuration, >= 200
random seeded segments of all axes with sign changes, zero moves and (one setting) position
jumps, streamed with refill, jogs (trapezoid and S-curve), a controlled stop, limit / E-stop /
alarm pin events, refused values, a watchdog expiry, a stop-enabled ``timing_wait``, fault
clears, and reads of every register during motion and at the end. The testbench records the
CSR strobe cycle of every transaction (from the rising edges of ``bvalid`` / ``rvalid``, which
come one cycle after the strobe: no callback per clock), every pin change and every step / dir
edge. The same transactions and pin changes are then replayed into
:class:`sim.model.core.CoreModel`, which must answer every read with the same word and produce
every step rise and dir change of every axis in the same cycle.

Parameters come from the environment (set by ``cocotb_tests/test_core_model.py``).
"""

from __future__ import annotations

import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cocotb
from cocotb.triggers import ClockCycles, RisingEdge, Timer
from cocotb.utils import get_sim_time

from cocotb_tests.core_model_session import AXES, host_session
from sim.cocotb_bus import CocotbAxiLiteBus
from sim.model.core import CoreModel
from sim.pins import StepMonitor
from sw.bus import BusError
from sw.driver import MotionDriver
from sw.regmap import REGMAP

CLK_HZ = int(os.environ.get("PM_CLK_HZ", "1000000"))
TICK_LOG2 = int(os.environ.get("PM_TICK_LOG2", "6"))
FIFO_DEPTH = int(os.environ.get("PM_FIFO_DEPTH", "32"))
AREA_FIRST = int(os.environ.get("PM_AREA_FIRST", "0"))  # the RTL's MotionCore(area_first=)
N_SEG = int(os.environ.get("PM_N_SEGMENTS", "200"))
SEED = int(os.environ.get("PM_SEED", "1"))
JUMPS = os.environ.get("PM_JUMPS", "0") == "1"
FIGURES = os.environ.get("PM_FIGURES", "")
PERIOD_NS = round(1e9 / CLK_HZ)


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


def replay(session: Session, end_cycle: int) -> tuple[CoreModel, list[str]]:
    """The same transactions and pin changes into the model; mismatching answers."""
    core = CoreModel(CLK_HZ, TICK_LOG2, AXES, FIFO_DEPTH, area_first=AREA_FIRST)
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


@cocotb.test(timeout_time=1, timeout_unit="ms")  # 30 us when it works; a lost handshake hangs
async def bus_timing(dut: Any) -> None:
    """The transaction timing ``sim.model.bus.ModelBus`` assumes: back-to-back transactions 4
    cycles apart with the strobe 2 cycles after the call's edge; after a timer, 1 cycle after
    that edge (the handshake is on it; the slave registers the beat)."""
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
    want = [c + 2 for c in calls[:-2]] + [calls[-2] + 1, calls[-1] + 2]
    assert strobes == want, f"strobe cycles {strobes}, ModelBus assumes {want} (calls {calls})"


@cocotb.test()
async def rtl_equals_model(dut: Any) -> None:
    tb = TB(dut)
    await tb.reset()
    rep = await host_session(tb, N_SEG, SEED, JUMPS)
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
