"""Link faults (issue 5, item 12): ``sim.faulty_bus.FaultyBus`` and ``sw.link.CheckedLink``.

Host-only tests use a small fake fabric (a register file with a word-counting FIFO) to pin the
adapter's behaviour and the link's detection logic; ``test_link_faults_on_rtl`` runs
``cocotb_tests/reliability_link_tb.py`` on the real MotionCore RTL (lossy configuration,
dropped / duplicated segment words with abort and exact restart, dead link stopped by the
fabric's watchdog); ``test_link_faults_on_the_golden_model`` runs the same host code on the
full-core golden model (``sim.model.core`` through ``ModelBus``).
"""

from __future__ import annotations

import asyncio
import json

import pytest

from hdl.top import MotionCore
from sim.faulty_bus import FaultyBus, LinkTimeout
from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sim.runner import run_cocotb
from sw.bus import BusError
from sw.driver import AxisConfig, CoreInfo, MotionDriver
from sw.formats import ACC_FRAC, D1, P0, record_words
from sw.link import CheckedLink, LinkError
from sw.regmap import REGMAP
from sw.segments import SegmentRecord, pack

W = record_words(REGMAP.axes)
OFF = {name: REGMAP.by_name(name).offset for name in
       ("SEG_DATA", "FIFO_LEVEL", "SEG_DONE", "STATUS", "CTRL", "FAULT", "OUTPUTS",
        "WDT_PERIOD")}


class FakeFabric:
    """Register file: RW registers store, SEG_DATA counts words into whole records,
    CTRL.abort flushes, CTRL.start sets STATUS.state = 1 (nothing ever executes)."""

    def __init__(self) -> None:
        self.regs: dict[int, int] = {}
        self.words = 0
        self.writes: list[tuple[int, int]] = []
        self.slept_s = 0.0

    async def read(self, addr: int) -> int:
        if addr == OFF["FIFO_LEVEL"]:
            return self.words // W
        return self.regs.get(addr, 0)

    async def write(self, addr: int, value: int) -> None:
        self.writes.append((addr, value))
        if addr == OFF["SEG_DATA"]:
            self.words += 1
        elif addr == OFF["CTRL"]:
            if value & 4:
                self.words = 0
                self.regs[OFF["STATUS"]] = 0
            elif value & 1:
                self.regs[OFF["STATUS"]] = 1
        else:
            self.regs[addr] = value

    async def sleep(self, seconds: float) -> None:
        self.slept_s += seconds


def _link(fabric: FakeFabric, **faults: object) -> tuple[FaultyBus, CheckedLink]:
    bus = FaultyBus(fabric, **faults)
    drv = MotionDriver(bus)
    drv.info = CoreInfo(axes=4, clk_hz=1_000_000, tick_log2=6, fifo_depth_records=16,
                        version=(0, 1))
    return bus, CheckedLink(drv)


def test_faulty_bus_seeded_and_counted() -> None:
    async def run(seed: int) -> tuple[list, list, FakeFabric]:
        fab = FakeFabric()
        bus = FaultyBus(fab, seed, p_drop=0.2, p_delay=0.2, p_duplicate=0.2)
        got = []
        for i in range(300):
            await bus.write(OFF["OUTPUTS"], i)
            try:
                got.append(await bus.read(OFF["OUTPUTS"]))
            except LinkTimeout:
                got.append(None)
        return bus.log, got, fab

    log1, got1, fab = asyncio.run(run(7))
    log2, got2, _ = asyncio.run(run(7))
    log3, _, _ = asyncio.run(run(8))
    assert log1 == log2 and got1 == got2, "same seed, different faults"
    assert log1 != log3, "different seeds, same faults"
    n = {k: sum(1 for _, _, kind in log1 if kind == k) for k in ("drop", "delay", "duplicate")}
    assert all(80 <= 600 * 0.2 - 40 <= v + 40 for v in n.values()), n  # ~120 each of 600
    writes_dropped = sum(1 for op, _, k in log1 if op == "write" and k == "drop")
    writes_duped = sum(1 for op, _, k in log1 if op == "write" and k == "duplicate")
    assert len(fab.writes) == 300 - writes_dropped + writes_duped, (len(fab.writes), n)
    assert fab.slept_s > 0 and got1.count(None) == sum(
        1 for op, _, k in log1 if op == "read" and k == "drop")
    assert isinstance(LinkTimeout("read", 4), BusError)


def test_faulty_bus_script_only_and_validation() -> None:
    fab = FakeFabric()
    bus = FaultyBus(fab, 1, only={OFF["SEG_DATA"]}, script={2: "drop", 3: "duplicate"})

    async def run() -> None:
        for i in range(6):
            await bus.write(OFF["SEG_DATA"], i)
            await bus.write(OFF["OUTPUTS"], i)  # never eligible

    asyncio.run(run())
    seg = [v for a, v in fab.writes if a == OFF["SEG_DATA"]]
    assert seg == [0, 1, 3, 3, 4, 5], seg
    for kw, msg in (({"p_drop": 1.5}, "p_drop must be a probability in 0..1, not 1.5"),
                    ({"p_drop": 0.6, "p_delay": 0.6}, "sum to at most 1"),
                    ({"script": {0: "flip"}}, "script[0] must be one of"),
                    ({"max_delay_s": 0}, "max_delay_s must be a positive")):
        with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace("]", r"\]")):
            FaultyBus(fab, 1, **kw)


@pytest.mark.parametrize(("kind", "word"), [("drop", 0), ("drop", W - 1), ("drop", W + 3),
                                            ("duplicate", 0), ("duplicate", W - 2),
                                            ("duplicate", W - 1), ("duplicate", 2 * W + 5)])
def test_framing_detects_every_single_word_fault(kind: str, word: int) -> None:
    fab = FakeFabric()
    _, link = _link(fab, seed=1, only={OFF["SEG_DATA"]}, script={word: kind})
    words = list(range(3 * W))
    with pytest.raises(LinkError, match="segment framing lost"):
        asyncio.run(link.push_records(words, W))
    assert fab.words == 0 and link.stats.framing_errors == 1 and link.stats.aborts == 1


def test_clean_link_pushes_and_verifies() -> None:
    fab = FakeFabric()
    _, link = _link(fab, seed=1)
    asyncio.run(link.push_records(list(range(4 * W)), W))
    asyncio.run(link.write_verified("WDT_PERIOD", cycles=1234))
    assert fab.words == 4 * W and link.stats.detections == 0
    assert fab.regs[OFF["WDT_PERIOD"]] == 1234


def test_lost_writes_and_reads_are_retried() -> None:
    fab = FakeFabric()
    _, link = _link(fab, seed=3, p_drop=0.3)
    for v in range(40):
        asyncio.run(link.write_verified("WDT_PERIOD", cycles=v))
        assert fab.regs.get(OFF["WDT_PERIOD"], 0) == v  # 0 is also the unwritten value
    assert link.stats.readback_mismatches > 0 and link.stats.read_retries > 0, link.stats


def test_dead_link_raises_link_error_naming_the_register() -> None:
    _, link = _link(FakeFabric(), seed=1, p_drop=1.0)
    with pytest.raises(LinkError, match=r"read of WDT_PERIOD: no answer"):
        asyncio.run(link.write_verified("WDT_PERIOD", cycles=5))
    with pytest.raises(LinkError, match="read of FAULT: no answer after 5 attempts"):
        asyncio.run(link.check_faults())


def test_lost_abort_and_start_are_repeated() -> None:
    fab = FakeFabric()
    bus, link = _link(fab, seed=1, only={OFF["CTRL"]}, script={0: "drop", 1: "drop"})
    asyncio.run(link.push_records(list(range(2 * W)), W))
    asyncio.run(link.start())
    assert fab.regs[OFF["STATUS"]] == 1 and link.stats.start_retries == 2
    bus.script = {3: "drop"}  # CTRL transactions 0..2 were the starts
    asyncio.run(link.abort())
    assert fab.words == 0 and link.stats.abort_retries == 1
    with pytest.raises(Exception, match="queue at least one record first"):
        asyncio.run(link.start())


def test_link_faults_on_rtl() -> None:
    core = MotionCore(clk_hz=1_000_000, tick_log2=6, fifo_depth=16)
    build = run_cocotb("reliability_link", core, "cocotb_tests.reliability_link_tb",
                       hdl_clock_ns=1000,
                       extra_env={"PM_CLK_HZ": "1000000", "PM_TICK_LOG2": "6",
                                  "PM_FIFO_DEPTH": "16", "PM_SEED": "1"})
    fig = json.loads((build / "figures.json").read_text())
    assert fig["link_segments"]["detected"] == fig["link_segments"]["scenarios"] == 4, fig
    assert fig["link_config"]["plain_driver_wrong"] > 0, fig


def _constant_records(start: list[int], v_spt: float, n_records: int,
                      n_ticks: int) -> tuple[list[SegmentRecord], list[int]]:
    """Records at ``v_spt`` steps/tick on every axis from ``start``; exact end [steps]."""
    acc = [(s << ACC_FRAC) + (1 << (ACC_FRAC - 1)) for s in start]
    d1 = D1.to_int(v_spt)
    recs = []
    for i in range(n_records):
        p0 = tuple(x >> (ACC_FRAC - P0.frac) for x in acc)
        recs.append(SegmentRecord(n_ticks, i == n_records - 1, p0, (d1,) * 4, (0,) * 4,
                                  (0,) * 4))
        acc = [(p << (ACC_FRAC - P0.frac)) + n_ticks * (d1 << (ACC_FRAC - D1.frac)) for p in p0]
    return recs, [x >> ACC_FRAC for x in acc]


def test_link_faults_on_the_golden_model() -> None:
    """The same host code on the full-core golden model: a dead link is stopped by the
    fabric's watchdog within period + 2 cycles of the last kick that arrived and seen by the
    host when the link returns; a duplicated segment word is caught, aborted, and the restart
    runs exactly its own records (0 stale)."""
    core = CoreModel(clk_hz=1_000_000, tick_log2=6, axes=4, fifo_depth=16)
    bus = ModelBus(core, log=True)
    period = 500
    kick_addr = REGMAP.by_name("WDT_KICK").offset

    async def run() -> None:
        clean = MotionDriver(bus)
        await clean.connect()
        for a in range(4):
            await clean.configure_axis(a, AxisConfig(3, 3, 4, 3, 90_000.0, 6e4))
        await clean.set_enable(0xF)
        faulty = FaultyBus(bus, 5, p_drop=1.0, only={kick_addr, OFF["FAULT"]})
        faulty.enabled = False
        drv = MotionDriver(faulty)
        drv.info = clean.info
        link = CheckedLink(drv)
        await link.write_verified("WDT_PERIOD", cycles=period)
        await drv.kick()
        await clean.jog(0, 30_000.0, 1e7)
        await drv.kick()
        kick = max(c for op, c, addr, _, _ in bus.log if op == "write" and addr == kick_addr)
        faulty.enabled = True  # kicks and FAULT reads are lost from now on
        lost = 0
        for _ in range(12):
            await drv.kick()
            try:
                await link.check_faults()
            except LinkError:
                lost += 1
            await bus.sleep(period / 4 * 1e-6)
        bus.run_to_now()
        off = [c for c, v in core.enable_changes if c > kick and v == 0]
        assert off and off[0] - kick <= period + 2, (kick, core.enable_changes[-3:])
        late = [c for c in core.step_edges(0) if c > kick + period + 2]
        assert not late and lost == 12, (late[:3], lost)
        faulty.enabled = False  # the link returns
        with pytest.raises(LinkError, match="watchdog"):
            await link.check_faults()
        await drv.kick()
        assert not await drv.clear_faults()
        await link.write_verified("WDT_PERIOD", cycles=0)
        pos = await clean.positions()
        done0 = (await clean.read("SEG_DONE"))["records"]
        recs, end = _constant_records(pos, 1.5, 4, 10)
        seg = FaultyBus(bus, 1, only={OFF["SEG_DATA"]}, script={W + 5: "duplicate"})
        drv2 = MotionDriver(seg)
        drv2.info = clean.info
        link2 = CheckedLink(drv2)
        with pytest.raises(LinkError, match="framing"):
            await link2.push_records(pack(recs), W)
        assert await clean.fifo_level() == 0
        await link2.push_records(pack(recs), W)
        await link2.start()
        await bus.sleep(50 * 64e-6)
        done = (await clean.read("SEG_DONE"))["records"] - done0
        got = await clean.positions()
        assert done == 4 and got == end, f"restart ran {done} records, ended {got}, plan {end}"

    asyncio.run(run())
