"""The host driver (:class:`sw.driver.MotionDriver`) against the full-core golden model.

Everything goes through :class:`sim.model.bus.ModelBus`, so these are the same register
sequences the driver sends to the RTL; the RTL-vs-model equivalence of those sequences is
``cocotb_tests/test_core_model.py``. Expected values come from the plan, the register map
and physics (v^2 / 2a), never from the model.
"""

from __future__ import annotations

import asyncio
import random
import time
from collections.abc import Awaitable, Callable

import numpy as np
import pytest

from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sim.model.watchdog import predict_watchdog
from sw import formats
from sw.bus import BusError
from sw.driver import AxisConfig, DriverError, MotionDriver
from sw.formats import ACC_FRAC, record_words
from sw.regmap import REGMAP, Access
from sw.segments import pack, quantise, records_positions
from sw.spline import bspline_trajectory

CLK_HZ = 1_000_000
TICK_LOG2 = 6
TICK_HZ = CLK_HZ / 2**TICK_LOG2
AXES = 4
FAST = AxisConfig(step_len=1, step_space=1, dir_setup=1, dir_hold=1,
                  max_rate_steps_s=100_000, stop_decel_steps_s2=2e6)


def session(body: Callable[[MotionDriver, ModelBus], Awaitable[None]], *, depth: int = 16,
            tick_log2: int = TICK_LOG2, clk_hz: int = CLK_HZ) -> ModelBus:
    """Run ``body(driver, bus)`` on a fresh model (connected, axes configured, enabled)."""
    bus = ModelBus(CoreModel(clk_hz, tick_log2, AXES, depth), log=True)
    drv = MotionDriver(bus)

    async def main() -> None:
        await drv.connect()
        for a in range(AXES):
            await drv.configure_axis(a, FAST)
        await drv.set_enable(0xF)
        await body(drv, bus)

    asyncio.run(main())
    return bus


async def vel_samples(drv: MotionDriver, bus: ModelBus, axis: int, n: int, dt_s: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(time [s], velocity [steps/s]) read from ``AXISn_VEL`` every ``dt_s``.

    The velocity changes once per tick (each axis' ramp step a few cycles after the tick,
    time-shared), so every sample is read in the middle of a tick, cycle ``j T + T / 2``, and
    timed as tick ``j``; host time would add up to one tick of error per interval.
    """
    t, v = [], []
    period = 2**TICK_LOG2
    for _ in range(n):
        await bus.sleep(dt_s)
        c = bus.cycle
        target = c + (period // 2 - c) % period
        # after a sleep that ends on an edge, the strobe falls in the cycle the host is in
        await bus.sleep((target - c) / CLK_HZ)
        raw = await drv.read_wide(f"AXIS{axis}_VEL")
        _, cycle, *_ = bus.log[-2]  # the LO read (it latches HI): its strobe cycle
        t.append((cycle // 2**TICK_LOG2) / TICK_HZ)
        assert cycle % period == period // 2, (cycle, target)
        v.append(raw / 2**ACC_FRAC * TICK_HZ)
    return np.array(t), np.array(v)


async def stream(drv: MotionDriver, bus: ModelBus, words: list[int], poll_s: float) -> dict:
    """``MotionDriver.play``'s refill loop, but a ``timing_wait`` warning does not end it.

    Real quantised trajectories raise ``timing_wait`` now and then: a record's exact start
    value may sit a hair across a half-step boundary from where the previous record ended, so
    the commanded position flickers by one step for a cycle while a pulse is still high. The
    bit is a warning (not stop-enabled by default), but ``play`` raises on any FAULT bit.
    """
    w = record_words(AXES)
    depth = drv.info.fifo_depth_records
    pos, started, min_level, warnings = 0, False, None, 0
    while pos < len(words):
        level = await drv.fifo_level()
        if started:
            min_level = level if min_level is None else min(min_level, level)
        n = min((depth - level) * w, len(words) - pos)
        await drv.push_words(words[pos:pos + n])
        pos += n
        if not started:
            await drv.start()
            started = True
        await drv.kick()
        faults = await drv.faults()
        if faults - {"timing_wait"}:
            raise DriverError(f"fault while streaming: {sorted(faults)}")
        if faults:
            warnings += 1
            await drv.clear_faults(["timing_wait"])
        await bus.sleep(poll_s)
    return {"min_level": min_level, "warnings": warnings}


# --- configuration ---------------------------------------------------------------------------

def test_reset_values_and_configuration_round_trip() -> None:
    got: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        got["info"] = drv.info
        cfg = AxisConfig(step_len=3, step_space=4, dir_setup=5, dir_hold=6,
                         max_rate_steps_s=5000, stop_decel_steps_s2=1e5)
        await drv.configure_axis(2, cfg)
        got["timing"] = [(await drv.read(f"AXIS2_{n}"))["cycles"]
                         for n in ("STEP_LEN", "STEP_SPACE", "DIR_SETUP", "DIR_HOLD")]
        got["vmax"] = (await drv.read("AXIS2_VMAX"))["value"]
        got["decel"] = (await drv.read("AXIS2_STOP_DECEL"))["value"]
        got["other"] = (await drv.read("AXIS3_STEP_LEN"))["cycles"]
        await drv.configure_faults({"limit": "controlled"})
        got["reaction"] = await drv.read("FAULT_REACTION")

    def fresh_reads() -> dict:
        bus = ModelBus(CoreModel(CLK_HZ, TICK_LOG2, AXES, 16))

        async def main() -> dict:
            return {r.name: await bus.read(r.offset) for r in REGMAP}

        return asyncio.run(main())

    session(body)
    info = got["info"]
    assert (info.axes, info.clk_hz, info.tick_log2, info.fifo_depth_records) == (
        AXES, CLK_HZ, TICK_LOG2, 16), info
    assert got["timing"] == [3, 4, 5, 6], got["timing"]
    assert got["vmax"] == round(5000 / TICK_HZ * 2**formats.VMAX.frac), got["vmax"]
    assert got["decel"] == round(1e5 / TICK_HZ**2 * 2**formats.ACCEL.frac), got["decel"]
    assert got["other"] == FAST.step_len, got["other"]
    assert got["reaction"]["limit"] == 1 and got["reaction"]["estop"] == 0, got["reaction"]
    # Every register reads its documented reset value (CONFIG / CLK_HZ as built).
    reads = fresh_reads()
    for reg in REGMAP:
        if reg.name in ("CONFIG", "CLK_HZ"):
            continue
        assert reads[reg.name] == reg.reset & 0xFFFF_FFFF, (
            f"{reg.name} reads 0x{reads[reg.name]:08x}, reset 0x{reg.reset:08x}")
    cfg = REGMAP.by_name("CONFIG").unpack(reads["CONFIG"])
    assert cfg == {"axes": 4, "fifo_depth_log2": 4, "tick_log2": TICK_LOG2,
                   "frac_bits": ACC_FRAC}, cfg
    assert reads["CLK_HZ"] == CLK_HZ, reads["CLK_HZ"]


# --- streaming -----------------------------------------------------------------------------

def random_move(rng: np.random.Generator, n_pts: int) -> tuple[np.ndarray, np.ndarray]:
    """Waypoints [unit] of a 4-axis move with sign changes and an axis that rests a while."""
    q = np.cumsum(rng.uniform(-1.0, 1.0, (n_pts, AXES)), axis=0)
    q[0] = 0.0
    q[n_pts // 3: n_pts // 2, 3] = q[n_pts // 3, 3]  # a zero-move stretch on axis 3
    h = rng.uniform(0.02, 0.05, n_pts - 1)  # [s]
    return q, h


def test_stream_long_trajectory_refills_and_ends_on_plan() -> None:
    """Many more records than the FIFO holds: never overflows or underruns, ends exactly on
    the planned step of every axis; every record executed."""
    rng = np.random.default_rng(7)
    q, h = random_move(rng, 40)
    spu = np.array([100.0, 80.0, 120.0, 60.0])
    traj = bspline_trajectory(q, h)
    recs = quantise(traj, spu, TICK_HZ, n_max=16)
    words = pack(recs)
    depth = 16
    assert len(recs) > 10 * depth, len(recs)
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        out["report"] = await stream(drv, bus, words, poll_s=0.002)
        await drv.wait_idle(timeout_s=5.0, poll_s=0.002)
        out["pos"] = await drv.positions()
        out["faults"] = await drv.faults() - {"timing_wait"}
        out["done"] = (await drv.read("SEG_DONE"))["records"]

    bus = session(body, depth=depth)
    rep = out["report"]
    # The plan in steps: the records' exact integer end (sw.segments), within a step of the
    # float waypoint (the quantiser keeps the curve within 1/2 step, plus the rounding).
    want = [int(x) for x in records_positions(recs)[-1]]
    assert np.all(np.abs(np.array(want) - q[-1] * spu) < 1.0), (want, q[-1] * spu)
    assert out["pos"] == want, f"positions {out['pos']}, planned {want}"
    assert out["faults"] == set(), out["faults"]
    assert out["done"] == len(recs), f"{out['done']} records done of {len(recs)}"
    assert rep["min_level"] is not None and rep["min_level"] > 0, rep
    moved = [len(bus.core.step_edges(a)) for a in range(AXES)]
    assert all(m >= abs(w) for m, w in zip(moved, want, strict=True)), (moved, want)


# --- jogging and stopping ------------------------------------------------------------------

@pytest.mark.parametrize("jerk", [0.0, 2e6])
def test_jog_acceleration_within_limit(jerk: float) -> None:
    """Trapezoid and S-curve jogs: the measured acceleration never exceeds the limit and the
    axis reaches the target velocity, not sooner than v/a allows."""
    v_target, accel = 20_000.0, 2e5  # [steps/s], [steps/s^2]
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        t0 = bus.time_s
        await drv.jog(1, v_target, accel, jerk)
        out["t"], out["v"] = await vel_samples(drv, bus, 1, 150, 0.002)
        out["t"] -= t0
        await drv.jog_stop(1)
        await drv.wait_idle(1.0)

    bus = session(body)
    t, v = out["t"], out["v"]
    a_meas = np.diff(v) / np.diff(t)
    assert np.max(np.abs(a_meas)) <= accel * 1.001, (
        f"max |a| {np.max(np.abs(a_meas)):.0f} steps/s^2 > limit {accel:.0f}")
    assert abs(v[-1] - v_target) < 1.0, f"final velocity {v[-1]:.2f}, target {v_target}"
    t_reach = t[np.argmax(v >= v_target * 0.999)]
    t_min = v_target / accel + (accel / jerk if jerk else 0.0)
    assert t_reach >= 0.95 * t_min - 0.004, f"reached {v_target} at {t_reach:.4f} s < {t_min} s"
    if jerk:
        da = np.diff(a_meas) / np.diff(t[1:])
        assert np.max(np.abs(da)) <= jerk * 1.1, f"max |jerk| {np.max(np.abs(da)):.0f}"
    # The step pins agree with the velocity: edges' mean rate over the cruise window.
    rises = np.array(bus.core.step_edges(1)) / CLK_HZ
    cruise = rises[(rises > t[-20]) & (rises < t[-1])]
    rate = (len(cruise) - 1) / (cruise[-1] - cruise[0])
    assert abs(rate - v_target) / v_target < 0.01, f"pin rate {rate:.1f} steps/s"


def test_controlled_stop_distance_and_deceleration() -> None:
    """``stop`` during a jog: decelerates at STOP_DECEL to 0; distance v^2 / 2a."""
    v0, decel = 20_000.0, FAST.stop_decel_steps_s2
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        await drv.jog(0, v0, 1e6)
        await bus.sleep(0.05)
        p0 = await drv.position(0)
        await drv.stop()
        out["t"], out["v"] = await vel_samples(drv, bus, 0, 12, 0.001)
        await drv.wait_idle(1.0)
        out["d"] = await drv.position(0) - p0
        out["state"] = (await drv.status())["state"]
        out["faults"] = await drv.faults()

    session(body)
    want = v0**2 / (2 * decel)
    assert abs(out["d"] - want) <= 0.03 * want + 3, f"stop distance {out['d']}, v^2/2a {want}"
    a = np.diff(out["v"]) / np.diff(out["t"])
    assert np.max(np.abs(a)) <= decel * 1.001, f"max decel {np.max(np.abs(a)):.0f} > {decel}"
    assert out["state"] == 0 and out["faults"] == set(), out


def test_stop_and_abort_during_a_program() -> None:
    """``stop`` ends a streamed program early with a ramp; ``abort`` stops the pins at once
    and empties the FIFO; neither is a fault."""
    rng = np.random.default_rng(3)
    q, h = random_move(rng, 12)
    q *= 5
    spu = np.full(AXES, 100.0)
    traj = bspline_trajectory(q, h * 4)
    recs = quantise(traj, spu, TICK_HZ, n_max=16)
    words = pack(recs)
    out: dict = {"first_s": sum(r.n_ticks for r in recs[:16]) / TICK_HZ}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        w = record_words(AXES)
        await drv.push_words(words[: 16 * w])
        await drv.start()
        await bus.sleep(out["first_s"] / 2)
        await drv.abort()
        out["abort_cycle"] = bus.cycle
        out["after_abort"] = (await drv.status(), await drv.fifo_level())
        await bus.sleep(0.01)
        out["pos_abort"] = await drv.positions()
        await bus.sleep(0.02)
        out["pos_later"] = await drv.positions()
        await drv.push_words(words[: 16 * w])
        await drv.start()
        await bus.sleep(out["first_s"] / 2)
        await drv.stop()
        await drv.wait_idle(1.0)
        out["after_stop"] = (await drv.status(), await drv.fifo_level(), await drv.faults())

    bus = session(body)
    st, level = out["after_abort"]
    assert st["state"] == 0 and level == 0 and st["fifo_empty"] == 1, out["after_abort"]
    assert out["pos_abort"] == out["pos_later"], (out["pos_abort"], out["pos_later"])
    c = out["abort_cycle"]
    late = [e for a in range(AXES) for e in bus.core.step_edges(a) if c <= e < c + 20_000]
    assert late == [], f"step rises after the abort (cycle {c}): {late[:5]}"
    st, level, faults = out["after_stop"]
    assert st["state"] == 0 and level == 0 and faults == set(), out["after_stop"]


# --- faults --------------------------------------------------------------------------------

def _last_rise(bus: ModelBus) -> int:
    return max((e for a in range(AXES) for e in bus.core.step_edges(a)), default=-1)


def test_estop_kills_latches_and_clear_never_restarts() -> None:
    out: dict = {}
    debounce = 5

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        await drv.configure_inputs(debounce)
        await drv.jog(0, 20_000, 1e6)
        await bus.sleep(0.02)
        c_pin = bus.set_pin("estop_n", 0)
        out["c_pin"] = c_pin
        await bus.sleep(0.002)
        out["st"] = await drv.status()
        out["faults"] = await drv.faults()
        out["cause"] = await drv.fault_cause()
        out["still"] = await drv.clear_faults()  # pressed: stays
        bus.set_pin("estop_n", 1)
        await bus.sleep(0.001)
        out["cleared"] = await drv.clear_faults()
        p = await drv.positions()
        await bus.sleep(0.02)
        out["moved"] = [b - a for a, b in zip(p, await drv.positions(), strict=True)]
        out["st2"] = await drv.status()

    bus = session(body)
    kill = out["c_pin"] + 2 + debounce  # synchroniser + debounce: the conditioned level
    assert _last_rise(bus) <= kill, f"a step rose at {_last_rise(bus)}, E-stop active at {kill}"
    assert out["faults"] == {"estop"}, out["faults"]
    assert out["cause"]["source"] == 1, out["cause"]  # FAULT bit 0 + 1
    assert out["st"]["estop_in"] == 1 and out["st"]["enabled"] == 0, out["st"]
    assert "estop" in out["still"], out["still"]
    assert out["cleared"] == set(), out["cleared"]
    assert out["moved"] == [0] * AXES and out["st2"]["state"] == 0, out
    en = bus.core.enable_changes
    assert (kill, 0) in en, f"enable changes {en}, kill at {kill}"


def test_limit_switch_inhibits_toward_it_only() -> None:
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        await drv.jog(2, 10_000, 1e6)
        await bus.sleep(0.01)
        bus.set_pin("limit_max", 0b1011)  # axis 2 max switch opens (active low)
        await bus.sleep(0.002)
        out["faults"] = await drv.faults()
        out["cause"] = await drv.fault_cause()
        out["ax"] = await drv.read("AXIS2_AXIS_STATUS")
        out["after_clear"] = await drv.clear_faults()
        p = await drv.position(2)
        await drv.jog(2, -5_000, 1e6)  # away: allowed (the switch is still pressed)
        await bus.sleep(0.01)
        out["away"] = await drv.position(2) - p
        await drv.jog_stop(2)
        await drv.wait_idle(1.0)
        p = await drv.position(2)
        await drv.jog(2, 5_000, 1e6)  # toward the switch: inhibited
        await bus.sleep(0.01)
        out["toward"] = await drv.position(2) - p

    session(body)
    assert out["faults"] == {"limit"}, out["faults"]
    assert out["cause"] == {"source": 2, "axis": 2, "side": 1}, out["cause"]
    assert out["ax"]["limit_max"] == 1 and out["ax"]["inhibit_pos"] == 1, out["ax"]
    assert "limit" in out["after_clear"], out["after_clear"]  # still pressed
    assert out["toward"] == 0, f"moved {out['toward']} steps into the switch"
    assert out["away"] < -10, f"moved {out['away']} steps away from the switch"


def test_alarm_fault_records_axis() -> None:
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        bus.set_pin("alarm", 0b1101)  # axis 1 alarm (active low)
        await bus.sleep(0.002)
        out["faults"] = await drv.faults()
        out["cause"] = await drv.fault_cause()
        await drv.jog(0, 1000, 1e6)
        await bus.sleep(0.01)
        out["pos"] = await drv.position(0)

    session(body)
    assert out["faults"] == {"alarm"}, out["faults"]
    assert out["cause"] == {"source": 3, "axis": 1, "side": 0}, out["cause"]
    assert out["pos"] == 0, f"jogged {out['pos']} steps with an alarm latched"


def test_watchdog_expires_on_silence_only() -> None:
    out: dict = {}
    period_s = 0.002

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        await drv.set_watchdog(period_s)
        for _ in range(20):  # kicked in time: no fault
            await drv.kick()
            await bus.sleep(period_s / 2)
        out["kicked"] = await drv.faults()
        await drv.jog(3, 10_000, 1e6)
        await drv.kick()
        out["kick_cycle"] = bus.cycle
        await bus.sleep(3 * period_s)
        out["silent"] = await drv.faults()
        out["state"] = (await drv.status())["state"]
        await drv.kick()
        out["cleared"] = await drv.clear_faults()

    bus = session(body)
    assert out["kicked"] == set(), out["kicked"]
    assert out["silent"] == {"watchdog"} and out["state"] == 0, out
    assert out["cleared"] == set(), out["cleared"]
    # The kick pulse is in the cycle after the write's strobe (the call returned 2 cycles
    # after its strobe); expired, and the kill, from P + 1 cycles after the pulse.
    kick = out["kick_cycle"] - 2 + 1
    expiry = kick + round(period_s * CLK_HZ) + 1
    last = max(bus.core.step_edges(3))
    assert last <= expiry, f"step at {last} after the watchdog expiry {expiry}"


def test_fault_latency_in_cycles() -> None:
    """Cycle-exact chains through the register level, from the blocks' documented timing:
    watchdog expired P + 1 cycles after the kick pulse (the FAULT bit one cycle later), E-stop
    conditioned 2 + debounce cycles after the pin, no step rising after the kill cycle."""
    R = {r.name: r.offset for r in REGMAP}
    period = 100
    core = CoreModel(CLK_HZ, TICK_LOG2, AXES, 16)
    core.write(10, R["WDT_PERIOD"], period)
    core.write(20, R["WDT_KICK"], 1)  # kick pulse in cycle 21
    expired = 21 + period + 1
    assert core.read(expired, R["FAULT"]) == (0, True)
    assert core.read(expired + 1, R["FAULT"]) == (1 << 3, True)
    assert core.read(expired + 2, R["FAULT_CAUSE"]) == (4, True)  # watchdog = bit 3, + 1
    core.write(expired + 3, R["WDT_PERIOD"], 0)
    core.write(expired + 4, R["FAULT"], 0x1FF)
    assert core.read(expired + 6, R["FAULT"]) == (0, True)
    # E-stop: debounce 4, pin low in cycle p: conditioned (kill) from p + 2 + 4.
    core.write(300, R["DEBOUNCE"], 4)
    core.write(301, R["AXIS0_VMAX"], 1 << 30)
    core.write(302, R["AXIS0_JOG_VEL"], 1 << 24)  # 4 steps/tick: a step every 16 cycles
    core.write(303, R["AXIS0_JOG_ACCEL"], 1 << 28)
    core.write(304, R["AXIS0_AXIS_CTRL"], 1)
    core.write(305, R["ENABLE"], 0xF)
    core.run_until(5000)
    rises = core.step_edges(0)
    assert len(rises) > 50, len(rises)
    p = 5000  # the pin falls in cycle p, while the axis steps every 16 cycles
    core.set_pin(p, "estop_n", 0)
    kill = p + 2 + 4
    assert core.read(kill - 1, R["STATUS"])[0] >> 5 & 1 == 0
    assert core.read(kill, R["STATUS"])[0] >> 5 & 1 == 1  # estop_in
    core.run_until(kill + 2000)
    assert any(kill - 40 < r <= kill for r in core.step_edges(0)), "not stepping at the kill"
    late = [r for r in core.step_edges(0) if r > kill]
    assert late == [], f"rises after the kill cycle {kill}: {late[:3]}"
    assert core.enable_changes[-2:] == [(306, 0xF), (kill, 0)], core.enable_changes


def test_incremental_watchdog_matches_predict_watchdog() -> None:
    """The full-core model's incremental watchdog equals the block model's batch rule."""
    from sim.model.core import _Watchdog

    rng = random.Random(5)
    for _ in range(50):
        wd, kicks, periods, t = _Watchdog(), [], [], 0
        for _ in range(30):
            t += rng.randint(1, 40)
            if rng.random() < 0.25:
                p = rng.choice([0, 5, 10, 30])
                periods.append((t, p))
                wd.event(t, period=p)
            else:
                kicks.append(t)
                wd.event(t, kick=True)
        want = predict_watchdog(kicks, periods, period_init=0).expired
        got = [(c, wd.value(c)) for c in range(t + 60)]
        ref = [(c, 0) for c in range(t + 60)]
        level = 0
        changes = dict(want)
        for i, (c, _) in enumerate(ref):
            level = changes.get(c, level)
            ref[i] = (c, level)
        assert got == ref, f"kicks {kicks} periods {periods}: first diff " + str(
            next((g, r) for g, r in zip(got, ref, strict=True) if g != r))


# --- bad values -----------------------------------------------------------------------------

def test_bad_values_refused() -> None:
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        vmax = (await drv.read("AXIS0_VMAX"))["value"]
        await drv.write("AXIS0_JOG_VEL", value=vmax + 1 << (formats.VELOCITY.frac
                                                            - formats.VMAX.frac))
        await drv.write("AXIS0_JOG_ACCEL", value=1000)
        await drv.write("AXIS0_AXIS_CTRL", jog_start=1)
        await bus.sleep(0.005)
        out["jog"] = (await drv.faults(), await drv.position(0), await drv.status())
        await drv.clear_faults()
        await drv.write("AXIS1_STEP_LEN", cycles=0)
        await bus.sleep(0.001)
        out["zero"] = await drv.faults()
        out["zero_still"] = await drv.clear_faults()
        await drv.write("AXIS1_STEP_LEN", cycles=2)
        out["fixed"] = await drv.clear_faults()
        for name, addr, op in (("unmapped read", 0xFFC, "read"),
                               ("unmapped write", 0x800, "write"),
                               ("write to ID", 0x000, "write")):
            try:
                if op == "read":
                    await bus.read(addr)
                else:
                    await bus.write(addr, 1)
                out[name] = None
            except BusError as exc:
                out[name] = exc
        with pytest.raises(DriverError, match="step_len"):
            await drv.configure_axis(0, AxisConfig(step_len=0))

    session(body)
    faults, pos, st = out["jog"]
    assert faults == {"bad_value"}, faults
    assert pos == 0 and st["state"] == 0, (pos, st)
    assert out["zero"] == {"bad_value"}, out["zero"]
    assert out["zero_still"] == {"bad_value"}, out["zero_still"]  # set while the value is 0
    assert out["fixed"] == set(), out["fixed"]
    for name in ("unmapped read", "unmapped write", "write to ID"):
        exc = out[name]
        assert isinstance(exc, BusError) and exc.resp == 0b10, f"{name}: {exc!r}"


def test_transaction_order_is_enforced() -> None:
    core = CoreModel(CLK_HZ, TICK_LOG2, AXES, 16)
    assert core.write(10, REGMAP.by_name("OUTPUTS").offset, 1)
    with pytest.raises(ValueError, match="Transaction cycle"):
        core.read(10, 0)
    with pytest.raises(ValueError, match="Pin must be one of"):
        core.set_pin(20, "estop", 0)
    with pytest.raises(ValueError, match="FIFO depth"):
        CoreModel(CLK_HZ, TICK_LOG2, AXES, 12)
    assert core.gripper_changes == [(0, 0), (11, 1)], core.gripper_changes
    assert all(r.access is not Access.WS or r.reset == 0 for r in REGMAP)


# --- the paper's trajectory: wall time --------------------------------------------------------

@pytest.mark.parametrize(("clk", "k"), [(1_000_000, 8), (100_000, 5)])
def test_paper_trajectory_wall_time(clk: int, k: int) -> None:
    """The paper's synchronised optimum (17.6 s of motion, 4 axes) streamed through the model
    at a 1 MHz and a 100 kHz clock: every axis ends on its planned step; time measured
    (target 5 s)."""
    from sw.job import load_job
    from sw.plan.run import plan_job

    tick_hz = clk / 2**k
    job = load_job("sim/jobs/seed.toml")
    res = plan_job(job, tick_hz=tick_hz, show_progress=False)[0]
    spu = np.array([a.steps_per_unit for a in job.axes])
    recs = quantise(res.trajectory, spu, tick_hz)
    words = pack(recs)
    end = res.trajectory.evaluate(np.array([res.trajectory.knot_times[-1]]), 0)[0]
    want = [int(x) for x in records_positions(recs)[-1]]
    assert np.all(np.abs(np.array(want) - end * spu) < 1.0), (want, end * spu)
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        for a in range(AXES):
            await drv.configure_axis(a, AxisConfig(step_len=2, step_space=2, dir_setup=2,
                                                   dir_hold=2, max_rate_steps_s=50_000,
                                                   stop_decel_steps_s2=1e6))
        t0, cpu0 = time.perf_counter(), time.process_time()
        out["report"] = await stream(drv, bus, words, poll_s=0.005)
        await drv.wait_idle(timeout_s=30.0, poll_s=0.01)
        out["wall_s"] = time.perf_counter() - t0
        out["cpu_s"] = time.process_time() - cpu0
        out["pos"] = await drv.positions()
        out["faults"] = await drv.faults() - {"timing_wait"}

    bus = session(body, depth=16, tick_log2=k, clk_hz=clk)
    cycles = bus.cycle
    print(f"paper trajectory at {clk} Hz, tick 2**{k}: {res.total_s:.4f} s of motion, "
          f"{len(recs)} records, "
          f"{cycles} cycles in {out['wall_s']:.2f} s wall, {out['cpu_s']:.2f} s CPU = "
          f"{cycles / out['cpu_s']:.3g} cycles/s, {bus.reads + bus.writes} transactions, "
          f"{bus.core.chunks} model chunks")
    assert res.total_s == pytest.approx(17.6, abs=0.05), res.total_s
    assert out["pos"] == want, f"positions {out['pos']}, planned {want}"
    assert out["faults"] == set(), out["faults"]
    # CPU time, not wall time: other jobs share the machine (the target is 5 s).
    assert out["cpu_s"] < 8.0, f"model took {out['cpu_s']:.2f} s CPU (target 5 s)"


def test_play_short_move_reaches_every_waypoint_end() -> None:
    """``MotionDriver.play`` itself (the move of ``cocotb_tests/core_tb.py``) on the model:
    the counters end on the plan, no fault, and the pin edges add up to the positions."""
    spu = np.array([100.0, 100.0, 100.0, 50.0])
    q = np.array([[0, 0, 0, 0], [1.0, -0.5, 0.3, 0.2], [2.0, -1.0, 0.1, 0.4],
                  [1.5, -0.2, 0.6, 0.0]])
    h = np.array([0.02, 0.015, 0.02])
    recs = quantise(bspline_trajectory(q, h), spu, TICK_HZ)
    words = pack(recs)
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        out["report"] = await drv.play(words, record_words(AXES), poll_s=0.002)
        await drv.wait_idle(timeout_s=1.0, poll_s=0.002)
        out["pos"] = await drv.positions()
        out["faults"] = await drv.faults()

    bus = session(body, depth=32)
    want = [round(x) for x in q[-1] * spu]
    assert out["pos"] == want, f"positions {out['pos']}, planned {want}"
    assert out["faults"] == set(), out["faults"]
    for a in range(AXES):  # signed pin count: rises with dir high count +1
        rises, dirs = bus.core.step_edges(a), bus.core.dir_edges(a)
        net = sum(1 if value_before(dirs, r) else -1 for r in rises)
        assert net == want[a], f"axis {a}: pins say {net} steps, planned {want[a]}"


def value_before(changes: list[tuple[int, int]], cycle: int) -> int:
    """Level of a change list (first cycle with the new level, level) in ``cycle``."""
    level = 0
    for c, v in changes:
        if c > cycle:
            break
        level = v
    return level


def test_irq_output_follows_enabled_sources() -> None:
    """IRQ pin: the FIFO-low source while below the low-water mark (when enabled) and the
    material event until cleared."""
    out: dict = {}

    async def body(drv: MotionDriver, bus: ModelBus) -> None:
        await drv.write("FIFO_LOW_WATER", records=2)
        out["c_en"] = bus.cycle
        await drv.write("IRQ_ENABLE", fifo_low=1)
        await bus.sleep(0.001)
        out["status"] = await drv.read("IRQ_STATUS")
        await drv.write("IRQ_ENABLE", material=1)  # fifo_low off again
        out["c_off"] = bus.cycle
        bus.set_pin("material", 1)
        await bus.sleep(0.001)
        out["event"] = await drv.read("MATERIAL_EVENT")
        await drv.write("MATERIAL_EVENT", event=1)
        out["c_clr"] = bus.cycle
        await bus.sleep(0.001)
        out["after"] = await drv.read("IRQ_STATUS")

    bus = session(body)
    irq = bus.core.irq_changes
    assert out["status"]["fifo_low"] == 1, out["status"]
    assert out["event"] == {"event": 1} and out["after"]["material"] == 0, out
    # The IRQ_ENABLE write's strobe is the cycle after the call began; effect one later.
    assert irq[1] == (out["c_en"] + 2, 1), irq
    assert [v for _, v in irq] == [0, 1, 0, 1, 0], irq
    # The clear call returned 2 cycles after its strobe; the bank's clear pulse acts one cycle
    # after the strobe and the event register drops one cycle later: the cycle of the return.
    assert irq[-1][0] == out["c_clr"], (irq, out["c_clr"])
