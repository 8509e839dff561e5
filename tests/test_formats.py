"""Fixed-point formats: round trips, range errors and the forward-differencing error bound."""

from __future__ import annotations

import math
import random

import pytest

from sw.formats import (
    ACC_FRAC,
    D1,
    D2,
    D3,
    N_MAX,
    P0,
    STEP_TIMING,
    VMAX,
    error_bound_steps,
    min_tick_log2,
    record_words,
    velocity_resolution_hz,
)


@pytest.mark.parametrize("fmt", [P0, D1, D2, D3, VMAX, STEP_TIMING])
def test_round_trip(fmt):
    rng = random.Random(1)
    randoms = [rng.randint(fmt.min_int, fmt.max_int) for _ in range(200)]
    for v in [fmt.min_int, fmt.max_int, 0, *randoms]:
        assert fmt.from_bits(fmt.to_bits(v)) == v, (fmt.name, v)
        assert fmt.to_int(fmt.to_float(v)) == v, (fmt.name, v)


def test_rounding_rule_half_away_from_zero():
    assert D1.to_int(1.5 * D1.lsb) == 2
    assert D1.to_int(-1.5 * D1.lsb) == -2
    assert D1.to_int(0.49 * D1.lsb) == 0


def test_range_errors_name_field_and_value():
    with pytest.raises(ValueError, match=r"d1 must be an integer in .*not 2147483648"):
        D1.check_int(1 << 31)
    with pytest.raises(ValueError, match=r"vmax .* not -1"):
        VMAX.check_int(-1)
    with pytest.raises(ValueError, match="p0 must be finite"):
        P0.to_int(float("nan"))
    with pytest.raises(ValueError, match="d3 must be an integer"):
        D3.check_int(1.0)


def test_error_bound_against_float():
    """Forward-difference the rounded coefficients exactly over N_MAX ticks and compare with the
    float cubic; the worst error must stay within the documented bound (< 1/2 step)."""
    bound = error_bound_steps()
    assert bound < 0.05, bound
    rng = random.Random(7)
    worst = 0.0
    for _ in range(40):
        a = rng.uniform(-1e5, 1e5)
        d = rng.uniform(-1, 1) * 2**-14
        c = rng.uniform(-1, 1) * 2**-4
        b = rng.uniform(-1, 1) * 8
        p0 = P0.to_int(a)
        d1 = D1.to_int(b + c + d)
        d2 = D2.to_int(2 * c + 6 * d)
        d3 = D3.to_int(6 * d)
        p = p0 << (ACC_FRAC - P0.frac)
        v = d1 << (ACC_FRAC - D1.frac)
        acc = d2 << (ACC_FRAC - D2.frac)
        for n in range(N_MAX + 1):
            if n % 64 == 0 or n == N_MAX:
                exact = a + b * n + c * n * n + d * n**3
                worst = max(worst, abs(p / 2**ACC_FRAC - exact))
            p += v
            v += acc
            acc += d3
    assert worst <= bound, f"max error {worst} steps exceeds bound {bound}"
    assert worst > bound / 100, f"suspiciously small error {worst}: is rounding applied?"


def test_figures():
    assert velocity_resolution_hz(50e6, 10) <= 0.012, velocity_resolution_hz(50e6, 10)
    assert record_words(4) == 16 and record_words(2) == 9 and record_words(1) == 5
    assert min_tick_log2(4) == 5, min_tick_log2(4)
    assert math.isclose(error_bound_steps(1), 2**-5 + 2**-23)
