"""Reliability items 1–5 (+ 9) on the whole MotionCore: watchdog, E-stop at random moments,
limit switches and wiring faults, input glitches around the debounce threshold, servo alarms.

Every test runs with the always-on :class:`cocotb_tests.reliability_tb.PulseMonitor` and ends
by asserting it saw 0 step/dir timing violations. Counts come from the environment
(``PM_WDT_N``, ``PM_ESTOP_N``, ``PM_ALARM_N``); randomness is seeded from ``PM_SEED``.
Figures go to ``figures.json`` in the run folder (read by the pytest wrapper and the bench).
"""

from __future__ import annotations

import random
from typing import Any

import cocotb
from cocotb.triggers import ClockCycles, First, Timer, ValueChange

from cocotb_tests.reliability_tb import (
    AXES,
    DEBOUNCE,
    PERIOD_NS,
    SEED,
    TICK,
    TIMING,
    RelTB,
    decel_ratio,
    env_int,
    now_cycle,
    random_program,
    record_figures,
    sample_velocity,
)
from sw.driver import FAULT_NAMES


# Bound of issue 5 for pin-driven faults: the conditioned input is the pin delayed by
# 2 (synchroniser) + debounce cycles; no step may rise more than 2 cycles after that.
def _bound(debounce: int) -> int:
    return 2 + max(debounce, 1) + 2


def _source(name: str) -> int:
    """FAULT_CAUSE.source of a fault bit (bit index + 1)."""
    return FAULT_NAMES.index(name) + 1


@cocotb.test()
async def watchdog_silence_stops_and_latches(dut: Any) -> None:
    """Item 1: silence > period → steps idle and enables off within period + 2 cycles, no step
    edge for 10 periods, latched; other registers' writes never pet it; motion only after a
    kick, a clear and a new start."""
    rng = random.Random(SEED * 101)
    tb = RelTB(dut)
    reactions, n = [], env_int("PM_WDT_N", 3)
    for k in range(n):
        period = rng.choice([150, 300, 600, 1000]) + rng.randint(0, 40)
        await tb.reset()
        await tb.configure()
        await tb.drv.write("WDT_PERIOD", cycles=period)
        await tb.drv.kick()
        await tb.jog(0, 3.0)  # at speed at once: steps right up to the expiry
        await tb.jog(1, -2.0, 0.1)  # still ramping
        for _ in range(4):  # kicks in time: no fault
            await tb.cycles(period // 3)
            await tb.drv.kick()
        assert not await tb.faults(), f"case {k}: fault while kicking every {period // 3} cycles"
        await tb.drv.kick()
        kick = tb.bvalid_stamps[-1]
        # Bus busy with every other kind of access, but no WDT_KICK: must still expire.
        while now_cycle() < kick + period + 40:
            await tb.drv.write("OUTPUTS", gripper=rng.randint(0, 1))
            await tb.drv.write("FIFO_LOW_WATER", records=rng.randint(0, 15))
            await tb.drv.write("IRQ_ENABLE", material=rng.randint(0, 1))
            await tb.drv.read("STATUS")
            await tb.drv.write("CTRL", start=0)  # a strobe register with no bit set
        falls = [c for c, _ in tb.mon.enable_falls if c > kick]
        assert len(falls) >= AXES and tb.enable_pins() == 0, (
            f"case {k}: enables {tb.enable_pins():#x} after silence, falls {falls}")
        reaction = max(falls[:AXES]) - kick
        assert reaction <= period + 2, (
            f"case {k}: enables off {reaction} cycles after the last kick, period {period}")
        assert tb.mon.rises_after(kick + period - TICK, 0), f"case {k}: axis 0 was not moving"
        late = tb.mon.rises_after(kick + period + 2)
        assert not late, f"case {k}: step rises after expiry at {kick + period + 1}: {late[:4]}"
        assert "watchdog" in await tb.faults(), f"case {k}: FAULT {await tb.faults()}"
        t_exp = now_cycle()
        await tb.cycles(10 * period)
        edges = [c for p in tb.mon.axes for c in (*p.rises, *p.falls) if c > t_exp]
        assert not edges, f"case {k}: step edges in the 10 periods after expiry: {edges[:4]}"
        assert "watchdog" in await tb.drv.clear_faults(), f"case {k}: cleared without a kick"
        await tb.drv.kick()
        left = await tb.drv.clear_faults()
        assert not left, f"case {k}: faults after kick + clear: {left}"
        before = tb.mon.total_rises()
        await tb.cycles(period // 2)
        await tb.drv.kick()
        assert tb.mon.total_rises() == before and await tb.state() == 0, (
            f"case {k}: motion restarted without a start ({tb.mon.total_rises() - before} steps)")
        assert tb.enable_pins() == (1 << AXES) - 1, f"case {k}: enables {tb.enable_pins():#x}"
        await tb.jog(0, 3.0)
        await tb.cycles(min(4 * TICK, period // 2))
        await tb.drv.kick()
        assert tb.mon.total_rises() > before, f"case {k}: a new jog after the clear did not move"
        await tb.drv.write("WDT_PERIOD", cycles=0)
        reactions.append(reaction - period)
    tb.assert_no_violations()
    record_figures("watchdog", {"scenarios": n, "faults": n, "violations": 0,
                                "reaction_minus_period_cycles": [min(reactions), max(reactions)],
                                "pulses_checked": tb.mon.checked_pulses})


async def _estop_moment(tb: RelTB, rng: random.Random, k: int) -> dict[str, Any]:
    await tb.reset()
    await tb.configure()
    prog = random_program(rng, rng.randint(4, 12), 4.0)
    await tb.drv.push_words(prog.words)
    await tb.drv.start()
    kind = rng.choice(["random", "mid_pulse", "dir_change"])
    await tb.cycles(rng.randint(TICK, max(TICK + 1, prog.ticks * TICK * 3 // 4)))
    if kind != "random":
        sig = tb.dut.step if kind == "mid_pulse" else tb.dut.dir
        for _ in range(8):  # a rising step bit (mid_pulse) or any dir change
            before = int(sig.value)
            await First(ValueChange(sig), ClockCycles(tb.dut.clk, prog.ticks * TICK))
            if kind == "dir_change" or int(sig.value) & ~before:
                break
        limit = TIMING["step_len"] - 1 if kind == "mid_pulse" else TIMING["dir_setup"]
        await tb.cycles(rng.randint(0, limit))
    high = int(tb.dut.step.value)
    tb.drive("estop_n", 0, True)
    pin = now_cycle()
    await tb.cycles(DEBOUNCE + 40)
    late = tb.mon.rises_after(pin + _bound(DEBOUNCE))
    assert not late, f"moment {k} ({kind}): steps after pin {pin} + {_bound(DEBOUNCE)}: {late}"
    falls = [c - pin for c, _ in tb.mon.enable_falls if c >= pin]
    assert tb.enable_pins() == 0 and len(falls) >= AXES, (
        f"moment {k}: enables {tb.enable_pins():#x} after E-stop")
    assert max(falls[:AXES]) <= _bound(DEBOUNCE), f"moment {k}: enable falls at +{falls}"
    assert "estop" in await tb.faults() and await tb.state() == 0
    assert "estop" in await tb.drv.clear_faults(), f"moment {k}: estop cleared while pressed"
    tb.drive("estop_n", 0, False)
    await tb.cycles(DEBOUNCE + 5)
    left = await tb.drv.clear_faults()
    assert not left, f"moment {k}: faults after release + clear: {left}"
    n_steps, pos = tb.mon.total_rises(), await tb.drv.positions()
    await tb.cycles(4 * TICK)
    assert tb.mon.total_rises() == n_steps and await tb.drv.positions() == pos, (
        f"moment {k}: clearing restarted motion")
    assert await tb.state() == 0 and tb.enable_pins() == (1 << AXES) - 1
    stepped = [c - pin for _, c in tb.mon.rises_after(pin - 1)]
    return {"kind": kind, "last_rise": max(stepped, default=None), "enable": max(falls[:AXES]),
            "high_at_trip": bin(high).count("1")}


@cocotb.test()
async def estop_at_random_moments(dut: Any) -> None:
    """Item 2: E-stop at seeded random moments (mid-segment, mid-pulse, during ramps and at
    direction changes): no step rise > 2 cycles after the conditioned input, pulses in flight
    complete (monitor), enables off, latched until released and cleared, no restart."""
    rng = random.Random(SEED * 202)
    tb = RelTB(dut)
    n = env_int("PM_ESTOP_N", 12)
    res = [await _estop_moment(tb, rng, k) for k in range(n)]
    tb.assert_no_violations()
    rises = [r["last_rise"] for r in res if r["last_rise"] is not None]
    record_figures("estop", {
        "scenarios": n, "faults": n, "violations": 0,
        "kinds": {kd: sum(r["kind"] == kd for r in res) for kd in ("random", "mid_pulse",
                                                                   "dir_change")},
        "pulses_high_at_trip": sum(r["high_at_trip"] for r in res),
        "last_rise_after_pin_cycles": [min(rises, default=None), max(rises, default=None)],
        "enable_off_after_pin_cycles": [min(r["enable"] for r in res),
                                        max(r["enable"] for r in res)],
        "bound_cycles": _bound(DEBOUNCE), "pulses_checked": tb.mon.checked_pulses})


def _toward(tb: RelTB, a: int, sign: int, after: int) -> list[int]:
    p = tb.mon.axes[a]
    return [c for c, d in zip(p.rises, p.dir_at_rise, strict=True) if d == sign and c > after]


@cocotb.test()
async def limits_block_one_side_and_wiring(dut: Any) -> None:
    """Item 3: a tripped limit admits 0 steps toward its side after the bound, motion away is
    allowed; both limits of one axis at once is a wiring fault naming the axis."""
    rng = random.Random(SEED * 303)
    tb = RelTB(dut)
    cases = [(a, side) for a in range(AXES) for side in (0, 1)]
    rng.shuffle(cases)
    reactions = []
    for a, side in cases:
        stop = rng.random() < 0.5  # default: the limit also stops everything
        sign = 1 if side else -1
        pin = "limit_max" if side else "limit_min"
        await tb.reset()
        await tb.configure(vmax_spt=10.0)
        if not stop:  # flag only: the axis keeps jogging, so only the inhibit can hold it
            await tb.drv.write("FAULT_STOP_ENABLE", **{n: 1 for n in FAULT_NAMES
                                                       if n not in ("limit", "timing_wait")})
        await tb.jog(a, 6.0 * sign)  # a step every ~11 cycles: some fall inside the bound
        await tb.cycles(3 * TICK + rng.randint(0, TICK))
        assert not await tb.faults(), f"axis {a}: faults before the trip {await tb.faults()}"
        tb.drive(pin, a, True)
        t = now_cycle()
        await tb.cycles(DEBOUNCE + 8)
        await tb.drv.write(f"AXIS{a}_AXIS_CTRL", jog_stop=1)
        await tb.cycles(2 * TICK)
        toward = _toward(tb, a, sign, t - TICK)
        late = [c - t for c in toward if c > t + _bound(DEBOUNCE)]
        assert toward and not late, f"axis {a} side {side}: steps toward at +{late}, {toward}"
        reactions.append(max(toward) - t)
        assert "limit" in await tb.faults()
        cause = await tb.drv.fault_cause()
        assert (cause["source"], cause["axis"], cause["side"]) == (_source("limit"), a, side), (
            f"axis {a} side {side}: FAULT_CAUSE {cause}")
        assert "limit" in await tb.drv.clear_faults(["limit"]), "limit bit cleared while pressed"
        await tb.drv.write("CTRL", abort=1)  # rebase: drop what the flag-only jog left pending
        await tb.jog(a, -3.0 * sign)  # away: allowed
        await tb.cycles(4 * TICK)
        away = _toward(tb, a, -sign, t)
        assert away, f"axis {a} side {side}: no motion away from the tripped limit"
        await tb.jog(a, 3.0 * sign)  # toward again, switch still pressed: inhibited
        await tb.cycles(4 * TICK)
        await tb.drv.write("CTRL", abort=1)
        into = _toward(tb, a, sign, t + _bound(DEBOUNCE))
        assert not into, f"axis {a} side {side}: {len(into)} steps into the pressed limit"
        tb.drive(pin, a, False)
        await tb.cycles(DEBOUNCE + 2 * TICK)
        assert not await tb.drv.clear_faults(), f"axis {a}: faults after release + clear"
        # Wiring: both switches of the axis active in the same cycle.
        tb.drive("limit_min", a, True)
        tb.drive("limit_max", a, True)
        await tb.cycles(DEBOUNCE + 8)
        cause = await tb.drv.fault_cause()
        assert "wiring" in await tb.faults() and (cause["source"], cause["axis"]) == (
            _source("wiring"), a), f"axis {a}: FAULT {await tb.faults()} cause {cause}"
    tb.assert_no_violations()
    record_figures("limits", {"scenarios": len(cases) * 2, "faults": len(cases) * 2,
                              "violations": 0,
                              "last_step_toward_after_pin_cycles": [min(reactions),
                                                                    max(reactions)],
                              "bound_cycles": _bound(DEBOUNCE)})


@cocotb.test()
async def limit_release_after_pushing_gives_no_burst(dut: Any) -> None:
    """Reliability finding 2 (fixed in ``hdl/stepgen.py``): while an inhibit holds an axis, its
    commanded position keeps moving toward the limit; the steps it commands into the switch
    are dropped (counted in the step generator's slip), not held, so releasing the switch
    gives no burst. Here: push into a pressed max limit for 8 ticks at 3 steps/tick with the
    limit set flag-only, jog_stop, release, clear: 0 steps may follow (nothing was commanded
    after the jog_stop; the held steps used to come out as a burst of 23)."""
    tb = RelTB(dut)
    await tb.reset()
    await tb.configure()
    await tb.drv.write("FAULT_STOP_ENABLE", **{n: 1 for n in FAULT_NAMES
                                               if n not in ("limit", "timing_wait")})
    tb.drive("limit_max", 0, True)
    await tb.cycles(DEBOUNCE + 4)
    await tb.jog(0, 3.0)
    await tb.cycles(8 * TICK)
    await tb.drv.write("AXIS0_AXIS_CTRL", jog_stop=1)
    await tb.cycles(2 * TICK)
    pending = (await tb.drv.read("AXIS0_POS"))["steps"]
    tb.drive("limit_max", 0, False)
    await tb.cycles(DEBOUNCE + 4)
    assert not await tb.drv.clear_faults()  # the inhibit ends with release AND clear
    t = now_cycle()
    await tb.cycles(4 * TICK)
    burst = tb.mon.rises_after(t, 0)
    record_figures("limit_burst", {"steps_after_release": len(burst), "pos_before": pending})
    assert not burst, f"{len(burst)} steps burst out after releasing the limit: {burst[:6]}"


INPUTS = [("estop_n", 0, "estop"), ("material", 0, "material"),
          *[(p, a, f) for a in range(AXES)
            for p, f in (("limit_min", "limit"), ("limit_max", "limit"), ("alarm", "alarm"))]]


@cocotb.test()
async def glitches_around_debounce(dut: Any) -> None:
    """Item 4: on every input, a pulse shorter than the debounce time never trips, one of at
    least the debounce time always does (lengths swept around the threshold, random phase)."""
    rng = random.Random(SEED * 404)
    tb = RelTB(dut)
    await tb.reset()
    debounce = 7
    await tb.configure(debounce=debounce)
    lengths = [1, debounce - 2, debounce - 1, debounce, debounce + 1, debounce + 4]
    pulses = trips = 0
    for pin, bit, name in INPUTS:
        for length in lengths:
            await tb.cycles(1)
            phase_ns = rng.randint(1, PERIOD_NS - 1)  # same phase at both edges: exact length
            await Timer(phase_ns, unit="ns")
            tb.drive(pin, bit, True)
            await ClockCycles(tb.dut.clk, length)
            await Timer(phase_ns, unit="ns")
            tb.drive(pin, bit, False)
            await tb.cycles(debounce + 6)
            if name == "material":
                tripped = (await tb.drv.read("MATERIAL_EVENT"))["event"] == 1
            else:
                tripped = name in await tb.faults()
            pulses += 1
            trips += tripped
            assert tripped == (length >= debounce), (
                f"{pin}[{bit}] pulse {length} cycles, debounce {debounce}: tripped={tripped}")
            await tb.drv.write("MATERIAL_EVENT", event=1)
            assert not await tb.drv.clear_faults(), f"{pin}[{bit}]: fault left after clear"
    tb.assert_no_violations()
    record_figures("glitch", {"scenarios": pulses, "faults": trips, "violations": 0,
                              "inputs": len(INPUTS), "lengths_cycles": lengths,
                              "debounce_cycles": debounce})


@cocotb.test()
async def servo_alarm_each_axis(dut: Any) -> None:
    """Item 5: a servo alarm on each axis at a random time is detected every time, names the
    axis, and stops all axes as configured: immediate (no step after the bound) or controlled
    (every axis decelerates at STOP_DECEL, not faster, then enables drop)."""
    rng = random.Random(SEED * 505)
    tb = RelTB(dut)
    n = env_int("PM_ALARM_N", 4)
    decel, v = 0.25, 3.0  # [steps/tick²], [steps/tick]
    immediate_r, ratios = [], []
    for k in range(n):
        a = k % AXES
        controlled = k % 2 == 1
        await tb.reset()
        await tb.configure(decel_spt2=decel)
        if controlled:
            await tb.drv.write("FAULT_REACTION", alarm=1)
            for ax in range(AXES):
                await tb.jog(ax, v if ax % 2 else -v)
            await tb.cycles(3 * TICK + rng.randint(0, 2 * TICK))
        else:
            prog = random_program(rng, 12, 4.0)
            await tb.drv.push_words(prog.words)
            await tb.drv.start()
            await tb.cycles(rng.randint(TICK, prog.ticks * TICK // 2))
        tb.drive("alarm", a, True)
        t = now_cycle()
        if controlled:
            samples = await sample_velocity(tb, k % AXES, int(v / decel) // 4 + 3, 4 * TICK)
        await tb.cycles(int(v / decel + 6) * TICK)
        assert "alarm" in await tb.faults(), f"case {k}: alarm on axis {a} not detected"
        cause = await tb.drv.fault_cause()
        assert (cause["source"], cause["axis"]) == (_source("alarm"), a), f"case {k}: {cause}"
        assert tb.enable_pins() == 0 and await tb.state() == 0, (
            f"case {k}: enables {tb.enable_pins():#x}, state {await tb.state()}")
        if controlled:
            ratio, whole = decel_ratio(samples, decel)
            assert ratio <= 1.0 and whole and samples[-1][1] == 0, (
                f"case {k}: decel bound ratio {ratio:.2f}, whole steps of {decel}: {whole}; "
                f"samples {samples}")
            ratios.append(ratio)
            for ax in range(AXES):
                after = tb.mon.rises_after(t + _bound(DEBOUNCE), ax)
                want = v * v / (2 * decel)  # steps to stop from v at decel
                assert abs(len(after) - want) <= 3, (
                    f"case {k} axis {ax}: {len(after)} steps while stopping, expected {want}")
        else:
            rises = [c - t for _, c in tb.mon.rises_after(t - 1)]
            assert all(r <= _bound(DEBOUNCE) for r in rises), f"case {k}: steps at +{rises}"
            immediate_r.extend(rises)
        tb.drive("alarm", a, False)
        await tb.cycles(DEBOUNCE + 4)
        assert not await tb.drv.clear_faults()
    tb.assert_no_violations()
    record_figures("alarm", {
        "scenarios": n, "faults": n, "violations": 0,
        "immediate_last_rise_after_pin_cycles": [min(immediate_r, default=None),
                                                 max(immediate_r, default=None)],
        "decel_limit_spt2": decel, "decel_bound_ratio_max": max(ratios, default=None),
        "bound_cycles": _bound(DEBOUNCE)})

