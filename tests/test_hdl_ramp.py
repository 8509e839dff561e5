"""Ramp pipeline (``hdl.ramp.RampPipeline``) in the Amaranth simulator against the bit-exact
model ``sim.model.ramp.ramp_tick``, with the documented latency.

Cycle convention: drive the operands of cycle ``c``, read the outputs of cycle ``c``, tick.
Operands that enter with ``in_valid`` in cycle ``c`` must come out with ``out_valid`` in cycle
``c + RAMP_LATENCY``; one axis may enter every cycle. ``vel_next_zero`` must equal
``vel_next == 0`` in every cycle.

Operand domain: what the datapath can feed (hdl/datapath.py): ``accel = reg32 << 6`` so
``accel < 2**38``, ``jerk = reg32`` so ``jerk < 2**32``; velocity and target anywhere in
``VEL_ACC``; the S-curve state in the ``RAMP_W`` ports. Operands whose model result does not fit
the output ports (unreachable: the result lies between velocity and target, or moves away by at
most ``|a|``) are skipped, since the gateware's output wraps where the integer model does not.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from amaranth.sim import Simulator

from hdl.ramp import RAMP_LATENCY, RAMP_W, RampPipeline
from sim.model.ramp import RAMP_LATENCY as MODEL_LATENCY
from sim.model.ramp import ramp_tick
from sw.formats import ACCEL, JERK, VEL_ACC

VW = VEL_ACC.width
ACCEL_MAX = ((1 << ACCEL.width) - 1) << 6  # datapath: accel = reg << 6
JERK_MAX = (1 << JERK.width) - 1  # datapath: jerk = reg
VEL_MIN, VEL_MAX = -(1 << (VW - 1)), (1 << (VW - 1)) - 1
A_MIN, A_MAX = -(1 << (RAMP_W - 1)), (1 << (RAMP_W - 1)) - 1
B_MAX = (1 << RAMP_W) - 1


@dataclass(frozen=True)
class Op:
    """One ramp request: the operands and the tags carried along."""

    vel: int
    target: int
    accel: int
    jerk: int
    a: int
    brake: int
    stop: int = 0
    axis: int = 0

    def expected(self) -> tuple[int, int, int]:
        return ramp_tick(self.vel, self.target, self.accel, self.jerk, self.a, self.brake)

    def fits(self) -> bool:
        v, a, b = self.expected()
        return VEL_MIN <= v <= VEL_MAX and A_MIN <= a <= A_MAX and 0 <= b <= B_MAX


def run_pipeline(ops: list[Op | None], flush: set[int] = frozenset(), unit: type = RampPipeline,
                 latency: int = RAMP_LATENCY) -> list[dict]:
    """Feed ``ops[c]`` in cycle ``c`` (``None``: ``in_valid`` low) to a ``unit`` of this
    ``latency``, assert ``flush`` in the cycles of ``flush``; return the outputs of every cycle
    up to ``len(ops) + latency``."""
    dut = unit()
    # the cycles after its entry in which the unit reads each operand (the pipeline: the entry)
    spans = getattr(unit, "operand_cycles", {})
    outs: list[dict] = []

    async def bench(ctx):
        garbage = {"vel": lambda c: (c * 0x1234567) & VEL_MAX,
                   "target": lambda c: -((c * 0x7654321) & VEL_MAX),
                   "a": lambda c: -c, "brake": lambda c: (c * 0x55555) & B_MAX,
                   "accel": lambda c: (c * 0x3333) & ACCEL_MAX,
                   "jerk": lambda c: (c * 0x777) & JERK_MAX}
        for c in range(len(ops) + latency + 1):
            op = ops[c] if c < len(ops) else None
            ctx.set(dut.in_valid, int(op is not None))
            ctx.set(dut.flush, int(c in flush))
            # garbage on every operand port must not matter outside its cycles (the
            # sequential unit must have taken its operands when they were offered)
            for name, junk in garbage.items():
                first, last = spans.get(name, (0, 0))
                src = next((ops[e] for e in range(c - last, c - first + 1)
                            if 0 <= e < len(ops) and ops[e] is not None), None)
                ctx.set(getattr(dut, name), getattr(src, name) if src is not None else junk(c))
            ctx.set(dut.in_stop, op.stop if op is not None else c & 1)
            ctx.set(dut.in_axis, op.axis if op is not None else c & 15)
            out = {name: ctx.get(getattr(dut, name)) for name in
                   ("out_valid", "out_stop", "out_axis", "vel_next", "a_next", "brake_next",
                    "vel_next_zero", "next_valid", "next_stop", "next_axis", "next_zero",
                    "vel_delta", "svc_valid", "svc_axis_out", "svc_sum")
                   if hasattr(dut, name)}
            outs.append(out)
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return outs


def check(ops: list[Op | None], flush: set[int] = frozenset(), unit: type = RampPipeline,
          latency: int = RAMP_LATENCY) -> int:
    """Run ``ops`` through ``unit`` and compare every cycle's outputs with the model; return
    how many results were checked."""
    outs = run_pipeline(ops, flush, unit, latency)
    killed = set()
    for c, op in enumerate(ops):
        # a flush in any cycle c..c+L-1 kills the op that entered in cycle c (one in the
        # result's own cycle c+L does not: it acts on the stages, not on the outputs)
        if op is not None and any(f in flush for f in range(c, c + latency)):
            killed.add(c)
    checked = 0
    for c, out in enumerate(outs):
        src = c - latency
        op = ops[src] if 0 <= src < len(ops) else None
        valid = op is not None and src not in killed
        assert out["out_valid"] == int(valid), (
            f"cycle {c}: out_valid {out['out_valid']}, expected {int(valid)} "
            f"(op entered in cycle {src}: {op}, flush cycles {sorted(flush)})")
        if "vel_next" in out:
            vel_next = out["vel_next"]
        elif c > 0:
            # the sequential unit hands out the velocity's change instead, in the cycle before
            # the result, on its d2 service's bus
            prev = outs[c - 1]
            assert prev["vel_delta"] == int(valid), (
                f"cycle {c - 1}: vel_delta {prev['vel_delta']}, a result in cycle {c}: {valid}")
            if valid:
                assert (prev["svc_valid"], prev["svc_axis_out"]) == (1, op.axis), (
                    f"cycle {c - 1}: svc_valid {prev['svc_valid']}, axis "
                    f"{prev['svc_axis_out']} for the velocity change of axis {op.axis}")
            vel_next = op.vel + prev["svc_sum"] if valid else None
        else:
            vel_next = None
        # the registered zero flag agrees with the velocity: in every cycle, valid or not, on
        # the pipeline; with every result on the sequential unit (its only use)
        if valid or unit is RampPipeline:
            assert out["vel_next_zero"] == int(vel_next == 0), (
                f"cycle {c}: vel_next_zero {out['vel_next_zero']} with vel_next {vel_next}")
        # the next-cycle tags predict the next cycle's result (the datapath registers its
        # stop and zero decisions from them)
        if c > 0:
            prev = outs[c - 1]
            assert prev["next_valid"] == out["out_valid"], (
                f"cycle {c - 1}: next_valid {prev['next_valid']}, out_valid in cycle {c}: "
                f"{out['out_valid']}")
            if valid:
                assert (prev["next_stop"], prev["next_axis"], prev["next_zero"]) == (
                    out["out_stop"], out["out_axis"], int(vel_next == 0)), (
                    f"cycle {c - 1}: next tags {prev['next_stop'], prev['next_axis']}, "
                    f"next_zero {prev['next_zero']}; cycle {c}: {out}")
        if not valid:
            continue
        got = (vel_next, out["a_next"], out["brake_next"])
        exp = op.expected()
        assert got == exp, (
            f"cycle {c}, op from cycle {src}: {op}\n  gateware (vel, a, brake) = {got}\n"
            f"  model                      = {exp}")
        assert (out["out_stop"], out["out_axis"]) == (op.stop, op.axis), (
            f"cycle {c}: tags (stop, axis) {(out['out_stop'], out['out_axis'])}, "
            f"expected {(op.stop, op.axis)}")
        checked += 1
    return checked


def _pick(rng: random.Random, lo: int, hi: int, special: list[int]) -> int:
    """A value in lo..hi: an edge value, a small one, a random magnitude, or uniform."""
    k = rng.random()
    if k < 0.25:
        return min(max(rng.choice(special), lo), hi)
    if k < 0.45:
        return min(max(rng.randint(-40, 40), lo), hi)
    if k < 0.8:
        mag = rng.randint(0, max(hi.bit_length(), (-lo).bit_length()))
        v = rng.randint(0, (1 << mag) - 1) * (rng.choice((-1, 1)) if lo < 0 else 1)
        return min(max(v, lo), hi)
    return rng.randint(lo, hi)


def random_op(rng: random.Random) -> Op:
    """Operands over the whole datapath domain, biased toward edge cases; only ops whose
    model result fits the output ports."""
    while True:
        vel = _pick(rng, VEL_MIN, VEL_MAX, [0, VEL_MIN, VEL_MAX, 1, -1])
        kind = rng.random()
        if kind < 0.15:
            target = vel  # equal target
        elif kind < 0.4:
            target = vel + rng.randint(-(1 << rng.randint(0, 40)), 1 << rng.randint(0, 40))
            target = min(max(target, VEL_MIN), VEL_MAX)
        else:
            target = _pick(rng, VEL_MIN, VEL_MAX, [0, VEL_MIN, VEL_MAX])
        accel = _pick(rng, 0, ACCEL_MAX, [0, 64, ACCEL_MAX, ACCEL_MAX - 63, 1])
        jerk = 0 if rng.random() < 0.3 else _pick(rng, 0, JERK_MAX, [0, 1, JERK_MAX])
        if rng.random() < 0.5:
            # a state the datapath reaches: |a| <= accel, brake <= |target - vel|
            a = rng.choice((-1, 1)) * rng.randint(0, accel) if rng.random() < 0.8 else 0
            brake = rng.randint(0, abs(target - vel)) if rng.random() < 0.7 else 0
        else:
            a = _pick(rng, A_MIN, A_MAX, [0, A_MIN, A_MAX, jerk, -jerk, accel, -accel])
            brake = _pick(rng, 0, B_MAX, [0, B_MAX, abs(target - vel), abs(target - vel) - 1])
        op = Op(vel, target, accel, jerk, a, brake, rng.randint(0, 1), rng.randint(0, 15))
        if op.fits():
            return op


def boundary_op(rng: random.Random) -> Op:
    """An S-curve or trapezoid op placed on (or one LSB beside) a decision boundary of the
    ramp rule: ``r`` vs ``2 m + J + brake``, ``m + brake``, ``J`` and ``accel``; ``m + J`` vs
    ``accel``; ``m`` vs ``J``; ``brake`` vs the lowered ``m``."""
    while True:
        d = rng.choice((-1, 0, 1))
        jerk = rng.choice((0, 1, rng.randint(1, 1000), rng.randint(1, JERK_MAX), JERK_MAX))
        j = jerk
        ms = rng.choice((j + d, j, -j + d, 0, 1, -1, rng.randint(-ACCEL_MAX, ACCEL_MAX),
                         rng.randint(0, 10 * j + 10)))
        brake = rng.choice((0, rng.randint(0, 1 << rng.randint(0, 45)), max(ms - j, 0) + d))
        accel = rng.choice((ms + j + d, ms + j, rng.randint(0, ACCEL_MAX), 0))
        r = rng.choice((2 * ms + j + brake + d, ms + brake + d, j + d, accel + d, accel, 0,
                        max(ms - j, 0) + d, rng.randint(0, 1 << rng.randint(0, 45))))
        if not (0 <= accel <= ACCEL_MAX and 0 <= brake <= B_MAX and r >= 0):
            continue
        vel = _pick(rng, VEL_MIN, VEL_MAX, [0, VEL_MIN + r, VEL_MAX - r])
        neg = rng.random() < 0.5
        target = vel - r if neg else vel + r
        op = Op(vel, target, accel, jerk, -ms if neg else ms, brake, rng.randint(0, 1),
                rng.randint(0, 15))
        if VEL_MIN <= target <= VEL_MAX and A_MIN <= op.a <= A_MAX and op.fits():
            return op


def test_latency_matches_the_model():
    assert RAMP_LATENCY == MODEL_LATENCY == 6, (
        f"gateware latency {RAMP_LATENCY}, model latency {MODEL_LATENCY}, documented 6")


def test_edge_cases_one_at_a_time():
    """Hand-picked corners, each alone in the pipeline."""
    J, A = JERK_MAX, ACCEL_MAX
    ops = [
        Op(0, 0, 0, 0, 0, 0),  # everything zero
        Op(100, 100, 64, 5, 7, 3),  # equal target with S-curve state: cleared
        Op(0, 1000, 0, 0, 0, 0),  # accel 0 = no limit: snap
        Op(0, 1000, 64, 0, 5, 9),  # trapezoid: state passes through
        Op(0, -1000, 64, 0, -5, 9),
        Op(0, 64, 64, 0, 0, 0),  # trapezoid, r == accel: snap
        Op(0, 65, 64, 0, 0, 0),
        Op(0, 10**12, 0, 1, 0, 0),  # jerk with accel 0: never raises
        Op(0, 10**12, 640, 64, 0, 0),  # start of an S-curve
        Op(0, -(10**12), 640, 64, 0, 0),
        Op(0, 10**12, 640, 64, -320, 0),  # accelerating away
        Op(0, -(10**12), 640, 64, 320, 0),
        Op(0, 10**12, 640, 64, 640, 10**6),  # at the limit: hold
        Op(0, 1000, 640, 64, 640, 10**6),  # too close: lower
        Op(0, 30, 640, 64, 0, 0),  # final creep r < J
        Op(VEL_MAX, VEL_MIN, A, J, -A, 0),  # huge values
        Op(VEL_MIN, VEL_MAX, A, J, A, B_MAX >> 2),
        Op(VEL_MIN, VEL_MAX, A, 0, A_MAX, B_MAX),
        Op(VEL_MAX, VEL_MIN, A, J, 0, 0),
        Op(VEL_MAX, VEL_MAX - 1, A, J, -A, 1),
        Op(-(1 << 43), 1 << 43, A, J, A - 1, 1 << 44),
    ]
    for op in ops:
        assert op.fits(), f"test bug: {op} leaves the port range"
        assert check([op]) == 1


def test_random_operands_back_to_back():
    """An axis enters every cycle, tags included."""
    rng = random.Random(20261212)
    ops = [random_op(rng) for _ in range(10000)]
    assert check(ops) == len(ops)


def test_decision_boundaries_back_to_back():
    """Every comparison of the ramp rule at equality and one LSB either side."""
    rng = random.Random(99)
    ops = [boundary_op(rng) for _ in range(10000)]
    assert check(ops) == len(ops)


def test_gaps_and_flush():
    """Idle cycles between ops, and flush in single cycles and in bursts: every op in the
    pipeline during a flush is dropped, the rest come out on time."""
    rng = random.Random(7)
    ops: list[Op | None] = [random_op(rng) if rng.random() < 0.7 else None for _ in range(300)]
    flush = {c for c in range(300) if rng.random() < 0.03} | {150, 151, 152}
    n = check(ops, flush)
    assert n > 100, f"only {n} results survived the flushes: the test lost its power"


def _trajectory(rng: random.Random, steps: int) -> list[Op]:
    """Closed-loop ticks of one axis, as the datapath runs them: the model's result is the
    next tick's velocity and S-curve state; target and limits change now and then."""
    vel, a, brake = 0, 0, 0
    accel = rng.randint(1, 1 << rng.randint(1, 30)) << 6
    jerk = rng.choice((0, rng.randint(1, 1 << rng.randint(0, 31))))
    target = rng.randint(-(1 << 43), 1 << 43)
    stop = 0
    ops = []
    for _ in range(steps):
        if rng.random() < 0.02:
            target = rng.randint(-(1 << 43), 1 << 43)
        if rng.random() < 0.01:
            stop, target, jerk = 1, 0, 0  # stop mode: trapezoid to 0 with the stop decel
            accel = rng.randint(0, (1 << 32) - 1) << 6
        op = Op(vel, target, accel, jerk, a, brake, stop)
        ops.append(op)
        vel, a, brake = op.expected()
    return ops


def test_closed_loop_trajectories():
    """Realistic S-curve and trapezoid runs of 8 interleaved axes (8 > latency, so each
    axis' state is the previous result, as in the datapath)."""
    rng = random.Random(42)
    ops = interleaved([_trajectory(rng, 120) for _ in range(8)])
    assert check(ops) == len(ops)


def interleaved(trajs: list[list[Op]]) -> list[Op]:
    """One tick of every axis in turn, each tagged with its axis."""
    return [Op(o.vel, o.target, o.accel, o.jerk, o.a, o.brake, o.stop, i)
            for k in range(len(trajs[0])) for i, o in enumerate(t[k] for t in trajs)]
