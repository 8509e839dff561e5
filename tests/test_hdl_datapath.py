"""MotionDatapath in the Amaranth simulator against the golden model: exact edge cycles.

Each case is a script of inputs per cycle, applied identically to the gateware and to
``sim.model.datapath.DatapathModel``; every step rise, every dir change, the positions, the
flags and the record count must agree exactly. ``WAVES=1`` writes a VCD under build/.
"""

from __future__ import annotations

import itertools
import os
import random
import sys
from pathlib import Path

import pytest
from amaranth import Cat, Elaboratable, Module, Mux, Signal
from amaranth.sim import Simulator

from hdl.datapath import MotionDatapath, State
from hdl.ramp_seq import SEQ_RAMP_LATENCY
from sim.model.datapath import DatapathModel
from sw.formats import D1, D2, D3, JERK, N_MAX, P0, VMAX
from sw.segments import SegmentRecord, pack

AXES, TICK_LOG2, DEPTH = 2, 5, 4
TIMING = {"step_len": 2, "step_space": 2, "dir_setup": 3, "dir_hold": 2}
VMAX_RAW = VMAX.to_int(6.0)  # steps/tick


def setup_inputs(script: dict, axes: int = AXES, vmax: int = VMAX_RAW, timing=None) -> None:
    timing = timing or TIMING
    for a in range(axes):
        for k, v in timing.items():
            script.setdefault(0, []).append(("param", k, v, a))
        script[0].append(("param", "vmax", vmax, a))


#: The inputs ``registered_inputs`` delays by one cycle (levels, and the abort strobe).
REGISTERED = {"kill", "abort", "stop_request", "inhibit_pos", "inhibit_neg"}
#: The area-first datapath reads these through ``ramp_cfg_*`` and ``jog_rd_*`` (the top:
#: from the bank's block RAM).
RAMP_CFG = ("jog_accel", "jog_jerk", "stop_decel", "jog_vel")
#: what a never-written JOG_VEL word reads on the raw port (the datapath must ignore it)
UNWRITTEN = 0x5A5A_A5A5


class RampConfigRegs(Elaboratable):
    """The ramp configuration and ``jog_vel`` of an area-first datapath in flip-flops, as the
    arrays of the other build: answers ``ramp_cfg_axis`` / ``ramp_cfg_stop`` and
    ``jog_rd_axis`` a cycle later with the values of the request cycle, only for a cycle with
    ``ramp_cfg_en`` / ``jog_rd_en`` (holding the answer otherwise), as the bank's block RAM
    does; ``jog_valid`` is 0, and ``jog_word`` garbage, for an axis whose ``jog_vel`` the
    script has not set (a RAM word not written since reset, on a raw port)."""

    def __init__(self, dut: MotionDatapath) -> None:
        self.dut = dut
        for name in RAMP_CFG:
            setattr(self, name, [Signal(32, name=f"{name}{i}") for i in range(dut.axes)])
        self.jog_written = [Signal(name=f"jog_written{i}") for i in range(dut.axes)]

    def elaborate(self, platform) -> Module:
        m = Module()
        dut = m.submodules.dut = self.dut
        accel, jerk, word, valid = Signal(32), Signal(32), Signal(32), Signal()
        for i in range(dut.axes):
            with m.If(dut.ramp_cfg_en & (dut.ramp_cfg_axis == i)):
                m.d.sync += [accel.eq(Mux(dut.ramp_cfg_stop, self.stop_decel[i],
                                          self.jog_accel[i])),
                             jerk.eq(self.jog_jerk[i])]
            with m.If(dut.jog_rd_en & (dut.jog_rd_axis == i)):
                m.d.sync += [word.eq(Mux(self.jog_written[i], self.jog_vel[i], UNWRITTEN)),
                             valid.eq(self.jog_written[i])]
        m.d.comb += [dut.ramp_accel.eq(accel), dut.ramp_jerk.eq(jerk), dut.jog_word.eq(word),
                     dut.jog_valid.eq(valid),
                     # (the core: the bank's zero flags, which follow the registers)
                     dut.timing_zero.eq(Cat(*(getattr(dut, t)[i] == 0 for i in range(dut.axes)
                                              for t in TIMING)).any())]
        return m


def one_jog_start_a_cycle(script: dict) -> dict:
    """``script`` as the area-first datapath's preconditions want it (``hdl.datapath``, as
    the core's bus gives them): a jog start of several axes becomes one per axis, each two
    cycles after the one before, later ones moved on alike."""
    out: dict = {}
    starts: list[tuple[int, int]] = []  # (cycle, axis) wanted, in order
    for c in sorted(script):
        for act in script[c]:
            if act[:2] == ("strobe", "jog_start"):
                starts += [(c, a) for a in range(act[2].bit_length()) if act[2] >> a & 1]
            else:
                out.setdefault(c, []).append(act)
    last = -2
    for c, a in starts:
        c = max(c, last + 2)
        out.setdefault(c, []).append(("strobe", "jog_start", 1 << a))
        last = c
    return out


def run_both(script: dict, n_cycles: int, *, axes=AXES, tick_log2=TICK_LOG2, depth=DEPTH,
             name="case", registered=False, area_first=False):
    """Apply ``script`` {cycle: [actions]} to RTL and model; return both observations. With
    ``registered`` the RTL is built with ``registered_inputs`` and the model sees the
    inputs it registers one cycle later; ``area_first`` builds the area-first blocks (the
    same model), with the script's jog starts one a cycle (``one_jog_start_a_cycle``)."""
    if area_first:
        script = one_jog_start_a_cycle(script)
    dut = MotionDatapath(axes, tick_log2, depth, registered_inputs=registered,
                         area_first=area_first)
    top = RampConfigRegs(dut) if area_first else dut
    model = DatapathModel(axes, tick_log2, depth, area_first=area_first)
    for c in sorted(script):
        for act in script[c]:
            kind = act[0]
            mc = c + 1 if registered and kind in ("level", "strobe") and act[1] in REGISTERED \
                else c
            if kind == "param":
                model.set_param(c, act[1], act[2], act[3])
            elif kind == "level":
                model.set_level(mc, act[1], act[2], act[3] if len(act) > 3 else None)
            elif kind == "word":
                model.push_word(c, act[1])
            elif kind == "strobe":
                model.strobe(mc, act[1], act[2] if len(act) > 2 else 1)
    model.run_until(n_cycles)

    rtl = {"rises": [[] for _ in range(axes)], "dirs": [[] for _ in range(axes)]}

    async def bench(ctx):
        prev_step = [0] * axes
        prev_dir = [0] * axes
        strobes_to_clear = []
        for c in range(n_cycles):
            for sig in strobes_to_clear:
                ctx.set(sig, 0)
            strobes_to_clear = []
            for act in script.get(c, []):
                kind = act[0]
                if kind == "param" and area_first and act[1] in RAMP_CFG:
                    ctx.set(getattr(top, act[1])[act[3]], act[2])
                    if act[1] == "jog_vel":
                        ctx.set(top.jog_written[act[3]], 1)
                elif kind == "param":
                    ctx.set(getattr(dut, act[1])[act[3]], act[2])
                elif kind == "level":
                    sig = getattr(dut, act[1])
                    if len(act) > 3 and act[3] is not None:
                        cur = ctx.get(sig)
                        val = (cur | 1 << act[3]) if act[2] else (cur & ~(1 << act[3]))
                        ctx.set(sig, val)
                    else:
                        ctx.set(sig, act[2])
                elif kind == "word":
                    ctx.set(dut.word_data, act[1])
                    ctx.set(dut.word_stb, 1)
                    strobes_to_clear.append(dut.word_stb)
                elif kind == "strobe":
                    sig = getattr(dut, act[1])
                    ctx.set(sig, act[2] if len(act) > 2 else 1)
                    strobes_to_clear.append(sig)
            await ctx.tick()
            step, dirv = ctx.get(dut.step), ctx.get(dut.dir)
            for a in range(axes):
                s, d = step >> a & 1, dirv >> a & 1
                if s and not prev_step[a]:
                    rtl["rises"][a].append(c + 1)
                if d != prev_dir[a]:
                    rtl["dirs"][a].append((c + 1, d))
                prev_step[a], prev_dir[a] = s, d
        rtl["pos"] = [ctx.get(dut.pos[a]) for a in range(axes)]
        rtl["vel"] = [ctx.get(dut.vel[a]) for a in range(axes)]
        rtl["flags"] = ctx.get(dut.flags)
        rtl["done"] = ctx.get(dut.records_done)
        rtl["state"] = ctx.get(dut.state)
        rtl["level"] = ctx.get(dut.fifo_level)

    sim = Simulator(top)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    if os.environ.get("WAVES", "0") not in ("", "0"):
        out = Path("build/amaranth") / f"{name}.vcd"
        out.parent.mkdir(parents=True, exist_ok=True)
        with sim.write_vcd(str(out)):
            sim.run()
    else:
        sim.run()
    return rtl, model


def compare(rtl, model, axes=AXES):
    for a in range(axes):
        mr = model.step_edges(a)
        rr = rtl["rises"][a]
        bad = next((i for i, (x, y) in enumerate(zip(rr, mr, strict=False)) if x != y), None)
        assert rr == mr, (f"axis {a} step rises differ at index {bad}: rtl {rr[:12]} ({len(rr)}) "
                          f"model {mr[:12]} ({len(mr)})")
        assert rtl["dirs"][a] == model.dir_edges(a), (a, rtl["dirs"][a], model.dir_edges(a))
        assert rtl["pos"][a] == model.position(a), (a, rtl["pos"][a], model.position(a))
        assert rtl["vel"][a] == model.velocity(a), (a, rtl["vel"][a], model.velocity(a))
    assert rtl["flags"] == model.flags(), (bin(rtl["flags"]), bin(model.flags()))
    assert rtl["done"] == model.records_done, (rtl["done"], model.records_done)
    assert rtl["state"] == model.state, (rtl["state"], model.state)
    assert rtl["level"] == model.fifo_level(), (rtl["level"], model.fifo_level())


def rec(n, p0, v, acc=None, jerk=None, last=False) -> SegmentRecord:
    """A record from float start [steps], velocity [steps/tick], d2, d3."""
    acc = acc if acc is not None else [0.0] * len(p0)
    jerk = jerk if jerk is not None else [0.0] * len(p0)
    return SegmentRecord(n, last, tuple(P0.to_int(x + 0.5) for x in p0),
                         tuple(D1.to_int(x) for x in v), tuple(D2.to_int(x) for x in acc),
                         tuple(D3.to_int(x) for x in jerk))


def push(script, cycle, records, gap=1):
    for w in pack(records):
        script.setdefault(cycle, []).append(("word", w))
        cycle += gap
    return cycle


def test_two_records_program_end():
    script: dict = {}
    setup_inputs(script)
    c = push(script, 1, [rec(3, (0, 0), (1.3, -0.7)), rec(4, (3.9, -2.1), (0.2, 2.5), last=True)])
    script.setdefault(c + 2, []).append(("strobe", "start"))
    rtl, model = run_both(script, 400)
    compare(rtl, model)
    assert model.records_done == 2 and model.state == State.IDLE
    assert len(rtl["rises"][0]) > 3 and len(rtl["rises"][1]) > 5
    assert rtl["flags"] == 0, bin(rtl["flags"])


@pytest.mark.parametrize(("area_first", "tick_log2"), [(False, TICK_LOG2), (True, 6)],
                         ids=["timing", "area"])
def test_cubic_records_sign_changes_and_timing_waits(area_first, tick_log2):
    """Cubic records (every axis with its own d2 and d3: the area-first build hands them to
    the interpolators after the load) with sign changes and timing waits."""
    rng = random.Random(3)
    script: dict = {}
    setup_inputs(script, timing={"step_len": 3, "step_space": 4, "dir_setup": 5, "dir_hold": 2})
    recs = []
    pos = [0.0, 0.0]
    for i in range(6):
        n = rng.randint(1, 9)
        v = [rng.uniform(-5, 5), rng.uniform(-3, 3)]
        acc = [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)]
        jerk = [rng.uniform(-1, 1) * 2**-12, rng.uniform(-1, 1) * 2**-12]
        recs.append(rec(n, pos, v, acc, jerk, last=(i == 5)))
        pos = [p + rng.uniform(-4, 4) for p in pos]
    c = push(script, 0, recs[:3])
    script.setdefault(c, []).append(("strobe", "start"))
    push(script, c + 40, recs[3:])
    rtl, model = run_both(script, 1600 << (tick_log2 - TICK_LOG2), depth=4,
                          tick_log2=tick_log2, area_first=area_first, registered=area_first)
    compare(rtl, model)
    assert model.flags() & 0b0100, "expected timing waits at 5 steps/tick with 7-cycle steps"


@pytest.mark.parametrize("area_first", [False, True], ids=["timing", "area"])
@pytest.mark.parametrize("event", ["underrun", "stop", "abort", "kill", "bad_vmax"])
def test_stops(event, area_first):
    """Each way a program ends early; the area-first build at a 64-cycle tick (its sequential
    ramp needs 2 * 16 cycles)."""
    k = 6 if area_first else TICK_LOG2
    f = (1 << k) // 32  # the cycles below are for a 32-cycle tick
    script: dict = {}
    setup_inputs(script)
    for a in range(AXES):
        script[0].append(("param", "stop_decel", D2.to_int(0.4) >> 0, a))
    recs = [rec(N_MAX // 64, (0, 0), (2.5, -1.5)) for _ in range(2)]
    if event == "bad_vmax":
        recs.append(rec(5, (0, 0), (1.0, 0.0), acc=(1.5, 0.0)))
    c = push(script, 0, recs)
    script.setdefault(c, []).append(("strobe", "start"))
    if event in ("stop", "abort"):
        script.setdefault(c + 211 * f, []).append(("strobe", event))
    if event == "kill":
        script.setdefault(c + 150 * f, []).append(("level", "kill", 1))
        script.setdefault(c + 190 * f, []).append(("level", "kill", 0))
    # a later start must execute 0 stale segments
    script.setdefault(2000 * f, []).append(("strobe", "start"))
    rtl, model = run_both(script, 2600 * f, area_first=area_first, tick_log2=k)
    compare(rtl, model)
    done_before = model.records_done
    late = [x for a in range(AXES) for x in rtl["rises"][a] if x > 2000 * f]
    assert not late and rtl["done"] == done_before, f"stale motion after restart: {late[:4]}"
    assert model.state == State.ARMED, model.state
    flags = model.flags()
    if event == "underrun":
        assert flags & 1, bin(flags)
    if event == "bad_vmax":
        assert flags & 8, bin(flags)
    assert model.fifo_level() == 0


def test_bad_values_and_flag_clear():
    """A jog target beyond vmax is refused (bad_value, no motion); a zero step timing raises
    bad_value; clear_flags clears it once the cause is gone."""
    script: dict = {}
    setup_inputs(script)
    script[0] += [("param", "jog_vel", D1.to_int(7.0), 0),
                  ("param", "jog_accel", D2.to_int(1.0), 0)]
    script.setdefault(10, []).append(("strobe", "jog_start", 1))
    script.setdefault(300, []).append(("strobe", "clear_flags", 0b1000))
    script.setdefault(400, []).append(("param", "step_space", 0, 1))
    script.setdefault(410, []).append(("param", "step_space", 2, 1))
    rtl, model = run_both(script, 500)
    compare(rtl, model)
    assert not rtl["rises"][0], "a refused jog moved the axis"
    assert rtl["flags"] == 0b1000, bin(rtl["flags"])
    script.setdefault(450, []).append(("strobe", "clear_flags", 0b1000))
    rtl, model = run_both(script, 500)
    compare(rtl, model)
    assert rtl["flags"] == 0, bin(rtl["flags"])


@pytest.mark.parametrize("area_first", [False, True], ids=["timing", "area"])
def test_jog_trapezoid_and_scurve_inhibit(area_first):
    """A trapezoid and an S-curve jog, an inhibit, a jog stop and a stop; the area-first build
    at a 64-cycle tick, its cycles stretched alike."""
    k = 6 if area_first else TICK_LOG2
    f = (1 << k) // 32
    script: dict = {}
    setup_inputs(script)
    script[0] += [("param", "jog_vel", D1.to_int(3.0), 0),
                  ("param", "jog_accel", D2.to_int(0.3), 0),
                  ("param", "jog_vel", D1.to_int(-2.0), 1),
                  ("param", "jog_accel", D2.to_int(0.2), 1),
                  ("param", "jog_jerk", JERK.to_int(0.015), 1),
                  ("param", "stop_decel", D2.to_int(0.25), 0),
                  ("param", "stop_decel", D2.to_int(0.25), 1)]
    script.setdefault(5, []).append(("strobe", "jog_start", 0b11))
    script.setdefault(300 * f, []).append(("level", "inhibit_neg", 1, 1))
    script.setdefault(420 * f, []).append(("level", "inhibit_neg", 0, 1))
    script.setdefault(700 * f, []).append(("strobe", "jog_stop", 0b01))
    script.setdefault(900 * f, []).append(("strobe", "stop"))
    rtl, model = run_both(script, 1500 * f, area_first=area_first, tick_log2=k)
    compare(rtl, model)
    assert len(rtl["rises"][0]) > 20 and len(rtl["rises"][1]) > 20


@pytest.mark.parametrize("offset", [-1, 0, 1, 3, 5])
@pytest.mark.parametrize("area_first", [False, True], ids=["timing", "area"])
def test_ramp_config_written_around_each_entry(area_first, offset):
    """``jog_accel``, ``jog_jerk`` and ``stop_decel`` of axis 1 change one cycle before, in
    and one, three and five cycles after each of its ramp entries, through a jog and a stop:
    the ramp uses the values of its entry cycle (on the area-first build they come from
    block RAM a cycle later and are read again at the ramp's step 5, and must still be
    those)."""
    k = 6 if area_first else TICK_LOG2
    period = 1 << k
    entry1 = period - 1 + (16 if area_first else 1)  # axis 1 enters tick + 16 (area) or + 1
    script: dict = {}
    setup_inputs(script)
    script[0] += [("param", "jog_vel", D1.to_int(2.5), 0),
                  ("param", "jog_vel", D1.to_int(-3.0), 1),
                  ("param", "jog_accel", D2.to_int(0.2), 0),
                  ("param", "stop_decel", D2.to_int(0.3), 0)]
    script.setdefault(3, []).append(("strobe", "jog_start", 0b11))
    rng = random.Random(offset + 7 * area_first)
    ticks = 60
    for t in range(ticks):
        c = entry1 + t * period + offset
        name = ("jog_accel", "jog_jerk", "stop_decel")[t % 3]
        value = {"jog_accel": D2.to_int(rng.choice([0.0, 0.05, 0.4, 1.5])),
                 "jog_jerk": rng.choice([0, JERK.to_int(0.01), JERK.to_int(0.2)]),
                 "stop_decel": D2.to_int(rng.choice([0.0, 0.1, 0.6]))}[name]
        script.setdefault(c, []).append(("param", name, value, 1))
    script.setdefault(40 * period + 5, []).append(("strobe", "stop"))
    rtl, model = run_both(script, (ticks + 4) * period, area_first=area_first, tick_log2=k)
    compare(rtl, model)
    assert len(rtl["rises"][1]) > 20, len(rtl["rises"][1])


@pytest.mark.parametrize("offset", [-4, -3, -2, -1, 0, 1])
def test_jog_start_around_each_entry_area_first(offset):
    """Jog starts with new ``jog_vel`` values, each tick another axis, on 4 axes, whose strobe
    comes ``offset`` cycles from the axis' ramp entry: the area-first build acts on a jog
    strobe two cycles late (its ``JOG_VEL`` read from block RAM) and reads the entry's
    target from block RAM in the cycle before the entry, so a start acting there (offset -3)
    counts from the axis' next entry (it writes the axis' other word); offsets -4..1 put the
    acting cycle two before to three after the entry. RTL and model agree on every edge."""
    axes, k = 4, 7
    period = 1 << k
    script: dict = {}
    setup_inputs(script, axes=axes, vmax=VMAX.to_int(8.0))
    for a in range(axes):
        script[0] += [("param", "jog_vel", D1.to_int(1.0), a),
                      ("param", "jog_accel", D2.to_int(0.5), a),
                      ("param", "jog_jerk", JERK.to_int(0.1) if a % 2 else 0, a)]
    script.setdefault(3, []).append(("strobe", "jog_start", (1 << axes) - 1))
    rng = random.Random(40 + offset)
    ticks = 48
    for t in range(2, ticks):
        a = t % axes
        c = t * period - 1 + SEQ_RAMP_LATENCY * a + offset  # axis a enters tick + 16 a
        script.setdefault(c - 3, []).append(
            ("param", "jog_vel", D1.to_int(rng.choice([-6.0, -2.5, 0.0, 1.5, 4.0, 7.0])), a))
        script.setdefault(c, []).append(("strobe", "jog_start", 1 << a))
    rtl, model = run_both(script, (ticks + 4) * period, axes=axes, tick_log2=k,
                          registered=True, area_first=True, name=f"jog_entry{offset}")
    compare(rtl, model, axes=axes)
    assert all(len(r) > 30 for r in rtl["rises"]), [len(r) for r in rtl["rises"]]


@pytest.mark.parametrize("delay", [0, 1, 2, 3])
@pytest.mark.parametrize("event", ["stop", "abort", "kill", "stop_request"])
def test_jog_start_meets_a_stop_area_first(event, delay):
    """The area-first build acts on a jog strobe two cycles after it (``JOG_VEL`` comes from
    block RAM): a kill, abort or stop ``delay`` cycles after the strobe drops the start when
    it falls in the strobe's cycle or the one after (0, 1), as in its acting cycle (2); one
    cycle later (3) it meets a jog that has begun. Here every event is one cycle long, so a
    start that the event did not drop would jog (checked with no event at all)."""
    k = 6
    script: dict = {}
    setup_inputs(script)
    script[0] += [("param", "jog_vel", D1.to_int(3.0), 0),
                  ("param", "jog_accel", D2.to_int(0.5), 0),
                  ("param", "stop_decel", D2.to_int(0.5), 0)]
    s = 40
    script.setdefault(s, []).append(("strobe", "jog_start", 1))
    rtl, model = run_both(dict(script), 700, area_first=True, tick_log2=k, name="jog_free")
    compare(rtl, model)
    assert len(rtl["rises"][0]) > 10, "the jog start alone must move the axis"
    at = s + delay
    if event in ("stop", "abort"):
        script.setdefault(at, []).append(("strobe", event))
    else:
        script.setdefault(at, []).append(("level", event, 1))
        script.setdefault(at + 1, []).append(("level", event, 0))
    rtl, model = run_both(script, 700, area_first=True, tick_log2=k, name=f"jog_{event}")
    compare(rtl, model)
    assert not rtl["rises"][0], f"a jog start {delay} cycles before a {event} moved the axis"


def test_jog_start_of_an_unwritten_jog_vel_area_first():
    """The area-first build reads ``JOG_VEL`` from block RAM, whose word means nothing until
    the bus writes it (the bank's ``valid`` says so; the harness then hands garbage): a jog
    start of an axis whose ``jog_vel`` was never set aims at 0, as the register's reset value
    would: no motion, no ``bad_value``, while the other axis jogs."""
    k = 6
    script: dict = {}
    setup_inputs(script)
    script[0] += [("param", "jog_vel", D1.to_int(2.0), 0),
                  ("param", "jog_accel", D2.to_int(0.5), 0),
                  ("param", "jog_accel", D2.to_int(0.5), 1)]
    script.setdefault(10, []).append(("strobe", "jog_start", 0b01))
    script.setdefault(12, []).append(("strobe", "jog_start", 0b10))
    rtl, model = run_both(script, 700, area_first=True, tick_log2=k, name="jog_unwritten")
    compare(rtl, model)
    assert len(rtl["rises"][0]) > 10 and not rtl["rises"][1], [len(r) for r in rtl["rises"]]
    assert rtl["flags"] == 0, bin(rtl["flags"])


#: Stop moments around a tick (tick cycle = phase T - 1): the ramp feeds axis i in cycle
#: tick + i, so a stop at phases T - 1 .. AXES - 3 (31, 0, 1) lands while a jog sequence still
#: has axes to feed; 2 .. 4 are just after it.
STOP_PHASES = [31, 0, 1, 2, 3, 4]


@pytest.mark.parametrize("phase", [*STOP_PHASES, *(pytest.param(p, marks=pytest.mark.slow)
                                                   for p in range(5, 31))])
@pytest.mark.parametrize("jog_accel", [0.0, 1.0])
def test_stop_during_jog_at_every_tick_phase(phase, jog_accel):
    """Four axes jog at +-3 steps/tick (jog accel 0 = no limit, or 1.0, four times the stop
    decel); a stop request lands at ``phase`` of the tick. Every axis must decelerate at its
    stop decel (0.25 steps/tick²), whatever the phase: from 3 steps/tick that is 16.5 steps
    once the deceleration starts, plus up to one tick at 3 steps/tick before it does, ± 2 for
    the phase accumulators. Not an immediate stop, and not the jog accel, for the axes the
    ramp has not yet fed in that tick. RTL and model agree on every edge."""
    _stop_during_jog(phase, jog_accel, area_first=False)


#: The same on the area-first build (tick 128 cycles): its ramp feeds axis i in cycle
#: tick + 16 i, and lands each 16 cycles later; phases near each entry and landing (the
#: request passes the input register first, so a stop at phase p acts from p + 1).
AREA_STOP_PHASES = [127, 0, 14, 15, 16, 31, 47, 48, 63, 64]
#: Stops whose mode change (jog -> stop, through the input register) falls in the cycle
#: before, or in, an axis' ramp entry (entries at tick phases 127, 15, 31, 47).
AREA_MODE_FLIP_PHASES = [125, 126, 13, 14, 29, 30, 45, 46]


@pytest.mark.parametrize("phase", [*AREA_STOP_PHASES,
                                   *(pytest.param(p, marks=pytest.mark.slow)
                                     for p in range(1, 127) if p not in AREA_STOP_PHASES)])
@pytest.mark.parametrize("jog_accel", [0.0, 1.0])
def test_stop_during_jog_at_every_tick_phase_area_first(phase, jog_accel):
    """As above, on the area-first build, whose ramp sequence spans 64 of the tick's 128
    cycles."""
    _stop_during_jog(phase, jog_accel, area_first=True)


def scurve_jog_script(axes: int) -> dict:
    """Every axis jogs to +-3 steps/tick (odd axes +) from cycle 5, S-curve (jog accel 0.5,
    jerk 0.05), stop decel 0.25."""
    script: dict = {}
    setup_inputs(script, axes=axes)
    for a in range(axes):
        script[0] += [("param", "jog_vel", D1.to_int(3.0 if a % 2 else -3.0), a),
                      ("param", "jog_accel", D2.to_int(0.5), a),
                      ("param", "jog_jerk", JERK.to_int(0.05), a),
                      ("param", "stop_decel", D2.to_int(0.25), a)]
    script.setdefault(5, []).append(("strobe", "jog_start", (1 << axes) - 1))
    return script


@pytest.mark.parametrize("phase", AREA_MODE_FLIP_PHASES)
def test_stop_during_scurve_jog_as_the_mode_flips_at_an_entry_area_first(phase):
    """An S-curve jog of four axes (jog accel 0.5, jerk 0.05, stop decel 0.25) stopped so
    that the mode flips in the cycle before or in a ramp entry: the entering axis must ask
    for, and ramp at, the mode of its entry cycle (stop: its stop decel, no jerk), the axes
    after it likewise. RTL and model agree on every edge; all end idle at rest."""
    axes, k = 4, 7
    T = 1 << k
    script = scurve_jog_script(axes)
    t_stop = 12 * T + phase  # near full speed: the S-curve reaches 0.5 after 10 ticks
    script.setdefault(t_stop, []).append(("level", "stop_request", 1))
    rtl, model = run_both(script, t_stop + 20 * T, axes=axes, tick_log2=k,
                          name=f"scurve_stop{phase}", registered=True, area_first=True)
    compare(rtl, model, axes=axes)
    assert all(len(rtl["rises"][a]) > 10 for a in range(axes)), [len(r) for r in rtl["rises"]]
    assert rtl["state"] == State.IDLE and not any(rtl["vel"]), (rtl["state"], rtl["vel"])


@pytest.mark.parametrize("delay", [-1, 0, 1, 2])
def test_stop_while_an_scurve_axis_is_in_flight_area_first(delay, monkeypatch):
    """An S-curve jog of four axes reversed after 5 ticks, then stopped so that the mode
    flips (through the input register: ``delay + 2`` cycles after the entry) while axis 1's
    ramp step of tick 8 is in flight, in the cycles between its reads of ``jog_jerk``
    (:attr:`hdl.ramp_seq.SeqRamp.operand_cycles`). That step applies the jerk itself (its
    new acceleration is 0 as the reversal's crosses zero), so it needs the jerk of its entry
    cycle's mode all through: the datapath holds it. RTL and model agree on every edge."""
    import sim.model.datapath_control as control

    applies_jerk: list[tuple[int, int]] = []  # (entry cycle, axis) of steps applying the jerk
    ramp_tick = control.ramp_tick

    def spy(vel, target, accel, jerk, a, brake):
        res = ramp_tick(vel, target, accel, jerk, a, brake)
        if jerk and res[1] == 0 and abs(target - vel) >= jerk and res[0] != target:
            applies_jerk.append((sys._getframe(1).f_locals["x"], sys._getframe(1).f_locals["cur"]))
        return res

    monkeypatch.setattr(control, "ramp_tick", spy)
    axes, k = 4, 7
    T = 1 << k
    entry = 8 * T + SEQ_RAMP_LATENCY - 1  # axis 1's entry in tick 8
    script = scurve_jog_script(axes)
    t_rev = 5 + 5 * T
    for a in range(axes):
        script.setdefault(t_rev - 1, []).append(
            ("param", "jog_vel", D1.to_int(-3.0 if a % 2 else 3.0), a))
    script.setdefault(t_rev, []).append(("strobe", "jog_start", (1 << axes) - 1))
    script.setdefault(entry + delay, []).append(("level", "stop_request", 1))
    rtl, model = run_both(script, entry + 20 * T, axes=axes, tick_log2=k,
                          name=f"scurve_in_flight{delay}", registered=True, area_first=True)
    assert (entry, 1) in applies_jerk, ("the scenario lost its point: axis 1's step at "
                                        f"{entry} does not apply the jerk", applies_jerk)
    compare(rtl, model, axes=axes)
    assert rtl["state"] == State.IDLE and not any(rtl["vel"]), (rtl["state"], rtl["vel"])


def _stop_during_jog(phase: int, jog_accel: float, area_first: bool) -> None:
    axes, v, decel = 4, 3.0, 0.25
    tick_log2 = 7 if area_first else 5
    T = 1 << tick_log2
    script: dict = {}
    setup_inputs(script, axes=axes)
    for a in range(axes):
        script[0] += [("param", "jog_vel", D1.to_int(v if a % 2 else -v), a),
                      ("param", "jog_accel", D2.to_int(jog_accel), a),
                      ("param", "stop_decel", D2.to_int(decel), a)]
    script.setdefault(5, []).append(("strobe", "jog_start", (1 << axes) - 1))
    t_stop = 6 * T + phase
    script.setdefault(t_stop, []).append(("level", "stop_request", 1))
    rtl, model = run_both(script, t_stop + 20 * T, axes=axes, tick_log2=tick_log2,
                          name=f"stop_phase{phase}", registered=area_first,
                          area_first=area_first)
    compare(rtl, model, axes=axes)
    want = sum(v - decel * k for k in range(1, int(v / decel)))  # 2.75 + 2.5 + ... + 0.25
    for a in range(axes):
        after = [c for c in rtl["rises"][a] if c > t_stop + 2]
        assert want - 2 <= len(after) <= want + v + 2, (
            f"axis {a}: {len(after)} steps after a stop at tick phase {phase}, expected "
            f"{want} to {want + v} (decel {decel} steps/tick²)")
    assert rtl["state"] == State.IDLE and not any(rtl["vel"]), (rtl["state"], rtl["vel"])


def limit_push_script(pressed: bool, tick: int = 32) -> dict:
    """Both axes jog at +2 steps/tick for 20 ticks, into a pressed max limit if ``pressed``;
    jog_stop; axis 0's switch opens at cycle 900 (axis 1's stays pressed); from 1301 both jog
    at -2 steps/tick, away from the switch, for 10 ticks. The cycles are for a 32-cycle
    ``tick``; a longer tick stretches them."""
    s = tick // 32
    script: dict = {}
    setup_inputs(script)
    for a in range(AXES):
        script[0] += [("param", "jog_vel", D1.to_int(2.0), a),
                      ("param", "jog_accel", D2.to_int(0.5), a)]
        if pressed:
            script[0].append(("level", "inhibit_pos", 1, a))
    script.setdefault(5, []).append(("strobe", "jog_start", 0b11))
    script.setdefault(5 + 20 * tick, []).append(("strobe", "jog_stop", 0b11))
    if pressed:
        script.setdefault(900 * s, []).append(("level", "inhibit_pos", 0, 0))
    script.setdefault(1300 * s, []).extend(("param", "jog_vel", D1.to_int(-2.0), a)
                                           for a in range(AXES))
    script.setdefault(1301 * s, []).append(("strobe", "jog_start", 0b11))
    script.setdefault(1301 * s + 10 * tick, []).append(("strobe", "jog_stop", 0b11))
    return script


@pytest.mark.parametrize("area_first", [False, True], ids=["timing", "area"])
def test_limit_release_after_pushing_gives_no_burst(area_first):
    """Reliability finding 2: steps the command moved into a pressed switch are dropped, not
    held. The same jog without the switch emits the steps it commands (> 30); with it, 0 steps
    toward the switch before or after the release, no dir change toward it, and the move away
    starts within 4 ticks of its jog_start on both axes (held steps would first have to be
    worked off: > 30 steps of command at <= 2 steps/tick is over 15 ticks). The area-first
    build runs it at a 64-cycle tick (its sequential ramp needs 2 * 16 cycles)."""
    k = 6 if area_first else TICK_LOG2
    tick, s = 1 << k, (1 << k) // 32
    free, _ = run_both(limit_push_script(pressed=False, tick=tick), 1301 * s,
                       name="limit_push_free", area_first=area_first, tick_log2=k)
    pushed_steps = [len(r) for r in free["rises"]]
    assert min(pushed_steps) > 30, f"the jog must command > 30 steps, got {pushed_steps}"

    rtl, model = run_both(limit_push_script(pressed=True, tick=tick), 2000 * s,
                          name="limit_push", area_first=area_first, tick_log2=k)
    compare(rtl, model)
    for a in range(AXES):
        rises = rtl["rises"][a]
        early = [c for c in rises if c < 1301 * s]
        assert not early, (f"axis {a}: {len(early)} steps before the move away (toward the "
                           f"switch, or a burst after axis 0's release at 900): {early[:8]}")
        assert rtl["dirs"][a] == [], f"axis {a}: dir changed toward the switch: {rtl['dirs'][a]}"
        assert rises and rises[0] <= 1301 * s + 4 * tick, (
            f"axis {a}: the move away must start within 4 ticks of its jog_start, first step "
            f"at {rises[0] if rises else None}")
        assert rtl["pos"][a] == -len(rises), (a, rtl["pos"][a], len(rises))
        assert len(rises) > 15, f"axis {a}: only {len(rises)} steps away"


def test_overflow_refuses_whole_record():
    script: dict = {}
    setup_inputs(script)
    recs = [rec(2, (i, 0), (0.5, 0.5), last=(i == 6)) for i in range(7)]
    c = push(script, 0, recs)
    script.setdefault(c + 3, []).append(("strobe", "start"))
    rtl, model = run_both(script, 800, depth=4)
    compare(rtl, model)
    assert model.flags() & 2, "7 records into a depth-4 FIFO must overflow"
    assert model.records_done == 4, model.records_done


@pytest.mark.parametrize(("length", "space"), [(1, 1), (10, 10)])
def test_max_step_rate_all_axes(length, space):
    """All 4 axes at once at the fastest legal rate for the step timing: one step every
    ``length + space`` cycles (25 MHz at 50 MHz for 1 + 1; 2.5 MHz for 10 + 10)."""
    axes, k = 4, 6
    period = length + space
    v = (1 << k) / period  # steps/tick
    script: dict = {}
    setup_inputs(script, axes=axes, vmax=VMAX.to_int(v),
                 timing={"step_len": length, "step_space": space, "dir_setup": 1, "dir_hold": 1})
    n = 4
    r = SegmentRecord(n, True, tuple(P0.to_int(0.5) for _ in range(axes)),
                      tuple(D1.to_int(v if a % 2 == 0 else -v) for a in range(axes)),
                      (0,) * axes, (0,) * axes)
    c = push(script, 0, [r])
    script.setdefault(c, []).append(("strobe", "start"))
    rtl, model = run_both(script, 3 * (n + 2) << k, axes=axes, tick_log2=k, depth=2)
    compare(rtl, model, axes=axes)
    for a in range(axes):
        rises = rtl["rises"][a]
        assert len(rises) == int(n * v + 0.5), (len(rises), n * v)
        gaps = {y - x for x, y in itertools.pairwise(rises)}
        assert gaps == {period}, f"axis {a}: step intervals {sorted(gaps)} != {period} cycles"


def random_scenario(seed: int, n_cycles: int, axes: int = AXES) -> dict:
    """Random records, strobes, levels and parameter changes at random cycles."""
    rng = random.Random(seed)
    script: dict = {}
    timing = {k: rng.randint(1, 4) for k in TIMING}
    setup_inputs(script, axes=axes, vmax=VMAX.to_int(rng.uniform(2, 8)), timing=timing)
    for a in range(axes):
        script[0] += [("param", "stop_decel", D2.to_int(rng.choice([0, 0.05, 0.3, 2.0])), a),
                      ("param", "jog_vel", D1.to_int(rng.uniform(-6, 6)), a),
                      ("param", "jog_accel", D2.to_int(rng.choice([0, 0.1, 0.5])), a),
                      ("param", "jog_jerk", rng.choice([0, JERK.to_int(0.02)]), a)]

    def at(c, act):
        script.setdefault(c, []).append(act)

    c = 1
    for _ in range(rng.randint(2, 4)):  # bursts of records
        recs = [rec(rng.randint(1, 6), [rng.uniform(-3, 3) for _ in range(axes)],
                    [rng.uniform(-4, 4) for _ in range(axes)],
                    [rng.uniform(-0.3, 0.3) for _ in range(axes)],
                    [rng.uniform(-1, 1) * 2**-12 for _ in range(axes)], last=rng.random() < 0.3)
                for _ in range(rng.randint(1, 5))]
        c = push(script, c, recs)
        c += rng.randint(0, n_cycles // 4)
    for _ in range(rng.randint(4, 12)):
        t = rng.randint(1, n_cycles - 50)
        kind = rng.choice(["start", "start", "stop", "abort", "kill", "stop_request", "inh",
                           "jog", "jog_stop", "clear", "vmax", "timing"])
        if kind in ("start", "stop", "abort"):
            at(t, ("strobe", kind))
        elif kind in ("kill", "stop_request"):
            at(t, ("level", kind, 1))
            at(t + rng.randint(1, 40), ("level", kind, 0))
        elif kind == "inh":
            side, a = rng.choice(["inhibit_pos", "inhibit_neg"]), rng.randrange(axes)
            at(t, ("level", side, 1, a))
            at(t + rng.randint(1, 300), ("level", side, 0, a))
        elif kind == "jog":
            at(t, ("strobe", "jog_start", rng.randint(1, (1 << axes) - 1)))
        elif kind == "jog_stop":
            at(t, ("strobe", "jog_stop", rng.randint(1, (1 << axes) - 1)))
        elif kind == "clear":
            at(t, ("strobe", "clear_flags", rng.randint(1, 15)))
        elif kind == "vmax":
            at(t, ("param", "vmax", VMAX.to_int(rng.uniform(1, 8)), rng.randrange(axes)))
        else:
            at(t, ("param", rng.choice(list(TIMING)), rng.randint(0, 5), rng.randrange(axes)))
    return script


SLOW_SEEDS = [pytest.param(s, marks=pytest.mark.slow) for s in range(12, 300)]


@pytest.mark.parametrize("seed", [*range(12), *SLOW_SEEDS])
def test_random_control_events(seed):
    """Records, stops, aborts, kills, stop requests, inhibits, jogs, flag clears and parameter
    changes at random cycles: RTL and model agree on every edge and every status."""
    n = 3000
    rtl, model = run_both(random_scenario(seed, n), n, name=f"random{seed}")
    compare(rtl, model)


@pytest.mark.parametrize("seed", [*range(4), *(pytest.param(s, marks=pytest.mark.slow)
                                              for s in range(4, 60))])
@pytest.mark.parametrize("axes", [AXES, 4])
def test_random_control_events_registered_inputs(seed, axes):
    """The same with ``registered_inputs`` (the top's build): RTL and the model fed the
    kills, aborts, stop requests and inhibits one cycle later agree on everything."""
    n = 3000
    kw = {"axes": 4, "tick_log2": 5, "depth": 4} if axes == 4 else {}
    rtl, model = run_both(random_scenario(2000 + seed, n, axes=axes), n, registered=True,
                          name=f"random_reg{axes}_{seed}", **kw)
    compare(rtl, model, axes=axes)


@pytest.mark.parametrize("seed", [*range(4), *(pytest.param(s, marks=pytest.mark.slow)
                                              for s in range(4, 60))])
@pytest.mark.parametrize(("axes", "tick_log2"), [(4, 7), (2, 6), (1, 5)])
def test_random_control_events_area_first(seed, axes, tick_log2):
    """The iCE40 builds' datapath (area-first blocks, registered inputs; 4, 2 and 1 axes at
    the shortest tick each allows) against the same model: every edge and every status
    agree."""
    n = 3000
    rtl, model = run_both(random_scenario(3000 + seed, n, axes=axes), n, registered=True,
                          area_first=True, axes=axes, tick_log2=tick_log2, depth=4,
                          name=f"random_area{axes}_{seed}")
    compare(rtl, model, axes=axes)


@pytest.mark.parametrize("seed", range(3))
def test_random_control_events_4_axes(seed):
    """The same with 4 axes, so the time-shared ramp runs its full 4-cycle sequence."""
    n = 3000
    rtl, model = run_both(random_scenario(1000 + seed, n, axes=4), n, axes=4, tick_log2=5,
                          depth=4, name=f"random4_{seed}")
    compare(rtl, model, axes=4)


def test_model_constants_match_gateware():
    from hdl.ramp import RAMP_LATENCY as HDL_LATENCY
    from sim.model.ramp import RAMP_LATENCY as MODEL_LATENCY

    assert HDL_LATENCY == MODEL_LATENCY, (HDL_LATENCY, MODEL_LATENCY)
