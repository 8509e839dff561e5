"""Reliability items 6 and 8 (+ 9) on the whole MotionCore: FIFO underrun and overflow, and
bad values over the bus (zero step timing, records beyond VMAX, a rate beyond what the pulse
timing allows, a jog beyond VMAX).

Every test ends by asserting the always-on pulse monitor saw 0 violations. Figures go to
``figures.json`` in the run folder.
"""

from __future__ import annotations

import random
from typing import Any

import cocotb

from cocotb_tests.reliability_tb import (
    AXES,
    FIFO_DEPTH,
    SEED,
    TICK,
    TIMING,
    RelTB,
    constant_program,
    decel_ratio,
    now_cycle,
    random_program,
    record_figures,
    sample_velocity,
)
from sw.driver import FAULT_NAMES
from sw.formats import D1, record_words
from sw.segments import SegmentRecord, pack

W = record_words(AXES)
FLAG_ONLY = {n: 1 for n in FAULT_NAMES if n != "timing_wait"}  # FAULT_STOP_ENABLE reset


def _source(name: str) -> int:
    return FAULT_NAMES.index(name) + 1


@cocotb.test()
async def underrun_controlled_stop(dut: Any) -> None:
    """Item 6: the FIFO runs dry at speed (no ``last`` record) with underrun configured as a
    controlled stop: every axis decelerates at STOP_DECEL (not faster, not dead), underrun
    is flagged and named, the core ends idle with enables off."""
    tb = RelTB(dut)
    v, decel = [3.0, -2.5, 2.0, -1.5], 0.25
    await tb.reset()
    await tb.configure(decel_spt2=decel)
    await tb.drv.write("FAULT_REACTION", underrun=1)
    prog = constant_program(v, 4, 10, last=False)
    await tb.drv.push_words(prog.words)
    await tb.drv.start()
    await tb.cycles((prog.ticks - 1) * TICK)
    samples = await sample_velocity(tb, 0, 6, 4 * TICK)
    await tb.cycles(4 * TICK)
    faults = await tb.faults()
    cause = await tb.drv.fault_cause()
    assert "underrun" in faults and cause["source"] == _source("underrun"), (faults, cause)
    assert await tb.state() == 0 and tb.enable_pins() == 0, "not idle / enables on after stop"
    ratio, whole = decel_ratio(samples, decel)
    assert ratio <= 1.0 and whole and samples[-1][1] == 0, (
        f"decel bound ratio {ratio:.2f}, whole steps of {decel}: {whole}; {samples}")
    extra = []
    for a in range(AXES):
        pos = await tb.drv.position(a)
        want = abs(v[a]) * abs(v[a]) / (2 * decel)
        extra.append(abs(pos - prog.end_steps[a]))
        assert abs(extra[-1] - want) <= 3, (
            f"axis {a}: {extra[-1]} steps after the dry FIFO (end {prog.end_steps[a]}, "
            f"pos {pos}), a controlled stop from {v[a]} at {decel} takes {want}")
    tb.assert_no_violations()
    record_figures("underrun", {"scenarios": 1, "faults": 1, "violations": 0,
                                "pulses_checked": tb.mon.checked_pulses,
                                "decel_limit_spt2": decel, "decel_bound_ratio": ratio,
                                "stop_steps": extra})


@cocotb.test()
async def underrun_with_reset_reaction(dut: Any) -> None:
    """Item 6 with FAULT_REACTION at its reset value (underrun = controlled stop): the FIFO
    running dry at speed is flagged and the axis decelerates instead of stopping dead."""
    tb = RelTB(dut)
    await tb.reset()
    await tb.configure(decel_spt2=0.25)
    prog = constant_program([3.0, 0.0, 0.0, 0.0], 3, 10, last=False)
    await tb.drv.push_words(prog.words)
    await tb.drv.start()
    await tb.cycles((prog.ticks + 16) * TICK)
    assert "underrun" in await tb.faults() and await tb.state() == 0
    extra = abs(await tb.drv.position(0) - prog.end_steps[0])
    assert extra > 0, "the axis stopped dead at the underrun (0 steps past the last record)"
    tb.assert_no_violations()
    record_figures("underrun_reset_reaction", {"stop_steps_axis0": extra,
                                               "controlled_would_be": 18})


@cocotb.test()
async def overflow_refused_queue_intact(dut: Any) -> None:
    """Item 6: SEG_DATA writes into a full FIFO are refused and flagged; the records already
    queued execute exactly (flag-only overflow), and with the reset reaction the overflow
    stops and flushes (nothing stale runs later)."""
    rng = random.Random(SEED * 606)
    tb = RelTB(dut)
    refused = 0
    for flag_only in (True, False):
        await tb.reset()
        await tb.configure()
        if flag_only:
            await tb.drv.write("FAULT_STOP_ENABLE", **{k: 1 for k in FLAG_ONLY
                                                       if k != "overflow"})
        prog = random_program(rng, FIFO_DEPTH, 3.0)
        junk = random_program(rng, 3, 3.0, start_steps=[500] * AXES)
        await tb.drv.push_words(prog.words)
        assert await tb.drv.fifo_level() == FIFO_DEPTH
        await tb.drv.push_words(junk.words)
        refused += len(junk.records)
        level = await tb.drv.fifo_level()
        assert "overflow" in await tb.faults(), f"flag_only={flag_only}: overflow not flagged"
        if flag_only:
            assert level == FIFO_DEPTH, f"level {level} after refused writes"
            assert not await tb.drv.clear_faults(["overflow"])
            await tb.drv.start()
            await tb.cycles((prog.ticks + 4) * TICK)
            pos = await tb.drv.positions()
            assert pos == prog.end_steps, (
                f"queued program ended at {pos}, planned {prog.end_steps}")
            assert not await tb.faults() and await tb.state() == 0
        else:
            assert level == 0, f"reset reaction: level {level}, expected a flush"
            assert not await tb.drv.clear_faults()
            t = now_cycle()
            await tb.drv.start()
            await tb.cycles(8 * TICK)
            stale = tb.mon.rises_after(t)
            assert not stale and await tb.drv.positions() == [0] * AXES, (
                f"{len(stale)} steps of stale records ran after the flush")
    tb.assert_no_violations()
    record_figures("overflow", {"scenarios": 2, "faults": 2, "violations": 0,
                                "pulses_checked": tb.mon.checked_pulses,
                                "records_refused": refused})


def _record(v: list[float], n: int, last: bool, p0: list[int] | None = None) -> SegmentRecord:
    p = p0 or [8] * AXES  # 0.5 step bias, 4 fraction bits
    return SegmentRecord(n, last, tuple(p), tuple(D1.to_int(x) for x in v), (0,) * AXES,
                         (0,) * AXES)


@cocotb.test()
async def bad_values_refused_or_flagged(dut: Any) -> None:
    """Item 8: zero step timing → bad_value (acts as 1); a record beyond VMAX → bad_value and
    not executed; a jog beyond VMAX → bad_value, refused; a rate beyond the pulse timing →
    timing_wait (steps delayed, timing kept), never silent. FAULT_CAUSE names the source."""
    tb = RelTB(dut)
    cases = 0
    # Zero step timing on each axis and each timing register.
    await tb.reset()
    await tb.configure()
    for a in range(AXES):
        for name in ("STEP_LEN", "STEP_SPACE", "DIR_SETUP", "DIR_HOLD"):
            await tb.drv.write(f"AXIS{a}_{name}", cycles=0)
            await tb.cycles(2)
            got = await tb.faults()
            cause = await tb.drv.fault_cause()
            assert got == {"bad_value"} and cause["source"] == _source("bad_value"), (
                f"AXIS{a}_{name} = 0: FAULT {got}, cause {cause}")
            await tb.drv.write(f"AXIS{a}_{name}", cycles=TIMING[name.lower()])
            assert not await tb.drv.clear_faults()
            cases += 1
    # A record whose increment is beyond VMAX (6 steps/tick): refused at its load.
    await tb.reset()
    await tb.configure(vmax_spt=6.0)
    ok = _record([2.0] * AXES, 10, False)
    bad = _record([2.0, 2.0, 7.5, 2.0], 10, True, [(20 << 4) + 8] * AXES)
    await tb.drv.push_words(pack([ok, bad]))
    await tb.drv.start()
    await tb.cycles(24 * TICK)
    got = await tb.faults()
    pos = await tb.drv.positions()
    assert "bad_value" in got and "timing_wait" not in got, f"record beyond VMAX: FAULT {got}"
    assert all(p <= 21 for p in pos), f"the refused record moved the axes to {pos}"
    cases += 1
    # A jog beyond VMAX: refused at jog_start.
    await tb.reset()
    await tb.configure(vmax_spt=6.0)
    await tb.jog(2, -6.5)
    await tb.cycles(4 * TICK)
    got = await tb.faults()
    assert "bad_value" in got and tb.mon.rises_after(now_cycle() - 4 * TICK, 2) == [], (
        f"jog beyond VMAX: FAULT {got}")
    assert await tb.state() == 0
    cases += 1
    # A legal record (below VMAX) faster than the pulse timing allows: 11 steps/tick needs
    # 11 * (3 + 3) = 66 cycles of a 64-cycle tick. Steps wait (timing kept), timing_wait flags it.
    await tb.reset()
    await tb.configure(vmax_spt=12.0)
    fast = _record([0.0, 0.0, 0.0, 11.0], 8, True)
    await tb.drv.push_words(pack([fast]))
    await tb.drv.start()
    await tb.cycles(12 * TICK)
    got = await tb.faults()
    assert got == {"timing_wait"}, f"rate beyond pulse timing: FAULT {got}"
    assert await tb.drv.position(3) == 88, f"axis 3 at {await tb.drv.position(3)}, planned 88"
    cases += 1
    tb.assert_no_violations()
    record_figures("bad_values", {"scenarios": cases, "faults": cases, "violations": 0})
