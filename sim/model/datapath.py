"""Bit-exact golden model of :class:`hdl.datapath.MotionDatapath` on Python integers.

Drive it like the gateware: inputs happen *in* a cycle (cycle 0 is the first after reset)::

    m = DatapathModel(axes=4, tick_log2=6, fifo_depth=16)
    m.set_param(0, "step_len", 3, axis=0)
    m.push_word(5, word)             # word_stb in cycle 5
    m.strobe(40, "start")
    m.run_until(100_000)             # process every cycle < 100 000
    m.step_edges(0)                  # cycles in which step[0] is first high

Inputs must come in nondecreasing cycle order and at or after the processed horizon, so a
register-level model can interleave bus writes with free-running motion. The model is
event-driven: it visits only cycles where an input arrives, a relevant tick falls (record end,
a vmax violation found in closed form, ramp ticks) or a prefetch completes; step edges come from
closed-form crossings (:mod:`sim.model.stepgen`).
"""

from __future__ import annotations

import bisect
import heapq
from collections import defaultdict
from collections.abc import Sequence

from sw.formats import check_sequential_ramp_tick, record_words
from sw.segments import SegmentRecord

from .datapath_control import ControlMixin, State
from .datapath_fifo import FifoModel
from .datapath_quiet import QuietMixin
from .ramp import RAMP_LATENCY, SEQ_RAMP_LATENCY
from .stepgen import CmdTrack, DelayedCmd, StepGenModel

__all__ = ["PARAMS", "DatapathModel", "State"]

PARAMS = ("step_len", "step_space", "dir_setup", "dir_hold", "vmax", "jog_vel", "jog_accel",
          "jog_jerk", "stop_decel")
LEVELS = ("kill", "stop_request", "inhibit_pos", "inhibit_neg")
STROBES = ("start", "stop", "abort", "jog_start", "jog_stop", "clear_flags")
FLAGS = ("underrun", "overflow", "timing_wait", "bad_value")
TIMING = ("step_len", "step_space", "dir_setup", "dir_hold")


class _Timeline:
    """A value that changes at given cycles (nondecreasing)."""

    def __init__(self, init: int = 0) -> None:
        self.c: list[int] = [0]
        self.v: list[int] = [init]

    def set(self, cycle: int, value: int) -> None:
        if self.c[-1] == cycle:
            self.v[-1] = value
        else:
            self.c.append(cycle)
            self.v.append(value)

    def at(self, cycle: int) -> int:
        c = self.c
        if cycle >= c[-1]:  # the common case: at or after the last change
            return self.v[-1]
        return self.v[bisect.bisect_right(c, cycle) - 1]

    def next_change(self, cycle: int) -> int | None:
        i = bisect.bisect_right(self.c, cycle)
        return self.c[i] if i < len(self.c) else None


class DatapathModel(QuietMixin, ControlMixin):
    """Golden model of the motion datapath (FIFO, interpolators, ramps, step generators)."""

    def __init__(self, axes: int = 4, tick_log2: int = 10, fifo_depth: int = 256,
                 area_first: bool = False) -> None:
        if area_first:
            check_sequential_ramp_tick(axes, tick_log2, SEQ_RAMP_LATENCY)
        self.axes, self.k, self.depth = axes, tick_log2, fifo_depth
        # the ramp sequence: axis i enters in cycle tick + stride * i, lands latency later
        # (the area-first build's sequential ramp: both SEQ_RAMP_LATENCY)
        self.ramp_stride, self.ramp_latency = ((SEQ_RAMP_LATENCY, SEQ_RAMP_LATENCY)
                                               if area_first else (1, RAMP_LATENCY))
        # the area-first step generators compare the accumulator's own register (cmd(c)), the
        # timing-first ones a copy of it (cmd(c - 1))
        self.cmd_delay = 0 if area_first else 1
        # and a block sets their target to the command (the rebased one: pos), not to pos
        self.block_to_cmd = area_first
        # the area-first build reads a ramp entry's jog target in the cycle before it
        self.target_read_ahead = area_first
        # and a jog start's JOG_VEL from block RAM: its jog strobes act two cycles late, with
        # jog_vel of the strobe's cycle and vmax of the one after (hdl.datapath._jog_reads),
        # unless a kill, abort or stop falls in the strobe's cycle or the one after
        self.jog_delay = 2 if area_first else 0
        self._stop_strobes: set[int] = set()  # (area-first) cycles with a stop strobe
        self.T = 1 << tick_log2
        self.W = record_words(axes)
        self.now = 0  # every cycle < now is processed
        self.inputs: dict[int, dict] = defaultdict(dict)
        self._input_heap: list[int] = []  # cycles with inputs, for the next-event search
        self.params = {(p, a): _Timeline() for p in PARAMS for a in range(axes)}
        self.levels = {("kill", None): _Timeline(), ("stop_request", None): _Timeline()}
        for a in range(axes):
            self.levels[("inhibit_pos", a)] = _Timeline()
            self.levels[("inhibit_neg", a)] = _Timeline()
        self._kill = self.levels[("kill", None)]
        # some step timing value is 0 at some cycle (bad_value in every cycle it lasts; the
        # ports start at 0); while none is, the per-cycle checks for it are skipped
        self.zero_timing_seen = True
        self.blocks: list[tuple[int, int]] = []  # abort cycles as [c, c+1)
        # per axis, every cycle where kill, an abort block or one of its inhibits changes
        self._level_changes: list[list[int]] = [[] for _ in range(axes)]
        self.tracks = [CmdTrack(tick_log2) for _ in range(axes)]
        self.sgs = [self._make_sg(a) for a in range(axes)]
        # control registers
        self.state = State.IDLE
        self._bad_j: int | None = None
        self._seq, self._seq_zero = 0, False
        self._seq_at = 0  # the cycle axis _seq enters (with _seq != 0)
        # ramp results in flight: (landing cycle, axis, stop mode, vel, a, brake)
        self._ramp_pending: list[tuple[int, int, bool, int, int, int]] = []
        self._cursor = 0
        self.target = [0] * axes
        self._target_before: list[tuple[int, int] | None] = [None] * axes  # (cycle, old)
        self.ra = [0] * axes
        self.rb = [0] * axes
        self.remaining = 0
        self.last = False
        self.rec: SegmentRecord | None = None
        self.rec_T = 0  # tick cycle the current record loaded at
        self.records_done = 0
        self.flag_sets: list[list[int]] = [[] for _ in FLAGS]
        self.flag_clears: list[list[int]] = [[] for _ in FLAGS]
        self.fifo = FifoModel(axes, fifo_depth)

    # ---- inputs -------------------------------------------------------------------------
    def _check(self, cycle: int) -> None:
        if not isinstance(cycle, int) or cycle < self.now:
            raise ValueError(
                f"Input cycle must be an integer >= {self.now} (processed), not {cycle!r}"
            )

    def set_param(self, cycle: int, name: str, value: int, axis: int) -> None:
        """A per-axis configuration input (raw port value) from ``cycle`` on."""
        self._check(cycle)
        if name not in PARAMS:
            raise ValueError(f"Parameter must be one of {PARAMS}, not {name!r}")
        self.params[(name, axis)].set(cycle, int(value))
        if name in TIMING:
            self.zero_timing_seen = any(0 in self.params[(t, a)].v
                                        for t in TIMING for a in range(self.axes))
        self._inputs(cycle)["params"] = True

    def set_level(self, cycle: int, name: str, value: int, axis: int | None = None) -> None:
        """A level input (kill, stop_request, inhibit_pos/neg per axis) from ``cycle`` on."""
        self._check(cycle)
        key = (name, axis if name.startswith("inhibit") else None)
        if key not in self.levels:
            raise ValueError(f"Level must be one of {LEVELS} (inhibits with an axis), not {name!r}")
        self.levels[key].set(cycle, int(bool(value)))
        for a in range(self.axes) if key[1] is None else (key[1],):
            self._note_level_change(a, cycle)
        self._inputs(cycle)["levels"] = True

    def push_word(self, cycle: int, word: int) -> None:
        """``word_stb`` with ``word_data = word`` in ``cycle``."""
        self._check(cycle)
        self._inputs(cycle)["word"] = int(word) & 0xFFFF_FFFF

    def strobe(self, cycle: int, name: str, mask: int = 1) -> None:
        """A one-cycle strobe; ``mask`` selects axes (jog_*) or flags (clear_flags)."""
        self._check(cycle)
        if name not in STROBES:
            raise ValueError(f"Strobe must be one of {STROBES}, not {name!r}")
        if name == "stop" and self.jog_delay:
            self._stop_strobes.add(cycle)
        if name in ("jog_start", "jog_stop") and self.jog_delay:
            d = self._inputs(cycle + self.jog_delay)
            d[name] = d.get(name, 0) | mask
            return
        d = self._inputs(cycle)
        d[name] = d.get(name, 0) | mask

    def _inputs(self, cycle: int) -> dict:
        if cycle not in self.inputs:
            heapq.heappush(self._input_heap, cycle)
        return self.inputs[cycle]

    # ---- per-axis helpers ---------------------------------------------------------------
    def _block(self, c: int) -> bool:
        if self._kill.at(c):
            return True
        blocks = self.blocks
        if not blocks or c >= blocks[-1][1]:
            return False
        i = bisect.bisect_right(blocks, (c, c + 1)) - 1
        return i >= 0 and blocks[i][0] <= c < blocks[i][1]

    def _note_level_change(self, a: int, cycle: int) -> None:
        # the change and the cycle after it: the step generator's block lasts one cycle longer
        lst = self._level_changes[a]
        for c in (cycle, cycle + 1):
            i = bisect.bisect_left(lst, c)
            if i == len(lst) or lst[i] != c:
                lst.insert(i, c)

    def _make_sg(self, a: int) -> StepGenModel:
        # the step generator model calls these at every event: bind the lookups once
        tls = {name: self.params[(name, a)] for name in PARAMS}
        sides = {"pos": self.levels[("inhibit_pos", a)], "neg": self.levels[("inhibit_neg", a)]}

        def timing(name: str, c: int) -> int:
            return tls[name].at(c)

        def inhibit(side: str, c: int) -> int:
            return sides[side].at(c)

        changes = self._level_changes[a]

        def next_level_change(c: int) -> int | None:
            if not changes or c >= changes[-1]:
                return None
            return changes[bisect.bisect_right(changes, c)]

        # The gateware's step generators take the command through one register (not on the
        # area-first build) and stay blocked one cycle longer than a kill / abort
        # (hdl.datapath): cmd(c - 1) (area-first: cmd(c)), and block(c) or block(c - 1).
        def block(c: int) -> bool:
            return self._block(c) or self._block(c - 1)

        track = DelayedCmd(self.tracks[a]) if self.cmd_delay else self.tracks[a]
        return StepGenModel(track, timing, block, inhibit, next_level_change,
                            block_to_cmd=self.block_to_cmd)

    def _p(self, name: str, a: int, c: int) -> int:
        return self.params[(name, a)].at(c)

    def _set_flag(self, f: int, c: int) -> None:
        self.flag_sets[f].append(c)

    # ---- the run loop -------------------------------------------------------------------
    def run_until(self, cycle: int) -> None:
        """Process every cycle < ``cycle``."""
        while True:
            x = self._next_control(cycle)
            if x >= cycle:
                break
            self._cycle(x)
            self.now = x + 1
        self.now = max(self.now, cycle)
        for a in range(self.axes):
            self.tracks[a].generate(cycle)
            self.sgs[a].advance(cycle)

    # ---- outputs --------------------------------------------------------------------------
    def step_edges(self, axis: int) -> list[int]:
        """Cycles in which ``step[axis]`` is first high (rising edges), processed so far."""
        return list(self.sgs[axis].rises)

    def dir_edges(self, axis: int) -> list[tuple[int, int]]:
        """(first cycle with the new level, level) of every ``dir[axis]`` change."""
        return list(self.sgs[axis].dir_changes)

    def position(self, axis: int) -> int:
        """Emitted position [steps] at the processed horizon."""
        return self.sgs[axis].pos

    def commanded(self, axis: int) -> int:
        return self.tracks[axis].cmd_at(self.now - 1)

    def velocity(self, axis: int) -> int:
        """Current increment (``vel`` output, VEL_ACC scale) at the horizon."""
        return self.tracks[axis].vel_at(self.now)

    def fifo_level(self) -> int:
        return self.fifo.level()

    def flags(self) -> int:
        """Sticky flags as the ``flags`` output shows them in cycle ``now``."""
        out = 0
        sets = [list(s) for s in self.flag_sets]
        for a in range(self.axes):
            sets[2] += [b - 1 for (_, b) in self.sgs[a].waits]
        # a zero step-timing value sets bad_value in every cycle it is 0
        for (name, _a), tl in self.params.items():
            if name in ("step_len", "step_space", "dir_setup", "dir_hold"):
                for i, (c, v) in enumerate(zip(tl.c, tl.v, strict=True)):
                    end = tl.c[i + 1] if i + 1 < len(tl.c) else self.now
                    if v == 0 and c < self.now:
                        sets[3].append(min(end, self.now) - 1)
        for f in range(4):
            last_set = max((c for c in sets[f] if c < self.now), default=None)
            last_clr = max((c for c in self.flag_clears[f] if c < self.now), default=None)
            if last_set is not None and (last_clr is None or last_set >= last_clr):
                out |= 1 << f
        return out

    def push_records(self, cycle: int, words: Sequence[int], gap: int = 1) -> int:
        """Push words one per ``gap`` cycles from ``cycle``; returns the next free cycle."""
        for w in words:
            self.push_word(cycle, w)
            cycle += gap
        return cycle
