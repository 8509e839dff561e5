"""Input conditioner (``hdl.inputs``) in the Amaranth simulator, against hand timing and the model.

Cycle convention: the testbench drives the pins for cycle ``c``, reads the (registered) outputs
of cycle ``c``, then ticks. Expected latencies are written from the documented timing
(``2 + max(debounce, 1)`` cycles), not taken from the code under test.
"""

from __future__ import annotations

import random

import pytest
from amaranth.sim import Simulator

from hdl.inputs import DEBOUNCE_SHIFT, Debouncer, InputConditioner, input_level_names
from sim.model.inputs import DEBOUNCE_SHIFT as MODEL_SHIFT
from sim.model.inputs import InputsModel, condition_input

GROUPS = ("estop", "limit_min", "limit_max", "alarm", "material")


def run_conditioner(
    dut: InputConditioner,
    n_cycles: int,
    pins: dict[str, list[int]],
    debounce: list[int] | int = 0,
    active_low: dict[str, list[int]] | None = None,
) -> dict[str, list[int]]:
    """Drive per-cycle pin values (whole-group ints) and return per-cycle conditioned groups."""
    active_low = active_low or {}
    seen: dict[str, list[int]] = {g: [] for g in GROUPS}

    async def bench(ctx):
        for c in range(n_cycles):
            for group, values in pins.items():
                ctx.set(getattr(dut, f"{group}_pin"), values[c])
            ctx.set(dut.debounce, debounce if isinstance(debounce, int) else debounce[c])
            for group, values in active_low.items():
                ctx.set(getattr(dut, f"{group}_active_low"), values[c])
            for group in GROUPS:
                seen[group].append(ctx.get(getattr(dut.conditioned, group)))
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return seen


def idle_pins(n_axes: int, n_cycles: int) -> dict[str, list[int]]:
    ones = (1 << n_axes) - 1
    return {
        "estop": [1] * n_cycles,
        "limit_min": [ones] * n_cycles,
        "limit_max": [ones] * n_cycles,
        "alarm": [ones] * n_cycles,
        "material": [0] * n_cycles,
    }


def rising_cycles(trace: list[int], bit: int = 0) -> list[int]:
    levels = [(v >> bit) & 1 for v in trace]
    return [c for c in range(1, len(levels)) if levels[c] and not levels[c - 1]]


def test_idle_pins_read_inactive_from_reset():
    dut = InputConditioner(n_axes=2)
    seen = run_conditioner(dut, 40, idle_pins(2, 40), debounce=0)
    for group in GROUPS:
        assert set(seen[group]) == {0}, f"{group} not inactive with idle pins: {seen[group]}"


@pytest.mark.parametrize("debounce", [0, 1, 2, 7, 40])
def test_estop_latency_is_two_plus_debounce(debounce):
    n = 80
    pins = idle_pins(1, n)
    pins["estop"] = [1] * 5 + [0] * (n - 5)  # pressed from cycle 5 on
    seen = run_conditioner(InputConditioner(n_axes=1), n, pins, debounce=debounce)
    expected = 5 + 2 + max(debounce, 1)
    assert rising_cycles(seen["estop"]) == [expected], (
        f"debounce={debounce}: estop active from {rising_cycles(seen['estop'])}, "
        f"expected [{expected}]"
    )


@pytest.mark.parametrize("debounce", [1, 3, 16])
@pytest.mark.parametrize("group", GROUPS)
def test_glitch_threshold_on_every_input(group, debounce):
    """A pulse of debounce-1 cycles never passes; debounce and debounce+1 cycles always do."""
    n_axes = 2
    bit = 0 if group in ("estop", "material") else 1
    for length in (debounce - 1, debounce, debounce + 1):
        n = 10 + length + 2 * debounce + 10
        pins = idle_pins(n_axes, n)
        idle = pins[group][0]
        active = idle ^ (1 << bit)
        pins[group] = [active if 10 <= c < 10 + length else idle for c in range(n)]
        seen = run_conditioner(InputConditioner(n_axes=n_axes), n, pins, debounce=debounce)
        levels = [(v >> bit) & 1 for v in seen[group]]
        if length < debounce:
            assert not any(levels), f"{group}: {length}-cycle pulse passed debounce={debounce}"
        else:
            start = 10 + 2 + debounce
            expected = [1 if start <= c < start + length else 0 for c in range(n)]
            assert levels == expected, (
                f"{group}: {length}-cycle pulse with debounce={debounce}: active at "
                f"{[c for c, v in enumerate(levels) if v]}, expected {start}..{start + length - 1}"
            )


def test_polarity_ports():
    n = 30
    pins = idle_pins(1, n)
    pins["limit_max"] = [1] * n  # closed NC switch: inactive while active-low ...
    pins["material"] = [0] * n
    active_low = {"limit_max": [1] * 10 + [0] * 20, "material": [0] * 10 + [1] * 20}
    seen = run_conditioner(InputConditioner(n_axes=1), n, pins, active_low=active_low)
    # ... and active once the polarity says active-high; the flip passes the whole chain except
    # the synchroniser, so it shows 1 debounce cycle after the write (cycle 10 + 1).
    assert rising_cycles(seen["limit_max"]) == [11], seen["limit_max"]
    assert rising_cycles(seen["material"]) == [11], seen["material"]


def test_debouncer_never_wraps_at_full_scale():
    dut = Debouncer(width=4)
    pattern = [0] * 5 + [1] * 14 + [0] * 5 + [1] * 100
    out: list[int] = []

    async def bench(ctx):
        ctx.set(dut.debounce, 15)
        for value in pattern:
            ctx.set(dut.i, value)
            out.append(ctx.get(dut.o))
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    first = out.index(1) if 1 in out else None
    assert first == 5 + 14 + 5 + 15, f"15-cycle setting at width 4: accepted at {first}"
    assert all(out[first:]), "level dropped after acceptance (counter wrapped?)"


def random_pin(rng: random.Random, n: int, idle: int, scale: int = 1) -> list[int]:
    """Bursts of random-length pulses, mostly around small debounce settings (times
    ``scale``, the prescaler's period, give or take a few cycles)."""
    values, level, c = [], idle, 0
    while c < n:
        length = rng.choice([1, 1, 2, 3, 4, 5, 6, 8, 12, 30])
        if scale > 1:
            length = max(1, length * scale + rng.randint(-scale, scale))
        values += [level] * length
        c += length
        level ^= 1
    return values[:n]


@pytest.mark.parametrize(("seed", "shift"), [(1, 0), (2, 0), (3, 0), (4, 2), (5, 3), (6, 3)])
def test_model_matches_rtl_on_random_sequences(seed, shift):
    """Random pulse trains on every input, a polarity flip and debounce changes, RTL against
    the model; with a prescaler (``shift``) too, its pulses and settings scaled by its period
    (settings 0 and 1, no debounce, among them)."""
    rng = random.Random(seed)
    scale = 1 << shift
    n_axes, n = 2, 500 * scale
    ones = (1 << n_axes) - 1
    bits = {"estop": 1, "limit_min": n_axes, "limit_max": n_axes, "alarm": n_axes, "material": 1}
    idle = {"estop": 1, "limit_min": ones, "limit_max": ones, "alarm": ones, "material": 0}
    per_bit = {
        (g, b): random_pin(rng, n, (idle[g] >> b) & 1, scale)
        for g in GROUPS for b in range(bits[g])
    }
    pins = {
        g: [sum(per_bit[g, b][c] << b for b in range(bits[g])) for c in range(n)] for g in GROUPS
    }
    later = sorted((rng.randrange(1, n), rng.choice([0, 1, rng.randint(0, 6 * scale)]))
                   for _ in range(4))
    deb_changes = sorted(dict([(0, rng.randint(0, 4 * scale)), *later]).items())
    debounce = [0] * n
    for c in range(n):
        debounce[c] = [v for cc, v in deb_changes if cc <= c][-1]
    flip = rng.randrange(50, n)
    active_low = {"alarm": [ones] * flip + [ones ^ 1] * (n - flip)}
    seen = run_conditioner(InputConditioner(n_axes=n_axes, debounce_shift=shift), n, pins,
                           debounce, active_low)

    model = InputsModel(n_axes, debounce=deb_changes, active_low={"alarm": [(flip, ones ^ 1)]},
                        debounce_shift=shift)
    for (group, bit), trace in per_bit.items():
        changes = [(c, v) for c, v in enumerate(trace) if c == 0 or v != trace[c - 1]]
        predicted = model.condition(group, bit, changes)
        level, expected = 0, []
        changes_at = dict(predicted)
        for c in range(n):
            level = changes_at.get(c, level)
            expected.append(level)
        got = [(v >> bit) & 1 for v in seen[group]]
        mismatch = [c for c in range(n) if got[c] != expected[c]]
        assert not mismatch, (
            f"seed {seed} {group}[{bit}]: RTL != model at cycles {mismatch[:10]}; "
            f"RTL {got[mismatch[0] - 3:mismatch[0] + 3]}, model "
            f"{expected[mismatch[0] - 3:mismatch[0] + 3]}"
        )


def test_model_threshold_by_hand():
    # Independent of the RTL: 3-cycle pulse at cycle 10 through debounce 3 -> active 15..17.
    assert condition_input([(10, 1), (13, 0)], idle_level=0, active_low=0, debounce=3) == [
        (15, 1),
        (18, 0),
    ]
    assert condition_input([(10, 1), (12, 0)], idle_level=0, active_low=0, debounce=3) == []


@pytest.mark.parametrize(("debounce", "pulse", "rise"), [
    (20, 40, 33),  # m = ceil(20 / 8) = 3: prescaler ticks at 15, 23, 31 -> accepted in 32
    (20, 20, None),  # 3 ticks need 17..24 stable cycles from cycle 12: 20 is not enough here
    (8, 40, 17),  # m = 1: the first tick, 15 -> visible 16 + 1
    (1, 1, 13),  # no debounce: latency 3, a one-cycle pulse passes
    (0, 1, 13),
])
def test_prescaled_debounce_by_hand(debounce, pulse, rise):
    """The prescaled debouncer (period 8, ticks in cycles 7, 15, 23, ...) on a material pin
    that rises in cycle 10 for ``pulse`` cycles (synchronised: 12): the expected rise is
    worked out from the module doc's rule, not taken from the code; the model agrees."""
    n = 80
    pins = idle_pins(1, n)
    pins["material"] = [int(10 <= c < 10 + pulse) for c in range(n)]
    seen = run_conditioner(InputConditioner(n_axes=1, debounce_shift=3), n, pins, debounce)
    got = rising_cycles(seen["material"])
    assert got == ([] if rise is None else [rise]), got
    model = condition_input([(10, 1), (10 + pulse, 0)], idle_level=0, active_low=0,
                            debounce=debounce, debounce_shift=3)
    assert [c for c, v in model if v] == got, model


def test_model_and_gateware_share_the_area_first_prescaler():
    assert DEBOUNCE_SHIFT == MODEL_SHIFT == 8, (DEBOUNCE_SHIFT, MODEL_SHIFT)


def test_prescaled_setting_counts_from_the_next_cycle():
    """The prescaled setting is registered: a change to ``debounce`` in cycle c rules from
    c + 1 (the module doc). A material pin rises in cycle 10 (synchronised: 12) while the
    setting goes from 0 to 24 (3 ticks of 8) in cycle 12 (or 11): the run that starts in 12
    still sees 0 there and passes at once (visible 13); the change one cycle earlier rules
    it, and it waits for the ticks in 15, 23 and 31 (visible 33)."""
    n = 60
    pins = idle_pins(1, n)
    pins["material"] = [int(c >= 10) for c in range(n)]
    for change, rise in ((12, 13), (11, 33)):
        debounce = [0 if c < change else 24 for c in range(n)]
        seen = run_conditioner(InputConditioner(n_axes=1, debounce_shift=3), n, pins, debounce)
        assert rising_cycles(seen["material"]) == [rise], (change, seen["material"][:40])
        assert condition_input([(10, 1)], idle_level=0, active_low=0,
                               debounce=[(change, 24)], debounce_shift=3) == [(rise, 1)]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_axes": 0}, "Axis count must be an integer in 1..16, not 0"),
        ({"debounce_shift": 9}, "Debounce shift must be an integer in 0..8, not 9"),
        ({"debounce_width": 8}, "Debounce width must be an integer in 16..32 bits, not 8"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        InputConditioner(**kwargs)


def test_level_names_order():
    assert input_level_names(2) == [
        "estop", "limit_min[0]", "limit_min[1]", "limit_max[0]", "limit_max[1]",
        "alarm[0]", "alarm[1]", "material",
    ]
