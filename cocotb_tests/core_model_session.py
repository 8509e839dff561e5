"""The scripted host session of the RTL-vs-model test (``cocotb_tests/core_model_tb.py``).

Pure host code over :class:`sw.driver.MotionDriver`: configuration, >= 200 random seeded
segments streamed with refill, jogs, a controlled stop, host aborts, limit / E-stop / alarm pin
events (through the testbench's ``set_pin``), refused values, a watchdog expiry, a stop-enabled
``timing_wait``, and full register snapshots along the way. The testbench records what the RTL
answered; the replay into the model must answer the same.
"""

from __future__ import annotations

import random
from typing import Any

from sw.bus import BusError
from sw.driver import AxisConfig, MotionDriver
from sw.formats import ACC_FRAC, D1, D2, D3, P0, record_words
from sw.regmap import REGMAP
from sw.segments import SegmentRecord, pack

__all__ = ["AXES", "TIMING", "VMAX_STEPS_TICK", "abort_sweep", "host_session", "random_records",
           "snapshot", "stream", "wait_idle"]

AXES = 4
TIMING = {"step_len": 2, "step_space": 3, "dir_setup": 4, "dir_hold": 3}
VMAX_STEPS_TICK = 4.0  # [steps/tick] largest record velocity; 1 step per 5 cycles is legal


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


async def abort_sweep(drv: MotionDriver, clk_hz: int, n: int = 20) -> None:
    """Host aborts against a step train at the pulse-timing limit: a hold record that starts
    300 steps ahead of axis 0, so a step rises every step_len + step_space cycles. The ``n``
    aborts meet the train at varied phases (each waits one clock longer, and the record
    starts at a tick), so the step edges around them pin down the cycle an abort acts in: a
    one-cycle difference shows wherever a rise falls in that cycle."""
    for k in range(n):
        here = await drv.positions()
        p0 = tuple(P0.to_int(x + (300 if a == 0 else 0) + 0.5) for a, x in enumerate(here))
        rec = SegmentRecord(40, True, p0, (0,) * AXES, (0,) * AXES, (0,) * AXES)
        await drv.push_words(pack([rec]))
        await drv.start()
        await drv.bus.sleep((600 + k) / clk_hz)
        await drv.abort()
        await drv.kick()
        await drv.clear_faults()  # timing_wait (flag only)
    await snapshot(drv)  # aborted


async def host_session(tb: Any, n_seg: int, seed: int, jumps: bool) -> dict:
    """The whole session; ``tb`` gives ``driver`` and ``async set_pin(name, value)``."""
    drv = tb.driver
    rng = random.Random(seed)
    info = await drv.connect()
    tick_hz = info.tick_hz
    for a in range(AXES):
        await drv.configure_axis(a, AxisConfig(**TIMING, max_rate_steps_s=VMAX_STEPS_TICK
                                               * 1.25 * tick_hz,
                                               stop_decel_steps_s2=0.02 * tick_hz**2))
    await drv.configure_inputs(3)
    await drv.write("IRQ_ENABLE", **{f.name: 1 for f in REGMAP.by_name("IRQ_ENABLE").fields})
    if jumps:
        # A non-default stop-enable set: bad_value (and, as by default, timing_wait, which
        # the jumps raise often) only flag, so a second register configuration is covered.
        await drv.write("FAULT_STOP_ENABLE", **{n: 1 for n in ("estop", "limit", "alarm",
                                                                "watchdog", "wiring",
                                                                "underrun", "overflow")})
    await drv.set_enable(0xF)
    await drv.set_watchdog(0.05)
    await drv.kick()
    recs = random_records(rng, n_seg, VMAX_STEPS_TICK, jumps)
    rep = await stream(drv, recs, poll_s=0.0007)
    await wait_idle(drv, 0.001)
    await drv.kick()
    await drv.clear_faults()  # the record stream's latched faults would refuse the jogs
    # Jogs: trapezoid on axis 0, S-curve on axis 1 (both at an acceleration below the stop
    # deceleration, so the ramp's three registers all differ), then a controlled stop.
    await drv.jog(0, 0.5 * tick_hz, 0.01 * tick_hz**2)
    await drv.jog(1, -0.3 * tick_hz, 0.01 * tick_hz**2, 0.0005 * tick_hz**3)
    await drv.bus.sleep(0.002)
    await snapshot(drv)  # mid-ramp
    moving = [await drv.velocity_steps_s(a) for a in (0, 1)]
    assert moving[0] > 0 > moving[1], f"the jogs did not start: {moving} steps/s"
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
    await abort_sweep(drv, info.clk_hz)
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
    # (longer than two of the area-first debouncers' 256-cycle ticks: it trips at any phase)
    await drv.bus.sleep(0.0006)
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
