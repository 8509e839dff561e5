"""Reliability item 12 (+ 9) on the whole MotionCore: host ↔ fabric link faults.

The host is :class:`sw.link.CheckedLink` over :class:`sw.driver.MotionDriver` over
:class:`sim.faulty_bus.FaultyBus` over the real AXI4-Lite master. Checks use the clean bus
underneath (the test's own view, never the host's): configuration through a lossy link ends
correct (and without the checks it does not); a single dropped or duplicated segment word is
caught before the record can run, the FIFO is aborted, and the restart executes exactly its
own records (0 stale); a dead link is stopped by the fabric's watchdog within period + 2
cycles, and the host sees it when the link returns. Run by ``tests/test_link_faults.py``.
"""

from __future__ import annotations

import random
from typing import Any

import cocotb

from cocotb_tests.reliability_tb import (
    AXES,
    SEED,
    TICK,
    RelTB,
    now_cycle,
    random_program,
    record_figures,
)
from sim.faulty_bus import FaultyBus
from sw import formats
from sw.driver import AxisConfig, MotionDriver
from sw.formats import record_words
from sw.link import CheckedLink, LinkError
from sw.regmap import REGMAP

W = record_words(AXES)
SEG_DATA = REGMAP.by_name("SEG_DATA").offset


async def _link(tb: RelTB, **faults: Any) -> tuple[FaultyBus, CheckedLink]:
    info = tb.drv.info or await tb.drv.connect()
    faulty = FaultyBus(tb.bus, **faults)
    drv = MotionDriver(faulty)
    drv.info = info
    return faulty, CheckedLink(drv)


def _cfg(a: int) -> AxisConfig:
    return AxisConfig(step_len=2 + a, step_space=3 + a, dir_setup=4 + a, dir_hold=5 + a,
                      max_rate_steps_s=50_000.0 + 1000 * a, stop_decel_steps_s2=4e4 + 1e3 * a)


async def _config_errors(tb: RelTB, drv: MotionDriver) -> list[str]:
    """Registers of the 4 axes not holding ``_cfg`` (read on the clean bus)."""
    bad = []
    for a in range(AXES):
        cfg = _cfg(a)
        for name in ("step_len", "step_space", "dir_setup", "dir_hold"):
            got = (await tb.drv.read(f"AXIS{a}_{name.upper()}"))["cycles"]
            if got != getattr(cfg, name):
                bad.append(f"AXIS{a}_{name.upper()}={got}")
        vmax = drv.per_tick(formats.VMAX, cfg.max_rate_steps_s, 1, "max_rate_steps_s")
        if (await tb.drv.read(f"AXIS{a}_VMAX"))["value"] != vmax:
            bad.append(f"AXIS{a}_VMAX")
    return bad


@cocotb.test()
async def lossy_configuration(dut: Any) -> None:
    """Drops, delays and duplicates on every transaction: checked configuration ends right;
    the same configuration through the plain driver over the same kind of link does not."""
    tb = RelTB(dut)
    await tb.reset()
    faults = {"p_drop": 0.15, "p_delay": 0.15, "p_duplicate": 0.1, "max_delay_s": 20e-6}
    plain_bus, _ = await _link(tb, seed=SEED * 11, **faults)
    plain = MotionDriver(plain_bus)
    plain.info = tb.drv.info
    try:
        for a in range(AXES):
            await plain.configure_axis(a, _cfg(a))
        plain_bad = await _config_errors(tb, plain)
    except Exception as exc:  # a lost read answer: the plain driver just fails
        plain_bad = [f"{type(exc).__name__}: {exc}"]
    assert plain_bad, "the lossy link changed nothing: this test could not fail"
    await tb.reset()
    faulty, link = await _link(tb, seed=SEED * 12, **faults)
    for a in range(AXES):
        await link.configure_axis(a, _cfg(a))
    bad = await _config_errors(tb, link.drv)
    assert not bad, f"checked configuration left {bad}; faults {faulty.counts()}"
    assert link.stats.detections > 0, f"no fault detected; injected {faulty.counts()}"
    record_figures("link_config", {"scenarios": 1, "faults": sum(faulty.counts().values()),
                                   "injected": faulty.counts(), "violations": 0,
                                   "pulses_checked": tb.mon.checked_pulses,
                                   "detected": link.stats.detections,
                                   "plain_driver_wrong": len(plain_bad)})


async def _restart_exact(tb: RelTB, link: CheckedLink, rng: random.Random, k: int) -> None:
    """After an abort: a new program from where the axes are runs exactly its own records."""
    pos = await tb.drv.positions()
    done0 = (await tb.drv.read("SEG_DONE"))["records"]
    prog = random_program(rng, 5, 3.0, start_steps=pos)
    await link.push_records(prog.words, W)
    await link.start()
    await tb.cycles((prog.ticks + 4) * TICK)
    done = (await tb.drv.read("SEG_DONE"))["records"] - done0
    end = await tb.drv.positions()
    assert done == len(prog.records) and end == prog.end_steps, (
        f"case {k}: restart ran {done} records (own {len(prog.records)}), ended at {end}, "
        f"planned {prog.end_steps}")


@cocotb.test()
async def segment_word_faults_framed(dut: Any) -> None:
    """One dropped or duplicated SEG_DATA word, before the start or while streaming: the
    framing check raises, the FIFO is aborted (motion stops), 0 stale records run later."""
    rng = random.Random(SEED * 13)
    tb = RelTB(dut)
    cases, detected = 0, 0
    for kind in ("drop", "duplicate"):
        for running in (False, True):
            await tb.reset()
            await tb.configure()
            n0 = tb.mon.total_rises()
            first = random_program(rng, 10, 3.0)
            word = rng.randint(W, 6 * W - 1) if running else rng.randint(0, 3 * W - 1)
            faulty, link = await _link(tb, seed=SEED, only={SEG_DATA}, script={word: kind})
            try:
                if running:  # two records queued and started, then the rest streamed
                    await link.push_records(first.words[: 2 * W], W)
                    await link.start()
                    await link.push_records(first.words[2 * W :], W)
                else:
                    await link.push_records(first.words, W)
            except LinkError:
                detected += 1
            else:
                raise AssertionError(f"{kind} of word {word} (running={running}) undetected")
            assert faulty.counts()[kind] == 1, faulty.log
            assert await tb.drv.fifo_level() == 0 and await tb.state() == 0
            await tb.cycles(2 * TICK)
            if not running:
                assert tb.mon.total_rises() == n0, "a record ran before the start"
            await _restart_exact(tb, link, rng, cases)
            cases += 1
    tb.assert_no_violations()
    record_figures("link_segments", {"scenarios": cases, "faults": cases, "violations": 0,
                                     "pulses_checked": tb.mon.checked_pulses,
                                     "detected": detected, "stale_records_run": 0})


@cocotb.test()
async def dead_link_watchdog(dut: Any) -> None:
    """The link dies while an axis jogs: the fabric's watchdog stops motion within period + 2
    cycles of the last kick that arrived; the host's reads fail (LinkError) while the link is
    down and show the watchdog fault when it returns; no motion without a new start."""
    tb = RelTB(dut)
    reactions = []
    for k, period in enumerate((300, 700)):
        await tb.reset()
        await tb.configure()
        faulty, link = await _link(tb, seed=SEED, p_drop=1.0)
        faulty.enabled = False
        await link.write_verified("WDT_PERIOD", cycles=period)
        await link.drv.kick()
        await tb.jog(0, 3.0)
        await link.drv.kick()
        kick = tb.bvalid_stamps[-1]
        faulty.enabled = True  # the link dies
        host_saw = 0
        while now_cycle() < kick + 3 * period:
            await link.drv.kick()  # lost
            try:
                await link.check_faults()
            except LinkError:
                host_saw += 1
            await tb.cycles(period // 4)
        falls = [c for c, _ in tb.mon.enable_falls if c > kick]
        assert tb.enable_pins() == 0 and falls and max(falls) - kick <= period + 2, (
            f"case {k}: enables {tb.enable_pins():#x}, falls at +{[f - kick for f in falls]}")
        assert not tb.mon.rises_after(kick + period + 2), f"case {k}: steps after expiry"
        assert host_saw > 0, "host reads never failed while the link was down"
        reactions.append(max(falls) - kick - period)
        faulty.enabled = False  # the link returns
        try:
            await link.check_faults()
            raise AssertionError(f"case {k}: the host did not see the watchdog fault")
        except LinkError as exc:
            assert "watchdog" in str(exc), exc
        n = tb.mon.total_rises()
        await link.drv.kick()
        assert not await link.drv.clear_faults()
        await tb.cycles(period // 2)
        await link.drv.kick()
        assert tb.mon.total_rises() == n and await tb.state() == 0, "motion without a start"
        await link.write_verified("WDT_PERIOD", cycles=0)
    tb.assert_no_violations()
    record_figures("link_dead", {"scenarios": len(reactions), "faults": len(reactions),
                                 "violations": 0, "pulses_checked": tb.mon.checked_pulses,
                                 "reaction_minus_period_cycles": [min(reactions),
                                                                  max(reactions)]})
