"""The host driver (:class:`sw.driver.MotionDriver`) against the full-core golden model:
configuration, streaming with refill, jogs, stops, the paper's trajectory (faults are in
``tests/test_model_core_faults.py``).

Everything goes through :class:`sim.model.bus.ModelBus`, so these are the same register
sequences the driver sends to the RTL; the RTL-vs-model equivalence of those sequences is
``cocotb_tests/test_core_model.py``. Expected values come from the plan, the register map
and physics (v^2 / 2a), never from the model.
"""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sw import formats
from sw.driver import AxisConfig, MotionDriver
from sw.formats import ACC_FRAC, record_words
from sw.regmap import REGMAP
from sw.segments import pack, quantise, records_positions
from sw.spline import bspline_trajectory
from tests.model_session import (
    AXES,
    CLK_HZ,
    FAST,
    TICK_HZ,
    TICK_LOG2,
    session,
    stream,
    vel_samples,
)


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
                                                   dir_hold=2,
                                                   max_rate_steps_s=min(50_000, clk / 4),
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
