"""``hdl.interpolator.AxisInterpolator`` with ``registered_next`` (the area-first build)
beside the combinational one: the same positions and velocities in every cycle, as long as
an advance comes at least two cycles after ``vel`` or ``d2`` last changed (the datapath's
ticks do), and ``vel_next`` one cycle late. With ``external_d2`` as well (no d2 / d3: the new
d2 given two cycles after each load and advance, as the datapath's d2 service gives it) and
``rebase_p0`` (a rebase takes ``p0``, given ``rebase_pos + 1/2`` as the datapath's FIFO shadow
gives it): the same, with ``vel_next`` outside those cycles."""

from __future__ import annotations

import random

from amaranth import Module
from amaranth.sim import Simulator

from hdl.interpolator import AxisInterpolator
from sw.formats import ACC_FRAC, D1, D2, D3, P0, POSITION, VEL_ACC

K = 5
INPUTS = ("load", "advance", "set_vel", "rebase", "zero_vel")


def _run(events: list[dict], cycles: int) -> list[tuple]:
    """Drive the variants with ``events[c]`` (inputs of cycle c); return per cycle (cmd, vel,
    vel_next) of each: combinational, registered, registered without d2 / d3 (given the
    new d2 two cycles after each load and advance, unless a rebase comes first)."""
    comb, reg = AxisInterpolator(K), AxisInterpolator(K, registered_next=True)
    late = AxisInterpolator(K, registered_next=True, external_d2=True, rebase_p0=True)
    m = Module()
    m.submodules.comb, m.submodules.reg, m.submodules.late = comb, reg, late
    trace: list[tuple] = []
    slots: dict[int, int] = {}  # cycle -> the d2 the late variant is given then
    d2 = [0, 0]  # the d2 and d3 the datapath keeps for the late variant (its d2 service)

    async def bench(ctx):
        for c in range(cycles):
            ev = events[c] if c < len(events) else {}
            if ev.get("rebase"):  # (the FIFO, flushed, hands out nothing more)
                d2[:] = [0, 0]
                for k in [k for k in slots if k >= c]:
                    del slots[k]
            elif ev.get("load"):
                d2[:] = [ev["d2_in"] << (ACC_FRAC - D2.frac), ev["d3_in"]]
                slots[c + 2] = d2[0]
            elif ev.get("advance") and not ev.get("zero_vel"):
                d2[0] += d2[1]
                slots[c + 2] = d2[0]
            for dut in (comb, reg, late):
                for name in INPUTS:
                    ctx.set(getattr(dut, name), ev.get(name, 0))
                for name in ("p0", "d1", "d2_in", "d3_in", "vel_in", "rebase_pos"):
                    if name in ev and (dut is not late or name not in ("d2_in", "d3_in",
                                                                       "vel_in", "rebase_pos")):
                        ctx.set(getattr(dut, name), ev[name])
            if ev.get("rebase"):  # rebase_pos + 1/2 step, as a P0 value
                ctx.set(late.p0, ev["rebase_pos"] << P0.frac | 1 << (P0.frac - 1))
            nxt = events[c + 1] if c + 1 < len(events) else {}
            if nxt.get("set_vel"):  # the ramp's velocity change, in the cycle before
                assert c not in slots and not ev, f"cycle {c}: no room for a velocity change"
                ctx.set(late.d2_slot, 1)
                ctx.set(late.d2_now, nxt["vel_in"] - ctx.get(late.vel))
            else:
                ctx.set(late.d2_slot, c in slots)
                ctx.set(late.d2_now, slots.get(c, 0x5A_5A5A_5A5A - (1 << 39)))  # garbage
            trace.append(tuple(ctx.get(getattr(d, s)) for d in (comb, reg, late)
                               for s in ("cmd", "vel", "vel_next")))
            await ctx.tick()

    sim = Simulator(m)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return trace


def _random_events(rng: random.Random, cycles: int, gap: int = 2) -> list[dict]:
    """Random loads, ramp velocities, rebases and stops; an advance only ``gap`` or more
    cycles after the last change of vel or d2."""
    events: list[dict] = []
    last_change = -10
    for c in range(cycles):
        ev: dict = {}
        k = rng.random()
        if k < 0.04:
            ev.update(load=1, p0=rng.randint(P0.min_int, P0.max_int) >> 8,
                      d1=rng.randint(D1.min_int, D1.max_int),
                      d2_in=rng.randint(D2.min_int, D2.max_int) >> rng.randint(0, 20),
                      d3_in=rng.randint(D3.min_int, D3.max_int) >> rng.randint(0, 16),
                      zero_vel=int(rng.random() < 0.1))
        elif k < 0.06 and c - last_change >= 4:  # (a quiet cycle before, no d2 slot in it)
            ev.update(set_vel=1, vel_in=rng.randint(VEL_ACC.min_int, VEL_ACC.max_int))
        elif k < 0.07:
            ev.update(rebase=1, rebase_pos=rng.randint(POSITION.min_int, POSITION.max_int))
        elif k < 0.08:
            ev.update(zero_vel=1)
        elif k < 0.3 and c - last_change >= gap:
            ev.update(advance=1)
        if ev:
            last_change = c
        events.append(ev)
    return events


def test_registered_vel_next_matches_the_combinational_interpolator():
    rng = random.Random(9)
    n = 4000
    events = _random_events(rng, n)
    trace = _run(events, n)
    advances = sum(e.get("advance", 0) for e in events)
    assert advances > 300, advances
    for c, t in enumerate(trace):
        assert t[0:2] == t[3:5], f"cycle {c}: (cmd, vel) comb {t[0:2]} registered {t[3:5]}"
        if c > 0:
            before = trace[c - 1][2]
            assert t[5] == before, f"cycle {c}: vel_next {t[5]}, the cycle before {before}"


def test_an_advance_right_after_a_change_is_what_the_precondition_excludes():
    """The registered variant is only equivalent under its precondition: an advance in the
    cycle right after a load takes the stale sum."""
    ev = [{}] * 3 + [{"load": 1, "p0": 0, "d1": D1.to_int(0.5), "d2_in": D2.to_int(0.25),
                      "d3_in": 0}, {"advance": 1}] + [{}] * 3
    trace = _run(ev, len(ev))
    assert trace[-1][1] != trace[-1][4], trace[-1]


def test_external_d2_matches_the_interpolator_that_keeps_it():
    """As the datapath drives it: no advance or load in the four cycles after a load or an
    advance (its ticks are at least 32 cycles apart), and no advance after a ramp velocity,
    a stop or a rebase before the next load (advances are Run ticks, where only loads and
    advances change the velocity). Positions and velocities agree in every cycle, vel_next
    from the cycle after the new d2 until the next other change."""
    rng = random.Random(11)
    n = 5000
    events = _random_events(rng, n)
    stale = True  # no load since the last ramp velocity, stop or rebase
    for c, ev in enumerate(events):
        if ev.get("advance") and stale:
            events[c] = ev = {}
        if ev.get("load"):
            stale = bool(ev.get("zero_vel"))
        elif ev:
            stale = stale or not ev.get("advance")
        if ev.get("load") or ev.get("advance"):
            for k in range(c + 1, min(c + 5, n)):
                if events[k].get("load") or events[k].get("advance"):
                    events[k] = {}
    trace = _run(events, n)
    loads = [c for c, e in enumerate(events) if e.get("load")]
    advances = [c for c, e in enumerate(events) if e.get("advance")]
    assert len(loads) > 80 and len(advances) > 200, (len(loads), len(advances))
    # vel_next is vel + d2 from the cycle after the new d2 (two after the load or advance)
    # until the next change of another kind
    valid, checked = set(), 0
    for c0 in sorted(loads + advances):
        if events[c0].get("zero_vel"):
            continue
        k = c0 + 1  # the first cycle whose event may end the window
        while k < n and not events[k]:
            if k >= c0 + 3:
                valid.add(k)
            k += 1
    for c, t in enumerate(trace):
        assert t[6:8] == t[3:5], f"cycle {c}: (cmd, vel) late {t[6:8]} registered {t[3:5]}"
        if c in valid:
            checked += 1
            assert t[8] == t[5], f"cycle {c}: vel_next late {t[8]} registered {t[5]}"
    assert checked > 1000, checked
