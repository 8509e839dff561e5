"""Watchdog (``hdl.watchdog``) in the Amaranth simulator: documented timing and model vs RTL.

Cycle convention: drive the strobes of cycle ``c``, read the outputs of cycle ``c``, tick.
"""

from __future__ import annotations

import random

import pytest
from amaranth.sim import Simulator

from hdl.watchdog import Watchdog
from sim.model.watchdog import WatchdogModel, predict_watchdog


def run_watchdog(n: int, kicks: set[int], period: list[int] | int) -> tuple[list[int], list[int]]:
    dut = Watchdog()
    armed: list[int] = []
    expired: list[int] = []

    async def bench(ctx):
        for c in range(n):
            ctx.set(dut.kick, int(c in kicks))
            ctx.set(dut.period, period if isinstance(period, int) else period[c])
            armed.append(ctx.get(dut.armed))
            expired.append(ctx.get(dut.expired))
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return armed, expired


def first_high(trace: list[int]) -> int | None:
    return trace.index(1) if 1 in trace else None


def test_not_armed_before_the_first_kick():
    armed, expired = run_watchdog(200, set(), 10)
    assert not any(armed) and not any(expired), "watchdog counted without a heartbeat"


@pytest.mark.parametrize("period", [1, 2, 5, 37, 300])
def test_expiry_exactly_period_plus_one_after_the_last_kick(period):
    kick = 4
    _, expired = run_watchdog(kick + period + 10, {kick}, period)
    assert first_high(expired) == kick + period + 1, (
        f"period {period}: expired from {first_high(expired)}, expected {kick + period + 1}"
    )
    assert all(expired[kick + period + 1:]), "expired is not sticky"


@pytest.mark.parametrize("period", [1, 3, 20])
def test_kicks_exactly_period_apart_never_expire(period):
    kicks = set(range(2, 2 + 12 * period, period))
    _, expired = run_watchdog(2 + 12 * period, kicks, period)
    assert not any(expired), f"period {period}: expired at {first_high(expired)} with kicks in time"
    late = set(range(2, 2 + 4 * (period + 1), period + 1))  # one cycle too late each time
    _, expired = run_watchdog(2 + 4 * (period + 1), late, period)
    assert first_high(expired) == 2 + period + 1, f"late kicks: expired at {first_high(expired)}"


def test_kick_clears_expired_and_period_zero_disables():
    period = [5] * 60 + [0] * 20 + [5] * 40
    kicks = {1, 30, 65, 70, 90}  # 65 / 70 fall while disabled: ignored
    armed, expired = run_watchdog(120, kicks, period)
    assert first_high(expired) == 1 + 5 + 1, expired
    assert expired[30] == 1 and expired[31] == 0, "kick did not clear expired"
    assert expired[30 + 5 + 1] == 1, "no expiry after the clearing kick"
    assert armed[61] == 0 and expired[61] == 0, "period 0 did not disarm"
    assert not any(armed[61:91]), "kick while disabled armed the watchdog"
    assert armed[91] == 1 and first_high(expired[90:]) == 5 + 1, expired[88:]


def test_lowering_the_period_expires_at_once():
    period = [100] * 50 + [10] * 30
    _, expired = run_watchdog(80, {2}, period)
    # At cycle 50 the silence (50 - 2 = 48 cycles) already exceeds 10: expire on that edge.
    assert first_high(expired) == 51, first_high(expired)


def test_one_millisecond_at_50_mhz():
    period, kick = 50_000, 3  # 1 ms at 50 MHz
    dut = Watchdog()
    seen = {}

    async def bench(ctx):
        ctx.set(dut.period, period)
        await ctx.tick().repeat(kick)
        ctx.set(dut.kick, 1)
        await ctx.tick()
        ctx.set(dut.kick, 0)
        await ctx.tick().repeat(period - 1)  # now in cycle kick + period: still in time
        seen["before"] = ctx.get(dut.expired)
        await ctx.tick()
        seen["at"] = ctx.get(dut.expired)

    sim = Simulator(dut)
    sim.add_clock(20e-9)
    sim.add_testbench(bench)
    sim.run()
    assert seen["before"] == 0, "1 ms watchdog expired one cycle early"
    assert seen["at"] == 1, "1 ms watchdog did not expire after 50 001 silent cycles"


def test_period_width_is_validated():
    with pytest.raises(ValueError, match=r"Watchdog period width must be an integer in 24\.\.32"):
        Watchdog(period_width=16)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_model_matches_rtl_on_random_kicks(seed):
    rng = random.Random(seed)
    n = 1500
    kicks = {c for c in range(n) if rng.random() < 0.04}
    writes = [(rng.randrange(1, n), rng.choice([0, 1, 3, 8, 25, 40])) for _ in range(6)]
    changes = sorted(dict(writes).items())
    period, value = [], 20
    lookup = dict(changes)
    for c in range(n):
        value = lookup.get(c, value)
        period.append(value)
    armed, expired = run_watchdog(n, kicks, period)
    trace = predict_watchdog(kicks, changes, period_init=20)
    cases = (("armed", armed, trace.armed), ("expired", expired, trace.expired))
    for name, got, predicted in cases:
        level, expected, at = 0, [], dict(predicted)
        for c in range(n):
            level = at.get(c, level)
            expected.append(level)
        bad = [c for c in range(n) if got[c] != expected[c]]
        assert not bad, (
            f"seed {seed} {name}: RTL != model at {bad[:8]}; RTL {got[bad[0] - 3:bad[0] + 3]} "
            f"model {expected[bad[0] - 3:bad[0] + 3]}"
        )
    assert any(expired), f"seed {seed}: random case never expired (weak test)"


def test_incremental_model_by_hand():
    model = WatchdogModel(period=5)
    model.kick(10)
    assert model.trace().expired == [(16, 1)], model.trace().expired
    model.set_period(30, 0)  # disarm: expired and armed drop on the next cycle
    model.kick(35)  # ignored while disabled
    model.set_period(40, 8)
    model.kick(50)
    trace = model.trace()
    assert trace.expired == [(16, 1), (31, 0), (59, 1)], trace.expired
    assert trace.armed == [(11, 1), (31, 0), (51, 1)], trace.armed
