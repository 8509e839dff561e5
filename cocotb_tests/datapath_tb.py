"""cocotb testbench of ``MotionDatapath`` against the golden model ``sim.model.datapath``.

Parameters come from the environment (set by ``cocotb_tests/test_datapath.py``): ``AXES``,
``TICK_LOG2``, ``FIFO_DEPTH``, ``N_SEGMENTS``, ``DP_SEED``.

Cycle convention: cycle 0 is the clock period after the last reset edge; inputs for cycle ``c``
are driven at its falling edge; a step rise seen at time ``t`` is in cycle ``(t - t0) / P``.
The testbench never wakes per clock: the driver sleeps with ``ClockCycles`` between scripted
cycles and the monitors wake only on value changes of ``step`` / ``dir``.
"""

from __future__ import annotations

import os
import random
from collections import defaultdict

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, FallingEdge, Timer, ValueChange

from sim.model.datapath import PARAMS, DatapathModel
from sw.formats import ACC_FRAC, D1, D2, D3, JERK, P0, VMAX, record_words
from sw.segments import SegmentRecord, pack

AXES = int(os.environ.get("AXES", "4"))
TICK_LOG2 = int(os.environ.get("TICK_LOG2", "6"))
DEPTH = int(os.environ.get("FIFO_DEPTH", "16"))
N_SEG = int(os.environ.get("N_SEGMENTS", "200"))
SEED = int(os.environ.get("DP_SEED", "1"))
T = 1 << TICK_LOG2
PERIOD_NS = 10
TIMING = {"step_len": 2, "step_space": 3, "dir_setup": 4, "dir_hold": 3}


class PinMonitor:
    """Watches ``step`` and ``dir``: edge cycles per axis and an independent timing check."""

    def __init__(self, dut, t0_ns: int, timing: dict[str, int]) -> None:
        self.dut, self.t0, self.timing = dut, t0_ns, timing
        self.rises = [[] for _ in range(AXES)]
        self.falls = [[] for _ in range(AXES)]
        self.dirs = [[] for _ in range(AXES)]
        self.violations: list[str] = []
        self._last_fall = [None] * AXES
        self._last_dir = [None] * AXES
        self._last_rise = [None] * AXES
        cocotb.start_soon(self._watch_step())
        cocotb.start_soon(self._watch_dir())

    def _cycle(self) -> int:
        return (cocotb.utils.get_sim_time("ns") - self.t0) // PERIOD_NS

    async def _watch_step(self) -> None:
        prev = 0
        while True:
            await ValueChange(self.dut.step)
            v, c = int(self.dut.step.value), self._cycle()
            for a in range(AXES):
                was, now = prev >> a & 1, v >> a & 1
                L, S, DS = (self.timing[k] for k in ("step_len", "step_space", "dir_setup"))
                if now and not was:
                    self.rises[a].append(c)
                    if self._last_fall[a] is not None and c - self._last_fall[a] < S:
                        gap = c - self._last_fall[a]
                        self.violations.append(f"axis {a}: space {gap} < {S} at {c}")
                    if self._last_dir[a] is not None and c - self._last_dir[a] < DS:
                        su = c - self._last_dir[a]
                        self.violations.append(f"axis {a}: dir setup {su} < {DS} at {c}")
                    self._last_rise[a] = c
                elif was and not now:
                    self.falls[a].append(c)
                    if c - self._last_rise[a] < L:
                        hi = c - self._last_rise[a]
                        self.violations.append(f"axis {a}: pulse {hi} < {L} at {c}")
                    self._last_fall[a] = c
            prev = v

    async def _watch_dir(self) -> None:
        prev = 0
        while True:
            await ValueChange(self.dut.dir)
            v, c = int(self.dut.dir.value), self._cycle()
            for a in range(AXES):
                if (v ^ prev) >> a & 1:
                    self.dirs[a].append((c, v >> a & 1))
                    DH = self.timing["dir_hold"]
                    if int(self.dut.step.value) >> a & 1:
                        self.violations.append(f"axis {a}: dir changed while step high at {c}")
                    if self._last_fall[a] is not None and c - self._last_fall[a] < DH:
                        ho = c - self._last_fall[a]
                        self.violations.append(f"axis {a}: dir hold {ho} < {DH} at {c}")
                    self._last_dir[a] = c
            prev = v


class TB:
    """Clock, reset, scripted driver and the model fed the same script."""

    def __init__(self, dut) -> None:
        self.dut = dut
        self.script: dict[int, list] = defaultdict(list)
        self.model = DatapathModel(AXES, TICK_LOG2, DEPTH)

    def param(self, c: int, name: str, value: int, axis: int) -> None:
        self.script[c].append(("param", name, value, axis))
        self.model.set_param(c, name, value, axis)

    def level(self, c: int, name: str, value: int, axis: int | None = None) -> None:
        self.script[c].append(("level", name, value, axis))
        self.model.set_level(c, name, value, axis)

    def strobe(self, c: int, name: str, mask: int = 1) -> None:
        self.script[c].append(("strobe", name, mask))
        self.model.strobe(c, name, mask)

    def words(self, c: int, words: list[int]) -> int:
        for w in words:
            self.script[c].append(("word", w))
            self.model.push_word(c, w)
            c += 1
        return c

    def setup(self, timing=TIMING, vmax: float = 12.0) -> None:
        for a in range(AXES):
            for k, v in timing.items():
                self.param(0, k, v, a)
            self.param(0, "vmax", VMAX.to_int(vmax), a)

    async def run(self, n_cycles: int) -> PinMonitor:
        dut = self.dut
        cocotb.start_soon(Clock(dut.clk, PERIOD_NS, unit="ns").start())
        for name in ("word_stb", "start", "stop", "abort", "kill", "stop_request", "clear_flags",
                     "jog_start", "jog_stop", "inhibit_pos", "inhibit_neg"):
            getattr(dut, name).value = 0
        dut.word_data.value = 0
        for name in PARAMS:  # undriven inputs would be X in Verilog (0 in Amaranth's simulator)
            for a in range(AXES):
                getattr(dut, f"{name}__{a}").value = 0
        dut.rst.value = 1
        await ClockCycles(dut.clk, 3)
        t0 = cocotb.utils.get_sim_time("ns")
        mon = PinMonitor(dut, t0, {k: max(v, 1) for k, v in TIMING.items()})
        self.mon = mon
        await FallingEdge(dut.clk)
        dut.rst.value = 0
        cur = 0
        to_clear: set[str] = set()
        levels = {"inhibit_pos": 0, "inhibit_neg": 0}
        for c in sorted(self.script):
            if c >= n_cycles:
                break
            if c > cur:
                if to_clear:
                    await ClockCycles(dut.clk, 1, rising=False)
                    for n in to_clear:
                        getattr(dut, n).value = 0
                    to_clear = set()
                    cur += 1
                if c > cur:
                    await ClockCycles(dut.clk, c - cur, rising=False)
                cur = c
            for act in self.script[c]:
                kind = act[0]
                if kind == "param":
                    getattr(dut, f"{act[1]}__{act[3]}").value = act[2]
                elif kind == "level":
                    if act[3] is None:
                        getattr(dut, act[1]).value = act[2]
                    else:
                        bit = 1 << act[3]
                        levels[act[1]] = (levels[act[1]] | bit) if act[2] else levels[act[1]] & ~bit
                        getattr(dut, act[1]).value = levels[act[1]]
                elif kind == "word":
                    dut.word_data.value = act[1]
                    dut.word_stb.value = 1
                    to_clear.add("word_stb")
                else:
                    getattr(dut, act[1]).value = act[2]
                    to_clear.add(act[1])
        if to_clear:
            await ClockCycles(dut.clk, 1, rising=False)
            for n in to_clear:
                getattr(dut, n).value = 0
            cur += 1
        await ClockCycles(dut.clk, max(n_cycles - cur, 0), rising=False)
        await Timer(1, unit="ns")
        self.model.run_until(n_cycles)
        return mon

    def check(self) -> None:
        """Exact agreement of every edge, position and flag with the model."""
        dut, m, mon = self.dut, self.model, self.mon
        for a in range(AXES):
            me, re_ = m.step_edges(a), mon.rises[a]
            bad = next((i for i, (x, y) in enumerate(zip(re_, me, strict=False)) if x != y), None)
            where = (re_[bad:bad + 3], me[bad:bad + 3]) if bad is not None else ()
            assert re_ == me, (f"axis {a}: {len(re_)} RTL rises vs {len(me)} model, first "
                               f"difference at #{bad}: {where}")
            assert mon.dirs[a] == m.dir_edges(a), (a, mon.dirs[a][:5], m.dir_edges(a)[:5])
            pos = getattr(dut, f"pos__{a}").value.to_signed()
            assert pos == m.position(a), f"axis {a}: RTL position {pos} vs model {m.position(a)}"
        assert int(dut.flags.value) == m.flags(), (int(dut.flags.value), m.flags())
        assert int(dut.records_done.value) == m.records_done
        assert not mon.violations, f"{len(mon.violations)} timing violations: {mon.violations[:5]}"


def random_records(rng: random.Random, n: int, vmax: float = 10.0) -> list[SegmentRecord]:
    """Random cubic records chained at their exact end positions, with occasional jumps,
    zero moves, direction changes and very short and long segments."""
    pos = [0.0] * AXES
    recs = []
    for i in range(n):
        kind = rng.random()
        nt = rng.choice([1, 1, 2, 3, 5, 8, 13, 20, 40]) if kind > 0.1 else rng.randint(60, 120)
        p0, d1, d2, d3 = [], [], [], []
        for a in range(AXES):
            if rng.random() < 0.15:  # zero move on this axis
                v = acc = jrk = 0.0
            else:
                v = rng.uniform(-0.8, 0.8) * vmax * rng.choice([0.05, 0.3, 1.0])
                # |d1 + n d2 + C(n,2) d3| stays below 0.8 vmax + 0.15 vmax + 0.05 vmax
                acc = rng.uniform(-1, 1) * min(0.5, 0.15 * vmax / nt)
                jrk = rng.uniform(-1, 1) * min(2**-12, 0.1 * vmax / (nt * nt))
            jump = rng.choice([0.0] * 8 + [rng.uniform(-2, 2)])
            p0.append(P0.to_int(pos[a] + jump + 0.5))
            d1.append(D1.to_int(v))
            d2.append(D2.to_int(acc))
            d3.append(D3.to_int(jrk))
        rec = SegmentRecord(nt, i == n - 1, tuple(p0), tuple(d1), tuple(d2), tuple(d3))
        for a in range(AXES):  # the exact end position, as the next record's start
            j = nt
            P = ((rec.p0[a] << (ACC_FRAC - P0.frac)) + j * (rec.d1[a] << 12)
                 + j * (j - 1) // 2 * (rec.d2[a] << 6) + j * (j - 1) * (j - 2) // 6 * rec.d3[a])
            pos[a] = P / 2**ACC_FRAC - 0.5
        recs.append(rec)
    return recs


def stream_schedule(tb: TB, recs: list[SegmentRecord], first: int) -> int:
    """Write records so the FIFO never overflows: record i after record i-DEPTH+1 loaded
    (then DEPTH-2 records are queued), which still leaves >= DEPTH-1 ticks to prefetch it."""
    W = record_words(AXES)
    load = []
    t = first + 2 * W + 2  # record 0 committed and prefetched
    t += T - 1 - t % T  # its load tick (start is strobed at ``first``)
    for r in recs:
        load.append(t)
        t += r.n_ticks * T
    c = first
    for i, r in enumerate(recs):
        k = i - (DEPTH - 1)
        if k >= 0:
            c = max(c, load[k] + 1)
        c = tb.words(c, pack([r]))
    return t


@cocotb.test()
async def random_segments_exact(dut):
    """>= 200 random records streamed through the FIFO: 0-cycle edge error, no violations."""
    rng = random.Random(SEED)
    tb = TB(dut)
    tb.setup()
    recs = random_records(rng, N_SEG)
    W = record_words(AXES)
    tb.strobe(1, "start")
    end = stream_schedule(tb, recs, 1)
    n_cycles = max(end, 1 + 2 * W + sum(r.n_ticks for r in recs) * T) + 40 * T
    await tb.run(n_cycles)
    tb.check()
    flags = tb.model.flags()
    assert not flags & 0b1011, f"unexpected underrun/overflow/bad_value flags {flags:04b}"
    steps = sum(len(tb.mon.rises[a]) for a in range(AXES))
    dut._log.info("records %d, cycles %d, step edges %d, all exact", len(recs), n_cycles, steps)
    assert steps > 20 * len(recs), f"only {steps} steps: the stream does not move"


@cocotb.test()
async def ramp_accel_and_stop_distance(dut):
    """Jog under an acceleration limit: the step timestamps show accel <= limit; the stop
    distance equals the model's and the trapezoid formula's."""
    tb = TB(dut)
    tb.setup()
    v, a_lim, dec = 6.0, 0.05, 0.08
    tb.param(0, "jog_vel", D1.to_int(v), 0)
    tb.param(0, "jog_accel", D2.to_int(a_lim), 0)
    tb.param(0, "stop_decel", D2.to_int(dec), 0)
    if AXES > 1:
        tb.param(0, "jog_vel", D1.to_int(-v), 1)
        tb.param(0, "jog_accel", D2.to_int(a_lim), 1)
        tb.param(0, "jog_jerk", JERK.to_int(0.004), 1)
        tb.param(0, "stop_decel", D2.to_int(dec), 1)
    tb.strobe(10, "jog_start", (1 << min(AXES, 2)) - 1)
    t_stop = 400 * T + T - 1  # a tick cycle: one more full tick at v before the ramp
    tb.strobe(t_stop, "stop")
    n_cycles = t_stop + 120 * T
    await tb.run(n_cycles)
    tb.check()
    r = tb.mon.rises[0]
    # velocity from step counts in windows of 20 ticks; acceleration between windows
    win = 20 * T
    counts = [sum(1 for c in r if k * win <= c < (k + 1) * win) for k in range(n_cycles // win)]
    vel = [n_ / 20 for n_ in counts]  # steps/tick
    acc = [(vel[i + 1] - vel[i]) / 20 for i in range(len(vel) - 1)]
    k_stop = t_stop // win
    up = max(acc[: k_stop - 1])
    down = -min(acc[k_stop + 1 :])
    tol = 2 / (20 * 20)  # +-1 step per window
    assert 0.8 * a_lim <= up <= a_lim + tol, f"accel {up:.4f} vs limit {a_lim} steps/tick^2"
    assert 0.8 * dec <= down <= dec + tol, f"decel {down:.4f} vs limit {dec} steps/tick^2"
    before = sum(1 for c in r if c <= t_stop)
    dist = len(r) - before
    n = int(v / dec)  # trapezoid stop: v, v - dec, ... per tick
    formula = v + sum(v - dec * k for k in range(1, n + 1))
    # +-2 steps (window edges); 1e-9 for the float sum of the formula (228.00000000000003)
    assert abs(dist - formula) <= 2 + 1e-9, f"stop distance {dist} steps vs formula {formula:.1f}"
    dut._log.info("accel %.4f (limit %.3f), decel %.4f (limit %.3f) steps/tick^2, "
                  "stop %d steps (formula %.1f)", up, a_lim, down, dec, dist, formula)


@cocotb.test()
async def kill_and_inhibit_latency(dut):
    """Kill mid-motion: no rise after the kill cycle, the pulse in flight completes; an
    inhibit blocks steps toward its side from the next cycle."""
    rng = random.Random(SEED + 7)
    tb = TB(dut)
    tb.setup()
    recs = [SegmentRecord(100, False, (P0.to_int(0.5),) * AXES, (D1.to_int(5.3),) * AXES,
                          (0,) * AXES, (0,) * AXES) for _ in range(3)]
    c = tb.words(1, pack(recs))
    tb.strobe(c, "start")
    t_inh = c + 3 * T + rng.randint(0, T)
    tb.level(t_inh, "inhibit_pos", 1, 0)
    t_kill = c + 20 * T + rng.randint(0, T)
    tb.level(t_kill, "kill", 1)
    tb.level(t_kill + 50, "kill", 0)
    await tb.run(t_kill + 10 * T)
    tb.check()
    for a in range(AXES):
        late = [x for x in tb.mon.rises[a] if x > t_kill]
        assert not late, f"axis {a}: rises after kill at {t_kill}: {late[:3]}"
    blocked = [x for x in tb.mon.rises[0] if x > t_inh + 1]
    assert not blocked, f"axis 0 stepped toward + after inhibit at {t_inh}: {blocked[:3]}"
    if AXES > 1:
        assert any(x > t_inh + 1 for x in tb.mon.rises[1]), "axis 1 should keep moving"

