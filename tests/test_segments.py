"""Host quantiser: float trajectory → records → words, checked against float sampling."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from sw.formats import ACC_FRAC, D1, D2, D3, N_MAX, P0, error_bound_steps
from sw.segments import SegmentRecord, pack, quantise, records_positions, unpack
from sw.trajectory import PiecewiseCubic

TICK_HZ = 50e6 / 1024


def spline_traj(times, points) -> PiecewiseCubic:
    """C2 cubic through points (axes in columns) with zero end velocity."""
    cs = CubicSpline(times, points, bc_type="clamped")
    return PiecewiseCubic(cs.x, cs.c, np.asarray(times))


def exact_fixed(records) -> list[list[Fraction]]:
    """Exact fixed-point positions at every tick, by forward differencing in Python ints."""
    out = []
    for rec in records:
        p = [v << (ACC_FRAC - P0.frac) for v in rec.p0]
        v1 = [v << (ACC_FRAC - D1.frac) for v in rec.d1]
        v2 = [v << (ACC_FRAC - D2.frac) for v in rec.d2]
        for _ in range(rec.n_ticks):
            out.append([Fraction(x, 1 << ACC_FRAC) for x in p])
            p = [a + b for a, b in zip(p, v1, strict=True)]
            v1 = [a + b for a, b in zip(v1, v2, strict=True)]
            v2 = [a + b for a, b in zip(v2, rec.d3, strict=True)]
    out.append([Fraction(x, 1 << ACC_FRAC) for x in p])
    return out


@pytest.fixture(scope="module")
def program():
    times = np.array([0, 11, 19, 30, 41]) * 1024 / TICK_HZ  # tick aligned waypoints
    pts = np.array([[0, 0], [20, -5], [35, 10], [5, 10], [-10, 0]], dtype=float)
    traj = spline_traj(times, pts)
    spu = np.array([40.0, -25.0])
    return traj, spu, quantise(traj, spu, TICK_HZ)


def test_records_reproduce_float_within_bound(program):
    traj, spu, recs = program
    n_total = round(traj.duration * TICK_HZ)
    assert sum(r.n_ticks for r in recs) == n_total
    t = np.arange(n_total + 1) / TICK_HZ
    t[-1] = min(t[-1], traj.breaks[-1])
    ref = traj.evaluate(t) * spu  # steps
    fixed = exact_fixed(recs)
    worst = max(abs(float(fixed[n][a]) - 0.5 - ref[n, a]) for n in range(0, n_total + 1, 7)
                for a in range(2))
    assert worst <= error_bound_steps(), f"fixed vs float {worst} steps > bound"
    cmd = records_positions(recs)
    dev = np.max(np.abs(cmd - ref))
    assert dev <= 0.5 + error_bound_steps(), f"commanded vs float {dev} steps"
    ints = np.floor(np.array([[float(x) for x in row] for row in fixed[::7]]))
    assert np.array_equal(cmd[::7], ints), "vectorised positions disagree with exact ones"


def test_waypoints_exact(program):
    traj, spu, recs = program
    cmd = records_positions(recs)
    starts = np.cumsum([0] + [r.n_ticks for r in recs])
    pts = traj.evaluate(traj.knot_times[:-1])
    for k, tk in enumerate(traj.knot_times[:-1]):
        n = round(tk * TICK_HZ)
        want = np.round(pts[k] * spu).astype(int)
        assert list(cmd[n]) == list(want), f"waypoint {k} tick {n}: {cmd[n]} != {want}"
        i = int(np.searchsorted(starts, n))
        assert starts[i] == n, f"no record starts at waypoint tick {n}"
        assert list(recs[i].p0) == [(int(w) << P0.frac) + (1 << (P0.frac - 1)) for w in want]


def test_long_piece_split_without_seam():
    # one cubic piece, 3.4 * N_MAX ticks long, monotonic
    dur = 3.4 * N_MAX / TICK_HZ
    c = np.array([[-2 * 500 / dur**3], [3 * 500 / dur**2], [0.0], [0.0]])[:, :, None][:, :, 0]
    traj = PiecewiseCubic(np.array([0, dur]), c[:, None, :].reshape(4, 1, 1), np.array([0, dur]))
    recs = quantise(traj, [10.0], TICK_HZ)
    assert [r.n_ticks for r in recs] == [N_MAX, N_MAX, N_MAX, round(dur * TICK_HZ) - 3 * N_MAX]
    cmd = records_positions(recs)[:, 0]
    t = np.minimum(np.arange(cmd.size) / TICK_HZ, dur)
    ref = traj.evaluate(t)[:, 0] * 10
    assert np.max(np.abs(cmd - ref)) <= 0.5 + error_bound_steps()
    steps = np.diff(cmd)
    assert np.all(steps >= 0), "monotonic move stepped backwards at a seam"
    assert cmd[-1] - cmd[0] == 5000 and steps.sum() == 5000, (cmd[0], cmd[-1])
    # the same trajectory cut into short records gives the same positions except at ±1 rounding
    short = records_positions(quantise(traj, [10.0], TICK_HZ, n_max=100))[:, 0]
    assert np.max(np.abs(short - cmd)) <= 1 and short[-1] == cmd[-1]


@pytest.mark.parametrize("axes", [1, 2, 3, 4])
def test_pack_unpack_round_trip(axes):
    rng = np.random.default_rng(axes)
    recs = [SegmentRecord(int(rng.integers(1, N_MAX + 1)), bool(rng.integers(2)),
                          *(tuple(int(rng.integers(f.min_int, f.max_int + 1)) for _ in range(axes))
                            for f in (P0, D1, D2, D3)))
            for _ in range(30)]
    recs.append(SegmentRecord(N_MAX, True, *(((f.min_int,) * axes) for f in (P0, D1, D2, D3))))
    words = pack(recs)
    assert all(0 <= w < 2**32 for w in words)
    assert unpack(words, axes) == recs


def test_bad_input_errors():
    traj = PiecewiseCubic(np.array([0.0, 1.0]), np.zeros((4, 1, 2)), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="steps_per_unit must be 2"):
        quantise(traj, [1.0], TICK_HZ)
    with pytest.raises(ValueError, match="Tick rate must be a positive"):
        quantise(traj, [1.0, 1.0], -5)
    with pytest.raises(ValueError, match=r"tick count must be an integer in 1\.\.1024, not 0"):
        SegmentRecord(0, False, (0,), (0,), (0,), (0,))
    with pytest.raises(ValueError, match="Word count must be a multiple of 16"):
        unpack([0] * 15, 4)
    fast = PiecewiseCubic(np.array([0.0, 1.0]), np.array([[0.0], [0.0], [1e3], [0.0]])[:, :, None],
                          np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match=r"d1 must be an integer in .*steps/tick"):
        quantise(fast, [1e5], TICK_HZ)
