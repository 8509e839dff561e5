"""Golden-model properties: no drift over 10^6 record boundaries (vectorised path), agreement
of the event-driven model with the vectorised path and the float trajectory, and speed on a
paper-sized program (17.6 s of motion at 50 MHz / tick_log2 = 10, ~2000 records, 4 axes)."""

from __future__ import annotations

import itertools
import random
import time

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from sim.model.datapath import DatapathModel, State
from sim.model.datapath_vec import record_arrays, tick_positions
from sim.model.ramp import ramp_tick
from sw.formats import ACC_FRAC, VMAX, error_bound_steps, record_words
from sw.segments import pack, quantise, records_positions
from sw.trajectory import PiecewiseCubic

CLOCK_HZ, TICK_LOG2 = 50e6, 10
TICK_HZ = CLOCK_HZ / 2**TICK_LOG2


def test_no_drift_over_a_million_boundaries():
    """Constant 1/3 step/tick cut into 10^6 records of 1..3 ticks, each starting from its own
    exactly rounded p0: the fixed-point error at the end is no larger than at the start.
    A chained accumulator would drift by ~10^6 * 2**-23 = 0.12 steps."""
    rng = np.random.default_rng(5)
    R = 1_000_000
    n = rng.integers(1, 4, R).astype(np.int64)
    start = np.cumsum(n) - n
    # p0 = round((start/3 + 1/2) * 16) exactly in integers; d1 = round(2**22 / 3)
    p0 = ((start * 16 + 24) * 2 + 3) // 6  # round-half-up of (16 start + 24) / 3
    d1 = np.full(R, (2**22 + 1) // 3, dtype=np.int64)
    z = np.zeros((R, 1), dtype=np.int64)
    pos, frac = tick_positions(n, p0[:, None], d1[:, None], z, z, fraction=True)
    ticks = np.arange(pos.shape[0], dtype=np.int64)
    # exact error in units of 2**-ACC_FRAC / 3: 3 * P - (ticks + 3/2) * 2**ACC_FRAC
    err = 3 * ((pos[:, 0] << ACC_FRAC) + frac[:, 0]) - (2 * ticks + 3) * (1 << (ACC_FRAC - 1))
    err_steps = np.abs(err) / 3 / 2**ACC_FRAC
    first, last = err_steps[: 10**5].max(), err_steps[-10**5:].max()
    assert last <= 2**-5 + 3 * 2**-23, f"error at the end {last} steps (start {first})"
    assert last <= first + 1e-9, f"drift: error grew from {first} to {last} steps"
    cmd = pos[:, 0]
    assert cmd[-1] == (2 * ticks[-1] + 3) // 6, (cmd[-1], ticks[-1])


def paper_sized_program(seed: int = 2):
    """A 17.6 s C2 cubic through 8 random waypoints on 4 axes, ~2000 records."""
    rng = np.random.default_rng(seed)
    times = np.round(np.linspace(0, 17.6, 8) * TICK_HZ) / TICK_HZ
    pts = np.cumsum(rng.uniform(-60, 60, (8, 4)), axis=0)
    pts[0] = 0
    cs = CubicSpline(times, pts, bc_type="clamped")
    # split every piece into 250 sub-pieces so the program has ~2000 records
    sub = np.linspace(0, 1, 251)[:-1]
    breaks = np.concatenate([times[i] + sub * (times[i + 1] - times[i]) for i in range(7)]
                            + [times[-1:]])
    ppc = PiecewiseCubic(cs.x, cs.c, times)
    traj = PiecewiseCubic(breaks, _recentre(ppc, breaks), times)
    return traj, np.array([80.0, 80.0, 50.0, 20.0])


def _recentre(pp: PiecewiseCubic, breaks: np.ndarray) -> np.ndarray:
    """Coefficients of ``pp`` re-expanded at every break (same curve, more pieces)."""
    t = breaks[:-1]
    c = np.stack([pp.evaluate(t, 3) / 6, pp.evaluate(t, 2) / 2, pp.evaluate(t, 1),
                  pp.evaluate(t, 0)])
    return np.nan_to_num(c)


def stream(model: DatapathModel, recs, depth: int) -> int:
    """Push records so the FIFO never overflows (record i after record i-depth+1 loaded)."""
    W, T = record_words(model.axes), model.T
    t = 1 + 2 * W + 2
    t += T - 1 - t % T
    load = []
    for r in recs:
        load.append(t)
        t += r.n_ticks * T
    c = 1
    model.strobe(1, "start")
    for i, r in enumerate(recs):
        if i - (depth - 1) >= 0:
            c = max(c, load[i - depth + 1] + 1)
        for w in pack([r]):
            model.push_word(c, w)
            c += 1
    return t


@pytest.fixture(scope="module")
def paper_run():
    traj, spu = paper_sized_program()
    recs = quantise(traj, spu, TICK_HZ)
    model = DatapathModel(4, TICK_LOG2, 256)
    for a in range(4):
        for k in ("step_len", "step_space", "dir_setup", "dir_hold"):
            model.set_param(0, k, 10, a)
        model.set_param(0, "vmax", VMAX.to_int(40.0), a)
    end = stream(model, recs, 256)
    t0 = time.perf_counter()
    model.run_until(end + 10 * model.T)
    dt = time.perf_counter() - t0
    return traj, spu, recs, model, dt, end


def test_paper_program_speed_and_exactness(paper_run):
    _traj, _spu, recs, model, dt, end = paper_run
    print(f"\nmodel: {len(recs)} records, {sum(len(model.step_edges(a)) for a in range(4))} "
          f"steps, {end} cycles in {dt:.2f} s = {len(recs) / dt:.0f} records/s")
    assert 1500 <= len(recs) <= 2500, len(recs)
    assert dt < 60, f"model took {dt:.1f} s for the paper-sized program"
    assert model.state == State.IDLE and model.flags() & 0b1011 == 0, bin(model.flags())
    assert model.records_done == len(recs)
    final = records_positions(recs)[-1]
    for a in range(4):
        assert model.position(a) == final[a], (a, model.position(a), final[a])
        rises = len(model.step_edges(a))
        assert rises >= abs(int(final[a])), (a, rises, final[a])


def test_model_vs_vectorised_and_float(paper_run):
    """At every tick the model's commanded position equals the vectorised path; the emitted
    position (counted from step and dir edges) stays within 1 step of the float trajectory."""
    traj, spu, recs, model, _dt, end = paper_run
    vec = tick_positions(*record_arrays(recs))
    assert np.array_equal(vec, records_positions(recs))
    n_total = vec.shape[0] - 1
    T = model.T
    first_load = end - sum(r.n_ticks for r in recs) * T
    t = np.minimum(np.arange(n_total + 1) / TICK_HZ, traj.duration)
    ref = traj.evaluate(t) * spu
    worst_cmd, worst_emit = 0.0, 0.0
    for a in range(4):
        tr = model.tracks[a]
        cyc = first_load + 1 + np.arange(n_total + 1) * T  # acc = P(n) in these cycles
        cmd = np.array([tr.cmd_at(int(c)) for c in cyc[:: 37]])
        assert np.array_equal(cmd, vec[:: 37, a]), f"axis {a}: model cmd != vectorised"
        worst_cmd = max(worst_cmd, float(np.max(np.abs(vec[:, a] - ref[:, a]))))
        # emitted position at each tick: +-1 per rise by the dir level at that time
        rises = np.array(model.step_edges(a))
        dirs = model.dir_edges(a)
        dc = np.array([c for c, _ in dirs] or [0])
        dv = np.array([d for _, d in dirs] or [0])
        sign = np.where(dv[np.searchsorted(dc, rises, side="right") - 1] == 1, 1, -1)
        sign[np.searchsorted(dc, rises, side="right") == 0] = -1
        emitted = np.concatenate([[0], np.cumsum(sign)])[np.searchsorted(rises, cyc, "right")]
        worst_emit = max(worst_emit, float(np.max(np.abs(emitted - ref[:, a]))))
    print(f"\nmax |commanded - float| {worst_cmd:.4f} steps, |emitted - float| {worst_emit:.4f}")
    assert worst_cmd <= 0.5 + error_bound_steps(), worst_cmd
    assert worst_emit < 1.0, worst_emit


def test_inputs_before_horizon_refused():
    m = DatapathModel(2, 5, 4)
    m.run_until(100)
    with pytest.raises(ValueError, match="Input cycle must be an integer >= 100"):
        m.push_word(50, 0)
    with pytest.raises(ValueError, match="Strobe must be one of"):
        m.strobe(200, "go")


def test_scurve_reaches_target_without_overshoot_within_limits():
    """The jerk-limited ramp rule (hdl/ramp.py): from any start velocity it reaches the target
    exactly, never passes it, and every tick respects |dv| <= A and |d(dv)| <= J."""
    rng = random.Random(11)
    for _ in range(400):
        A = rng.randint(1000, 2**30)
        J = rng.randint(max(1, A // 200), A)
        target = rng.choice([-1, 1]) * rng.randint(1, A * 300)
        v0 = rng.choice([0, rng.randint(-A * 300, A * 300)])
        v, a, b = v0, 0, 0
        vs = [v]
        for _t in range(100_000):
            v, a, b = ramp_tick(v, target, A, J, a, b)
            vs.append(v)
            if v == target and a == 0:
                break
        case = f"A={A} J={J} v0={v0} target={target}"
        assert vs[-1] == target, f"{case}: did not reach the target in {len(vs)} ticks"
        side = 1 if target >= v0 else -1
        assert max(side * (x - target) for x in vs) <= 0, f"{case}: overshoot"
        dv = [0] + [y - x for x, y in itertools.pairwise(vs)] + [0]
        assert max(abs(d) for d in dv) <= A, f"{case}: accel {max(map(abs, dv))} > {A}"
        ddv = max(abs(y - x) for x, y in itertools.pairwise(dv))
        assert ddv <= J, f"{case}: jerk {ddv} > {J}"


def test_trapezoid_stop_distance():
    """Trapezoid stop from v at decel d: exactly v/d ticks and the arithmetic-series distance."""
    v, d = 1000 * 7, 7
    vel, ticks, dist = v, 0, 0
    while vel:
        vel, _, _ = ramp_tick(vel, 0, d, 0, 0, 0)
        dist += vel
        ticks += 1
    assert ticks == 1000 and dist == 7 * 999 * 1000 // 2, (ticks, dist)
