"""Faults, bad values and cycle-exact latencies of the full-core model, through the host driver
(E-stop, limits, alarms, watchdog, refused values, unmapped addresses, IRQ).

Expected values come from the blocks' documented timing and the register map, never from the
model. The same behaviour on the RTL: ``cocotb_tests/test_core_model.py``.
"""

from __future__ import annotations

import random

import pytest

from sim.model.bus import ModelBus
from sim.model.core import CoreModel
from sim.model.watchdog import predict_watchdog
from sw import formats
from sw.bus import BusError
from sw.driver import AxisConfig, DriverError, MotionDriver
from sw.regmap import REGMAP, Access
from tests.model_session import AXES, CLK_HZ, TICK_LOG2, session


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
    from sim.model.watchdog_live import LiveWatchdog

    rng = random.Random(5)
    for _ in range(50):
        wd, kicks, periods, t = LiveWatchdog(), [], [], 0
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
    # The IRQ_ENABLE write's strobe is 2 cycles after the call began (handshake, then the
    # slave's beat register); effect one later.
    assert irq[1] == (out["c_en"] + 3, 1), irq
    assert [v for _, v in irq] == [0, 1, 0, 1, 0], irq
    # The clear call returned 2 cycles after its strobe; the bank's clear pulse acts one cycle
    # after the strobe and the event register drops one cycle later: the cycle of the return.
    assert irq[-1][0] == out["c_clr"], (irq, out["c_clr"])
