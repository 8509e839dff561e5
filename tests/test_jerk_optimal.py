"""The jerk-optimal planner: feasible, C2, through every waypoint, synchronised, fast enough.

Feasibility is checked twice and independently of the planner: by the exact closed-form checker
(:mod:`sw.check`) and by dense sampling of the trajectory's own derivatives. The paper's-case
targets are the issue's numbers (per-axis ≤ 1.002 × 9.0015 / 8.9496 / 14.064 s, sync ≤ 15.25 s
and never below the slowest joint's own bound).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Trajectory

from sw.bounds import lower_bound
from sw.check import RATIO_TOL, WAYPOINT_TOL, check_trajectory, continuity_jumps
from sw.plan.jerk_chain import SegmentSolver, build_chain, project_state, state_valid
from sw.plan.jerk_optimal import plan_jerk_limited
from sw.trajectory import PiecewiseCubic

# The paper's case (Table 1 waypoints, Table 2 limits; degrees), copied here on purpose.
PAPER_Q = np.array([
    [10, 55, 70, 125, 105, 95, -15, -55],
    [15, 20, 25, -50, -60, -75, -15, 5],
    [40, 175, 195, 115, 10, -15, 95, 45],
], dtype=float).T
PAPER_V = np.array([90.0, 85.0, 90.0])
PAPER_A = np.array([35.0, 30.0, 65.0])
PAPER_J = np.array([50.0, 50.0, 45.0])
PER_AXIS_TARGET_S = (9.0015, 8.9496, 14.064)
SYNC_TARGET_S = 15.25
SYNC_FLOOR_S = 14.043
SEED_JOB = Path(__file__).resolve().parents[1] / "sim" / "jobs" / "seed.toml"


def dense_maxima(traj: PiecewiseCubic, per_piece: int = 40) -> np.ndarray:
    """Max |v|, |a|, |j| per axis by sampling every piece densely (ends included)."""
    s = np.linspace(0.0, 1.0, per_piece)
    t = (traj.breaks[:-1, None] + traj.widths[:, None] * s).ravel()
    t = np.clip(t, traj.breaks[0], np.nextafter(traj.breaks[-1], 0.0))
    return np.stack([np.nanmax(np.abs(traj.evaluate(t, d)), axis=0) for d in (1, 2, 3)], -1)


def assert_valid_plan(traj: PiecewiseCubic, q: np.ndarray, vmax: np.ndarray, amax: np.ndarray,
                      jmax: np.ndarray, kinds: list[str] | None = None) -> None:
    """Everything a jerk-optimal result must satisfy, with the numbers in every message."""
    q = q if q.ndim == 2 else q[:, None]
    lim = np.stack([vmax, amax, jmax], -1)
    rep = check_trajectory(traj, q, vmax, amax, jmax)
    assert np.all(rep.ratios <= 1 + RATIO_TOL), f"exact ratios (v, a, j) per axis: {rep.ratios}"
    sampled = dense_maxima(traj) / lim
    assert np.all(sampled <= 1 + RATIO_TOL), f"sampled ratios per axis: {sampled}"
    assert rep.waypoint_error <= WAYPOINT_TOL, f"waypoint miss {rep.waypoint_error}"
    jumps = continuity_jumps(traj)
    if jumps.size:
        scale = np.array([np.abs(q).max() + 1.0, vmax.max(), amax.max()])
        rel = (jumps.max(axis=(0, 1)) / scale)
        assert np.all(rel <= 1e-9), f"relative p/v/a jumps {rel}"
    # One time base: every axis passes waypoint k at knot_times[k] (waypoint_error is per axis).
    assert traj.knot_times.size == q.shape[0]
    assert traj.knot_times[0] == 0.0 and np.isclose(traj.knot_times[-1], traj.duration)
    kinds = kinds or ["stop"] + ["via"] * (q.shape[0] - 2) + ["stop"]
    for k, kind in enumerate(kinds):
        if kind != "stop":
            continue
        t = min(traj.knot_times[k], np.nextafter(traj.duration, 0.0))
        v, a = traj.evaluate(t, 1), traj.evaluate(t, 2)
        assert np.all(np.abs(v) <= 1e-9 * vmax) and np.all(np.abs(a) <= 1e-9 * amax), (
            f"waypoint {k} is a stop but v={v}, a={a}")
        if 0 < k:  # from the left as well
            tl = np.nextafter(traj.knot_times[k], 0.0)
            vl = traj.evaluate(tl, 1)
            assert np.all(np.abs(vl) <= 1e-6 * vmax), f"v left of stop {k} = {vl}"
    b = lower_bound(q, vmax, amax, jmax, kinds)["best"].max()
    assert traj.duration >= b * (1 - 1e-9), f"total {traj.duration} below bound {b}"


@pytest.fixture(scope="module")
def paper_sync():
    return plan_jerk_limited(PAPER_Q, PAPER_V, PAPER_A, PAPER_J, seed=1)


def test_paper_sync_reaches_target(paper_sync) -> None:
    total = paper_sync.total_s
    assert SYNC_FLOOR_S <= total <= SYNC_TARGET_S, f"sync total {total:.4f} s"
    assert_valid_plan(paper_sync.trajectory, PAPER_Q, PAPER_V, PAPER_A, PAPER_J)
    # Effort is a fixed, seeded schedule; its solve count is the machine-independent cost
    # (≈ 3–4 µs each on this machine, so this keeps the wall time under 5 s).
    assert paper_sync.evaluations <= 800_000, f"{paper_sync.evaluations} ruckig solves"


def test_paper_sync_is_reproducible(paper_sync) -> None:
    again = plan_jerk_limited(PAPER_Q, PAPER_V, PAPER_A, PAPER_J, seed=1, iterations=40)
    first = plan_jerk_limited(PAPER_Q, PAPER_V, PAPER_A, PAPER_J, seed=1, iterations=40)
    assert again.total_s == first.total_s, f"{again.total_s} != {first.total_s}"
    assert paper_sync.total_s <= first.total_s, "more rounds never make it worse"


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_paper_per_axis_reaches_target(axis: int) -> None:
    lim = (PAPER_V[axis : axis + 1], PAPER_A[axis : axis + 1], PAPER_J[axis : axis + 1])
    plan = plan_jerk_limited(PAPER_Q[:, axis], *lim)
    target = 1.002 * PER_AXIS_TARGET_S[axis]
    assert plan.total_s <= target, f"axis {axis}: {plan.total_s:.5f} s > {target:.5f} s"
    assert_valid_plan(plan.trajectory, PAPER_Q[:, axis], *lim)


def test_pieces_match_ruckig_samples() -> None:
    """The cubic pieces are ruckig's own motion, not a fit: compare with ``at_time``."""
    q = np.array([[0.0, 5.0], [40.0, -20.0]])
    vel = np.array([[0.0, 0.0], [0.0, 0.0]])
    acc = np.zeros((2, 2))
    vmax, amax, jmax = np.array([30.0, 20.0]), np.array([40.0, 25.0]), np.array([60.0, 90.0])
    traj = build_chain(q, vel, acc, SegmentSolver(vmax, amax, jmax)).trajectory
    r, inp, ref = Ruckig(2), InputParameter(2), Trajectory(2)
    inp.current_position, inp.target_position = list(q[0]), list(q[1])
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
    assert r.calculate(inp, ref) == Result.Working
    for t in np.linspace(0.0, ref.duration * 0.999, 97):
        p, v, a = (np.array(x) for x in ref.at_time(t))
        got = [traj.evaluate(t, d) for d in (0, 1, 2)]
        for name, want, have in zip("pva", (p, v, a), got, strict=True):
            assert np.allclose(have, want, atol=1e-9), f"{name} at t={t}: {have} vs ruckig {want}"


def test_stop_waypoints_are_rest() -> None:
    kinds = ["stop", "via", "stop", "via", "via", "stop", "via", "stop"]
    plan = plan_jerk_limited(PAPER_Q, PAPER_V, PAPER_A, PAPER_J, kinds=kinds, iterations=60)
    assert np.all(plan.vel[[0, 2, 5, 7]] == 0) and np.all(plan.acc[[0, 2, 5, 7]] == 0)
    assert np.any(plan.vel[[1, 3, 4, 6]] != 0), "via points should be passed at speed"
    assert_valid_plan(plan.trajectory, PAPER_Q, PAPER_V, PAPER_A, PAPER_J, kinds)


def test_tick_alignment() -> None:
    tick_hz = 1000.0
    plan = plan_jerk_limited(PAPER_Q, PAPER_V, PAPER_A, PAPER_J, iterations=60, tick_hz=tick_hz)
    ticks = plan.trajectory.knot_times * tick_hz
    assert np.all(np.abs(ticks - np.round(ticks)) <= 1e-6), f"waypoint ticks {ticks}"
    assert_valid_plan(plan.trajectory, PAPER_Q, PAPER_V, PAPER_A, PAPER_J)
    free = plan.notes["free_total_s"]
    n_seg = PAPER_Q.shape[0] - 1
    assert plan.total_s <= free + 3 * n_seg / tick_hz, f"aligned {plan.total_s} vs free {free}"


def test_state_projection_is_valid() -> None:
    vmax, amax, jmax = np.array([10.0]), np.array([20.0]), np.array([5.0])
    v, a = project_state(np.array([50.0]), np.array([-50.0]), vmax, amax, jmax)
    assert state_valid(v, a, vmax, amax, jmax), f"projected ({v}, {a}) invalid"
    assert abs(v[0]) + a[0] ** 2 / (2 * jmax[0]) <= vmax[0]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"waypoints": [[0.0], [np.nan]]}, "Waypoint 1 axis 0 must be finite"),
        ({"waypoints": [[0.0]]}, "n_waypoints ≥ 2"),
        ({"vmax": -1.0}, "Axis 0 max_velocity must be a positive finite number, not -1.0"),
        ({"jmax": np.inf}, "Axis 0 max_jerk must be a positive finite number"),
        ({"kinds": ["stop", "stop"]}, "one kind per waypoint"),
        ({"kinds": ["via", "via", "stop"]}, "first and last waypoints must be 'stop'"),
        ({"kinds": ["stop", "fly", "stop"]}, "Waypoint 1 kind must be 'stop' or 'via', not 'fly'"),
        ({"tick_hz": 0}, "Tick rate must be a positive number"),
        ({"iterations": -3}, "Iterations must be a non-negative integer"),
    ],
)
def test_bad_input_names_the_field(kwargs: dict, match: str) -> None:
    args = {"waypoints": [[0.0], [1.0], [3.0]], "vmax": 1.0, "amax": 1.0, "jmax": 1.0}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match.replace("(", r"\(").replace(")", r"\)")):
        plan_jerk_limited(args.pop("waypoints"), args.pop("vmax"), args.pop("amax"),
                          args.pop("jmax"), **args)


@st.composite
def cases(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    n_axes = draw(st.integers(1, 3))
    n = draw(st.integers(2, 5))
    steps = draw(st.lists(st.lists(st.floats(-50, 50).filter(lambda x: abs(x) > 0.5),
                                   min_size=n_axes, max_size=n_axes), min_size=n - 1,
                          max_size=n - 1))
    q = np.vstack([np.zeros(n_axes), np.cumsum(np.array(steps), axis=0)])
    lim = [np.array(draw(st.lists(st.floats(lo, hi), min_size=n_axes, max_size=n_axes)))
           for lo, hi in ((5, 100), (5, 100), (5, 200))]
    kinds = ["stop"] + [draw(st.sampled_from(["via", "stop"])) for _ in range(n - 2)] + ["stop"]
    return q, *lim, kinds


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases(), tick=st.sampled_from([None, 500.0]))
def test_random_cases_are_valid(case, tick) -> None:
    q, vmax, amax, jmax, kinds = case
    plan = plan_jerk_limited(q, vmax, amax, jmax, kinds=kinds, iterations=25, tick_hz=tick)
    assert_valid_plan(plan.trajectory, q, vmax, amax, jmax, kinds)
    if tick is not None:
        ticks = plan.trajectory.knot_times * tick
        assert np.all(np.abs(ticks - np.round(ticks)) <= 1e-6), f"waypoint ticks {ticks}"


def test_registry_and_job_integration() -> None:
    """``jerk-optimal`` through the planner registry on the seed job (4 axes, r not binding)."""
    from sw.job import load_job
    from sw.plan.run import plan_job

    job = load_job(SEED_JOB)
    (res,) = plan_job(job, "jerk-optimal", "sync", show_progress=False)
    assert res.feasible, f"ratios {res.ratios}, waypoint error {res.waypoint_error}"
    assert SYNC_FLOOR_S <= res.total_s <= SYNC_TARGET_S, f"4-axis sync total {res.total_s:.4f} s"
    assert_valid_plan(res.trajectory, job.program.waypoints, job.vmax, job.amax, job.jmax,
                      list(job.program.kinds))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3, 4, 5, 6])
def test_paper_sync_other_seeds(seed: int) -> None:
    """The target holds for other seeds too, not only the default one."""
    plan = plan_jerk_limited(PAPER_Q, PAPER_V, PAPER_A, PAPER_J, seed=seed)
    assert SYNC_FLOOR_S <= plan.total_s <= SYNC_TARGET_S, f"seed {seed}: {plan.total_s:.4f} s"
    assert_valid_plan(plan.trajectory, PAPER_Q, PAPER_V, PAPER_A, PAPER_J)


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases(), tick=st.sampled_from([None, 500.0, 2000.0]))
def test_random_cases_are_valid_long(case, tick) -> None:
    q, vmax, amax, jmax, kinds = case
    plan = plan_jerk_limited(q, vmax, amax, jmax, kinds=kinds, iterations=80, tick_hz=tick)
    assert_valid_plan(plan.trajectory, q, vmax, amax, jmax, kinds)


def test_degenerate_motion_is_refused_not_crashed() -> None:
    """Ruckig 0.19.4 segfaults on "back to the start, velocity reversed, same acceleration"."""
    solver = SegmentSolver(np.array([180.0]), np.array([180.0]), np.array([360.0]))
    assert solver.solve([90.0], [-10.0], [180.0], [90.0], [10.0], [180.0]) == np.inf
    assert solver.degenerate == 1
    # Neighbours of the degenerate input are solved normally.
    d = solver.solve([90.0], [-10.0], [179.0], [90.0], [10.0], [180.0])
    assert np.isfinite(d) and d > 0, f"duration {d}"
    assert solver.solve([0.0], [0.0], [0.0], [0.0], [0.0], [0.0]) == 0.0


def test_axis_that_holds_still_in_some_segments() -> None:
    """Per-axis planning of an axis with repeated waypoints (the seed job's r axis)."""
    q = np.array([0.0, 0.0, 30.0, 90.0, 90.0, 60.0, 0.0, 0.0])
    lim = (np.array([180.0]), np.array([180.0]), np.array([360.0]))
    plan = plan_jerk_limited(q, *lim)
    assert_valid_plan(plan.trajectory, q, *lim)
