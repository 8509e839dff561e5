"""Interlocks (``hdl.interlocks``) in the Amaranth simulator: documented semantics, model vs RTL.

Cycle convention: the testbench drives the inputs and strobes of cycle ``c``, reads every
output of cycle ``c``, then ticks. Expected cycles in the directed tests are written from the
documented timing (reactions in the same cycle as the conditioned input, registers one later).
"""

from __future__ import annotations

import random
import time

import pytest
from amaranth.hdl import Elaboratable, Module
from amaranth.lib import wiring
from amaranth.sim import Simulator

from hdl.inputs import InputConditioner
from hdl.interlocks import Interlocks, fault_names
from hdl.watchdog import Watchdog
from sim.model.inputs import InputsModel
from sim.model.interlocks import InterlocksModel
from sim.model.watchdog import WatchdogModel, predict_watchdog

ESTOP, LIMIT, ALARM, WATCHDOG, WIRING, UNDERRUN, OVERFLOW, BAD_VALUE, TIMING_WAIT = range(9)
CONDITIONED = ("estop", "limit_min", "limit_max", "alarm", "material")
OUTPUTS = InterlocksModel.OUTPUTS


def run(
    n: int,
    levels: dict[int, dict[str, int]] | None = None,
    clears: dict[int, int] | None = None,
    material_clears: set[int] | None = None,
    n_axes: int = 4,
    n_ext: int = 4,
) -> dict[str, list[int]]:
    """Per-cycle outputs of the RTL for level changes (cycle -> {port: value}) and strobes."""
    dut = Interlocks(n_axes=n_axes, n_ext=n_ext)
    levels = levels or {}
    clears = clears or {}
    material_clears = material_clears or set()
    seen: dict[str, list[int]] = {name: [] for name in OUTPUTS}

    def port(name):
        return getattr(dut.inputs, name) if name in CONDITIONED else getattr(dut, name)

    async def bench(ctx):
        for c in range(n):
            for name, value in levels.get(c, {}).items():
                ctx.set(port(name), value)
            ctx.set(dut.clear_stb, int(c in clears))
            ctx.set(dut.clear, clears.get(c, 0))
            ctx.set(dut.material_clear, int(c in material_clears))
            for name in OUTPUTS:
                seen[name].append(ctx.get(getattr(dut, name)))
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return seen


def edges(trace: list[int]) -> list[tuple[int, int]]:
    """Change list of a per-cycle trace (the cycle-0 value included)."""
    return [(c, v) for c, v in enumerate(trace) if c == 0 or v != trace[c - 1]]


def bit(trace: list[int], index: int) -> list[int]:
    return [(v >> index) & 1 for v in trace]


def test_estop_kills_in_the_same_cycle_and_latches_until_released_and_cleared():
    out = run(
        60,
        levels={0: {"enable_request": 0b1111, "idle": 1}, 5: {"estop": 1}, 20: {"estop": 0}},
        clears={12: 1 << ESTOP, 30: 1 << ESTOP},
    )
    assert edges(out["kill"]) == [(0, 0), (5, 1), (31, 0)], edges(out["kill"])
    assert edges(out["enable"]) == [(0, 0b1111), (5, 0), (31, 0b1111)], edges(out["enable"])
    assert edges(bit(out["faults"], ESTOP)) == [(0, 0), (6, 1), (31, 0)]
    assert out["cause_valid"][6] == 1 and out["cause_source"][6] == ESTOP
    assert edges(out["cause_valid"]) == [(0, 0), (6, 1), (31, 0)], edges(out["cause_valid"])
    assert not any(out["stop_request"]), "E-stop asked for a controlled stop"


@pytest.mark.parametrize("reaction", [0, 1])
def test_estop_ignores_reaction_and_stop_enable(reaction):
    out = run(20, levels={0: {"reaction": reaction * 0x1FF, "stop_enable": 0}, 5: {"estop": 1}})
    assert edges(out["kill"]) == [(0, 0), (5, 1)], f"reaction={reaction}: {edges(out['kill'])}"


def test_limit_inhibits_the_tripped_side_only_and_acknowledged_stop():
    out = run(
        60,
        levels={0: {"reaction": 1 << LIMIT, "idle": 0}, 5: {"limit_max": 0b0010},
                8: {"idle": 1}, 25: {"limit_max": 0}},
        clears={15: 1 << LIMIT, 40: 1 << LIMIT},
    )
    assert edges(out["inhibit_pos"]) == [(0, 0), (5, 0b0010), (41, 0)], edges(out["inhibit_pos"])
    assert not any(out["inhibit_neg"]), "motion away from the switch was inhibited"
    # Controlled stop from the trip until the clear at 15 acknowledges it (switch still pressed).
    assert edges(out["stop_request"]) == [(0, 0), (5, 1), (16, 0)], edges(out["stop_request"])
    assert not any(out["kill"])
    assert edges(out["enable_allowed"]) == [(0, 1), (8, 0), (16, 1)], edges(out["enable_allowed"])
    # The limit bit stays while the switch is pressed, falls at the first clear after release.
    assert edges(bit(out["faults"], LIMIT)) == [(0, 0), (6, 1), (41, 0)]
    cause = (out["cause_source"][6], out["cause_axis"][6], out["cause_side"][6])
    assert cause == (LIMIT, 1, 1), f"cause (source, axis, side) = {cause}"


def test_both_limits_of_one_axis_is_a_wiring_fault():
    out = run(30, levels={0: {"reaction": 0}, 5: {"limit_min": 0b0100, "limit_max": 0b0100}})
    assert out["faults"][6] >> WIRING & 1, f"faults {out['faults'][6]:#x}"
    assert (out["cause_source"][6], out["cause_axis"][6]) == (WIRING, 2), (
        out["cause_source"][6], out["cause_axis"][6])
    assert edges(out["kill"]) == [(0, 0), (5, 1)], edges(out["kill"])
    assert out["inhibit_pos"][5] == out["inhibit_neg"][5] == 0b0100


def test_alarm_stops_all_axes_and_names_the_axis():
    out = run(30, levels={0: {"reaction": 0}, 7: {"alarm": 0b1000}, 10: {"alarm": 0}})
    assert edges(out["kill"]) == [(0, 0), (7, 1)], edges(out["kill"])
    assert (out["cause_source"][8], out["cause_axis"][8]) == (ALARM, 3)


def test_watchdog_controlled_stop_then_enables_drop_when_idle():
    out = run(
        40,
        levels={0: {"reaction": 1 << WATCHDOG, "enable_request": 0b11}, 4: {"watchdog_expired": 1},
                12: {"idle": 1}},
    )
    assert edges(out["stop_request"]) == [(0, 0), (4, 1)], edges(out["stop_request"])
    assert edges(out["enable"]) == [(0, 0b11), (12, 0)], edges(out["enable"])
    assert not any(out["kill"])


def test_flag_only_fault_and_irq_mask():
    out = run(
        30,
        levels={0: {"irq_enable": 1 << TIMING_WAIT}, 5: {"ext_faults": 0b1000},
                6: {"ext_faults": 0}},
    )
    assert not any(out["kill"]) and not any(out["stop_request"]), "timing_wait stopped motion"
    assert edges(bit(out["faults"], TIMING_WAIT)) == [(0, 0), (6, 1)]
    assert edges(out["irq"]) == [(0, 0), (6, 1)], edges(out["irq"])
    out = run(30, levels={0: {"irq_enable": 1 << ALARM}, 5: {"ext_faults": 0b1000}})
    assert not any(out["irq"]), "masked fault raised the IRQ"


def test_first_cause_kept_and_w1c_clears_only_named_bits():
    out = run(
        50,
        levels={3: {"alarm": 0b0001}, 4: {"alarm": 0}, 10: {"estop": 1}, 11: {"estop": 0}},
        clears={20: 1 << ESTOP, 30: 1 << ALARM},
    )
    assert (out["cause_source"][15], out["cause_axis"][15]) == (ALARM, 0), "cause overwritten"
    assert out["faults"][15] == (1 << ALARM) | (1 << ESTOP), f"{out['faults'][15]:#x}"
    assert out["faults"][21] == 1 << ALARM, f"after clearing estop only: {out['faults'][21]:#x}"
    assert out["cause_source"][21] == ALARM
    assert out["faults"][31] == 0 and out["cause_valid"][31] == 0, "W1C of alarm failed"


def test_clearing_the_cause_records_a_remaining_fault():
    out = run(40, levels={3: {"alarm": 0b0010}, 4: {"alarm": 0}, 6: {"estop": 1}},
              clears={10: 1 << ALARM})
    assert (out["cause_source"][9], out["cause_axis"][9]) == (ALARM, 1)
    assert out["cause_valid"][11] == 1 and out["cause_source"][11] == ESTOP, (
        out["cause_valid"][11], out["cause_source"][11])


def test_clear_never_restarts_and_material_event_is_sticky():
    out = run(
        40,
        levels={0: {"reaction": 0, "irq_enable": 1 << 9}, 5: {"estop": 1}, 8: {"estop": 0},
                12: {"material": 1}, 14: {"material": 0}, 16: {"material": 1}},
        clears={20: 1 << ESTOP}, material_clears={25},
    )
    # After the clear only kill falls; nothing else moves (no output could start motion).
    assert out["kill"][21:] == [0] * 19 and out["stop_request"][21:] == [0] * 19
    assert edges(out["material_event"]) == [(0, 0), (13, 1), (26, 0)], edges(out["material_event"])
    assert edges(out["irq"]) == [(0, 0), (13, 1), (26, 0)], edges(out["irq"])
    assert bit(out["input_levels"], 13)[12] == 1, "material level missing from input_levels"


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match=r"Axis count must be an integer in 1\.\.16, not 0"):
        Interlocks(n_axes=0)
    with pytest.raises(ValueError, match=r"Spare fault count must be an integer in 0\.\.11"):
        Interlocks(n_ext=12)
    assert fault_names()[5:] == ["underrun", "overflow", "bad_value", "timing_wait"]


def random_case(rng: random.Random, n: int, n_axes: int, n_ext: int):
    levels: dict[int, dict[str, int]] = {0: {
        "reaction": rng.getrandbits(5 + n_ext), "stop_enable": rng.getrandbits(5 + n_ext),
        "irq_enable": rng.getrandbits(6 + n_ext), "enable_request": rng.getrandbits(n_axes),
    }}
    width = {"estop": 1, "material": 1, "watchdog_expired": 1, "idle": 1, "ext_faults": n_ext,
             "limit_min": n_axes, "limit_max": n_axes, "alarm": n_axes}
    names = list(width)
    weights = [1 if name == "estop" else 4 for name in names]
    for c in range(1, n):
        if rng.random() < 0.01:  # reconfigure now and then
            levels.setdefault(c, {})["reaction"] = rng.getrandbits(5 + n_ext)
            levels[c]["stop_enable"] = rng.getrandbits(5 + n_ext)
        if rng.random() < 0.08:
            name = rng.choices(names, weights)[0]
            # Mostly quiet inputs with short bursts, so faults clear as often as they set.
            value = rng.getrandbits(width[name]) if rng.random() < 0.4 else 0
            levels.setdefault(c, {})[name] = value
    clears = {c: rng.getrandbits(5 + n_ext) for c in range(n) if rng.random() < 0.05}
    material_clears = {c for c in range(n) if rng.random() < 0.03}
    return levels, clears, material_clears


@pytest.mark.parametrize(("seed", "n_axes", "n_ext"), [(1, 4, 4), (2, 4, 4), (3, 2, 1), (4, 1, 0)])
def test_model_matches_rtl_on_random_sequences(seed, n_axes, n_ext):
    rng = random.Random(seed)
    n = 1500
    levels, clears, material_clears = random_case(rng, n, n_axes, n_ext)
    got = run(n, levels, clears, material_clears, n_axes=n_axes, n_ext=n_ext)
    model = InterlocksModel(n_axes=n_axes, n_ext=n_ext)
    for c, values in levels.items():
        model.set(c, **values)
    for c, mask in clears.items():
        model.clear(c, mask)
    for c in material_clears:
        model.clear_material(c)
    model.run_until(n)
    for name in OUTPUTS:
        expected = [model.value(name, c) for c in range(n)]
        bad = [c for c in range(n) if got[name][c] != expected[c]]
        assert not bad, (
            f"seed {seed} {name}: RTL != model at cycles {bad[:8]}; "
            f"RTL {got[name][max(bad[0] - 2, 0):bad[0] + 3]}, "
            f"model {expected[max(bad[0] - 2, 0):bad[0] + 3]}"
        )
    # The case must exercise the logic, or a match proves little.
    assert len(set(got["cause_source"])) >= 3 and any(got["kill"]) and any(got["stop_request"])


class _Chain(Elaboratable):
    """Pins → InputConditioner → Interlocks ← Watchdog, as the motion core wires them."""

    def __init__(self, n_axes: int) -> None:
        self.cond = InputConditioner(n_axes)
        self.lock = Interlocks(n_axes)
        self.wdt = Watchdog()

    def elaborate(self, platform: object) -> Module:
        m = Module()
        m.submodules.cond, m.submodules.lock, m.submodules.wdt = self.cond, self.lock, self.wdt
        wiring.connect(m, self.cond.conditioned, self.lock.inputs)
        m.d.comb += self.lock.watchdog_expired.eq(self.wdt.expired)
        return m


def test_composed_models_match_the_wired_blocks():
    """InputsModel + predict_watchdog + InterlocksModel == the three blocks wired together."""
    rng = random.Random(7)
    n_axes, n, debounce, period = 2, 1500, 3, 40
    groups = {"estop": 1, "limit_min": n_axes, "limit_max": n_axes, "alarm": n_axes,
              "material": 1}
    inputs = InputsModel(n_axes, debounce=debounce)
    pins: dict[tuple[str, int], list[tuple[int, int]]] = {}
    for group, width in groups.items():
        for b in range(width):
            idle, changes, c = inputs.idle_level(group), [], rng.randrange(0, 200)
            level = idle
            while c < n:
                level ^= 1  # alternate active bursts (1..8 cycles) and idle gaps
                changes.append((c, level))
                c += rng.randint(1, 8) if level != idle else rng.randint(20, 400)
            pins[group, b] = changes
    kicks = sorted({*range(5, 600, 37), *range(900, 1400, 40)})  # one gap of 300: expires
    clears = {c: rng.getrandbits(9) for c in range(0, n, 23)}
    config = {"reaction": 0b000101010, "irq_enable": 0x3FF, "enable_request": 0b11}

    chain = _Chain(n_axes)
    lock = chain.lock
    seen: dict[str, list[int]] = {name: [] for name in OUTPUTS}

    async def bench(ctx):
        ctx.set(chain.cond.debounce, debounce)
        ctx.set(chain.wdt.period, period)
        for name, value in config.items():
            ctx.set(getattr(lock, name), value)
        levels = {key: inputs.idle_level(key[0]) for key in pins}
        at = {key: dict(changes) for key, changes in pins.items()}
        for c in range(n):
            for key in pins:
                levels[key] = at[key].get(c, levels[key])
            for group, width in groups.items():
                word = sum(levels[group, b] << b for b in range(width))
                ctx.set(getattr(chain.cond, f"{group}_pin"), word)
            ctx.set(chain.wdt.kick, int(c in kicks))
            ctx.set(lock.clear_stb, int(c in clears))
            ctx.set(lock.clear, clears.get(c, 0))
            for name in OUTPUTS:
                seen[name].append(ctx.get(getattr(lock, name)))
            await ctx.tick()

    sim = Simulator(chain)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()

    model = InterlocksModel(n_axes)
    model.set(0, **config)
    for group, width in groups.items():
        # The group's raw pin word as a change list, then the whole-group conditioner model.
        word, pin_word = inputs.idle_level(group) * ((1 << width) - 1), []
        at = [dict(pins[group, b]) for b in range(width)]
        for c in sorted({c for b in range(width) for c in at[b]}):
            for b in range(width):
                if c in at[b]:
                    word = (word & ~(1 << b)) | (at[b][c] << b)
            pin_word.append((c, word))
        for c, mask in inputs.condition_group(group, pin_word):
            model.set(c, **{group: mask})
    wdt = WatchdogModel(period)
    for c in kicks:
        wdt.kick(c)
    assert wdt.trace() == predict_watchdog(kicks, period)
    for c, v in wdt.trace().expired:
        model.set(c, watchdog_expired=v)
    for c, mask in clears.items():
        model.clear(c, mask)
    model.run_until(n)
    for name in OUTPUTS:
        expected = [model.value(name, c) for c in range(n)]
        bad = [c for c in range(n) if seen[name][c] != expected[c]]
        assert not bad, (
            f"{name}: wired RTL != composed model at cycles {bad[:8]}; RTL "
            f"{seen[name][max(bad[0] - 2, 0):bad[0] + 3]}, model "
            f"{expected[max(bad[0] - 2, 0):bad[0] + 3]}"
        )
    assert seen["faults"].count(0) < n and any(v >> WATCHDOG & 1 for v in seen["faults"])


def test_model_cost_is_per_event_not_per_cycle():
    """A billion-cycle run with a few hundred events is evaluated in well under a second."""
    model = InterlocksModel()
    for k in range(200):
        model.set(k * 5_000_000, alarm=(k % 2) << 1)
        model.clear(k * 5_000_000 + 1_000_000, 1 << ALARM)
    start = time.perf_counter()
    model.run_until(1_000_000_000)
    elapsed = time.perf_counter() - start
    assert elapsed < 1.0, f"model took {elapsed:.2f} s for 1e9 cycles / 400 events"
    # 100 alarms (odd k), each cleared after its release except the last one (still active):
    # the initial 0, 100 rises, 99 falls.
    assert len(model.history["kill"]) == 200, model.history["kill"][:5]
    assert model.history["kill"][1:3] == [(5_000_000, 1), (11_000_001, 0)]
