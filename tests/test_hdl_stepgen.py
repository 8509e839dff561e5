"""Step generator (``hdl.stepgen``) in the Amaranth simulator, cycle by cycle.

Two independent references: a per-cycle Python transcription of the ``hdl.stepgen`` module
docstring (``ReferenceStepGen``, every register and output every cycle) and the golden model
``sim.model.stepgen.StepGenModel`` driven one cycle at a time (its rise, fall, ``dir`` and
``timing_wait`` edges and the final position). Inputs are random seeded sequences with the
command jumping (small moves, large jumps, 32-bit wrap-around), inhibits and ``block`` toggling
and step timings (0 included) that stay put, drift, or change every cycle.

Cycle convention: the testbench drives the inputs of cycle ``c``, reads the outputs of cycle
``c`` (``step``, ``dir``, ``pos`` registered, ``timing_wait`` combinational), then ticks. The
timing-first generator takes the command one cycle ahead (``cmd_next``, registered inside): in
cycle ``c`` the testbench drives ``cmd[c + 1]``; the area-first one takes it in its own cycle
(``cmd``): the testbench drives ``cmd[c]``. Every sequence starts with the reset command, 0.
The area-first one's block sets the target to the command (``slip <- cmd - pos``), the
timing-first one's clears ``slip``: both references take the rule as ``block_to_cmd``.
"""

from __future__ import annotations

import random
import shutil
import subprocess
from dataclasses import dataclass

import pytest
from amaranth.back import verilog
from amaranth.sim import Simulator

from hdl.stepgen import StepGen
from hdl.stepgen_area import AreaStepGen
from sim.model.stepgen import StepGenModel
from sim.runner import for_simulation

# both implementations of the same cycle rules: the timing-first one (ECP5 100 MHz) and the
# area-first one (iCE40 HX8K); every test runs on each
IMPLS = pytest.mark.parametrize("impl", [StepGen, AreaStepGen], ids=["timing", "area"])

TIMINGS = ("step_len", "step_space", "dir_setup", "dir_hold")
LEVELS = ("inhibit_pos", "inhibit_neg", "block")


def wrap32(v: int) -> int:
    return ((v + (1 << 31)) % (1 << 32)) - (1 << 31)


@dataclass
class Inputs:
    """Per-cycle input values (one list entry per cycle)."""

    cmd: list[int]
    timing: dict[str, list[int]]
    level: dict[str, list[int]]

    def __len__(self) -> int:
        return len(self.cmd)

    def from_reset(self) -> Inputs:
        """The same sequence after one cycle at the reset command 0 (the generator's registered
        command starts there), with cycle 0's timings and levels."""
        return Inputs([0, *self.cmd], {k: v[:1] + v for k, v in self.timing.items()},
                      {k: v[:1] + v for k, v in self.level.items()})


class ReferenceStepGen:
    """The module docstring's per-cycle rules, written out in plain Python (with
    ``block_to_cmd``: a block sets ``slip`` as a drop does, :mod:`hdl.stepgen_area`)."""

    def __init__(self, block_to_cmd: bool = False) -> None:
        self.block_to_cmd = block_to_cmd
        self.step = self.dir = self.pos = self.slip = 0
        self.t_high = self.t_space = self.t_hold = self.t_setup = 0
        self.drops = 0  # cycles that dropped a step toward an inhibited side (coverage)

    def cycle(self, cmd: int, t: dict[str, int], lv: dict[str, int]) -> tuple[int, ...]:
        """Outputs of this cycle (step, dir, pos, timing_wait); then advance to the next."""
        diff = wrap32(cmd - self.slip - self.pos)
        fwd = int(diff > 0)
        drop = diff != 0 and bool(lv["inhibit_pos"] if fwd else lv["inhibit_neg"])
        pending = diff != 0 and not drop
        block = bool(lv["block"])
        dir_ok = fwd == self.dir
        wait = pending and not block and bool(
            self.step or (dir_ok and self.t_space) or (not dir_ok and self.t_hold))
        out = (self.step, self.dir, self.pos, int(wait))

        def ge1(name: str) -> int:
            return max(t[name], 1)

        if block:
            self.slip = wrap32(cmd - self.pos) if self.block_to_cmd else 0
        elif drop:
            self.slip = wrap32(cmd - self.pos)
            self.drops += 1
        if self.step:
            if self.t_high <= 1:
                self.step = 0
                self.t_space = ge1("step_space") - 1
                self.t_hold = ge1("dir_hold") - 1
            else:
                self.t_high -= 1
        else:
            t_space, t_hold, t_setup = self.t_space, self.t_hold, self.t_setup
            self.t_space, self.t_hold, self.t_setup = (
                max(t_space - 1, 0), max(t_hold - 1, 0), max(t_setup - 1, 0))
            if pending and not block:
                if not dir_ok:
                    if t_hold == 0:
                        self.dir = fwd
                        self.t_setup = ge1("dir_setup") - 1
                elif t_space == 0 and t_setup == 0:
                    self.step = 1
                    self.t_high = ge1("step_len")
                    self.pos = wrap32(self.pos + (1 if self.dir else -1))
        return out


def run_reference(inp: Inputs, ref: ReferenceStepGen) -> list[tuple[int, ...]]:
    return [
        ref.cycle(inp.cmd[c], {k: v[c] for k, v in inp.timing.items()},
                  {k: v[c] for k, v in inp.level.items()})
        for c in range(len(inp))
    ]


def cmd_ahead(impl: type) -> int:
    """How many cycles ahead ``impl`` takes the command: 1 (``cmd_next``) or 0 (``cmd``)."""
    return {StepGen: 1, AreaStepGen: 0}[impl]


def block_to_cmd(impl: type) -> bool:
    """Whether ``impl``'s block sets the target to the command (else to ``pos``)."""
    return {StepGen: False, AreaStepGen: True}[impl]


def run_rtl(inp: Inputs, impl: type = StepGen) -> tuple[list[tuple[int, ...]], int]:
    """Per-cycle (step, dir, pos, timing_wait), and ``pos`` after the last cycle."""
    dut = impl()
    seen: list[tuple[int, ...]] = []
    final: list[int] = []
    n = len(inp)
    assert inp.cmd[0] == 0, "the registered command is 0 out of reset: use Inputs.from_reset"

    ahead = cmd_ahead(impl)

    async def bench(ctx):
        for c in range(n):
            ctx.set(dut.cmd_next if ahead else dut.cmd, inp.cmd[min(c + ahead, n - 1)])
            for name in TIMINGS:
                ctx.set(getattr(dut, name), inp.timing[name][c])
            for name in LEVELS:
                ctx.set(getattr(dut, name), inp.level[name][c])
            seen.append((ctx.get(dut.step), ctx.get(dut.dir), ctx.get(dut.pos),
                         ctx.get(dut.timing_wait)))
            await ctx.tick()
        final.append(ctx.get(dut.pos))

    sim = Simulator(dut)
    sim.add_clock(1e-6)
    sim.add_testbench(bench)
    sim.run()
    return seen, final[0]


class _ListTrack:
    """The two ``CmdTrack`` queries ``StepGenModel`` makes, over a per-cycle command list."""

    def __init__(self, cmd: list[int]) -> None:
        self.cmd = cmd

    def cmd_at(self, c: int) -> int:
        return self.cmd[c]

    def next_change(self, c: int) -> int | None:
        return c + 1 if c + 1 < len(self.cmd) else None


def run_model(inp: Inputs, to_cmd: bool) -> StepGenModel:
    n = len(inp)
    model = StepGenModel(
        _ListTrack(inp.cmd),
        timing=lambda name, c: inp.timing[name][c],
        block=lambda c: bool(inp.level["block"][c]),
        inhibit=lambda side, c: bool(inp.level[f"inhibit_{side}"][c]),
        next_level_change=lambda c: c + 1 if c + 1 < n else None,
        block_to_cmd=to_cmd,
    )
    model.advance(n)
    return model


def random_inputs(seed: int, n: int) -> Inputs:
    """Commands that a generator with short timings can mostly follow, plus hostile episodes."""
    rng = random.Random(seed)
    cmd: list[int] = []
    c_val = rng.choice([0, 0, rng.randrange(-(1 << 31), 1 << 31)])
    timing = {k: [] for k in TIMINGS}
    t_val = {k: rng.choice([0, 1, 2, 3]) for k in TIMINGS}
    level = {k: [] for k in LEVELS}
    lv_val = dict.fromkeys(LEVELS, 0)
    t_mode = "hold"
    for _ in range(n):
        r = rng.random()
        if r < 0.01:  # far jump: wrap-around and sign of the 32-bit difference
            c_val = wrap32(c_val + rng.choice([1 << 31, (1 << 31) - 1, -(1 << 31) + 1,
                                               rng.randrange(-(1 << 32), 1 << 32)]))
        elif r < 0.05:
            c_val = wrap32(c_val + rng.randint(-40, 40))
        elif r < 0.35:
            c_val = wrap32(c_val + rng.choice([-1, 1, 1, 2, -2]))
        cmd.append(c_val)
        if rng.random() < 0.01:
            t_mode = rng.choice(["hold", "hold", "drift", "every"])
        for k in TIMINGS:
            if t_mode == "every" or (t_mode == "drift" and rng.random() < 0.05):
                t_val[k] = rng.choice([0, 0, 1, 1, 2, 3, 5, 9, rng.randrange(1 << 16)])
                if t_val[k] > 40 and rng.random() < 0.995:  # keep long waits rare
                    t_val[k] %= 7
            timing[k].append(t_val[k])
        for k in LEVELS:
            p = {"block": 0.01, "inhibit_pos": 0.02, "inhibit_neg": 0.02}[k]
            if rng.random() < p or (lv_val[k] and rng.random() < 0.1):
                lv_val[k] ^= 1
            level[k].append(lv_val[k])
    return Inputs(cmd, timing, level).from_reset()


def first_mismatch(a: list[tuple[int, ...]], b: list[tuple[int, ...]]) -> int | None:
    return next((c for c, (x, y) in enumerate(zip(a, b, strict=True)) if x != y), None)


def edges(trace: list[int]) -> tuple[list[int], list[int]]:
    """Cycles where a 0/1 trace goes high, and where it goes low (first low cycle)."""
    ups = [c for c in range(len(trace)) if trace[c] and (c == 0 or not trace[c - 1])]
    downs = [c for c in range(1, len(trace)) if not trace[c] and trace[c - 1]]
    return ups, downs


def intervals(trace: list[int]) -> list[tuple[int, int]]:
    ups, downs = edges(trace)
    downs = downs + [len(trace)] * (len(ups) - len(downs))
    return list(zip(ups, downs, strict=True))


def check_against_references(inp: Inputs, label: str, impl: type) -> None:
    rtl, rtl_pos = run_rtl(inp, impl)
    ref = run_reference(inp, ReferenceStepGen(block_to_cmd(impl)))
    bad = first_mismatch(rtl, ref)
    assert bad is None, (
        f"{label}: cycle {bad}: RTL (step, dir, pos, timing_wait) = {rtl[bad]}, docstring "
        f"reference {ref[bad]}; inputs cmd={inp.cmd[bad]} "
        f"timing={ {k: v[bad] for k, v in inp.timing.items()} } "
        f"levels={ {k: v[bad] for k, v in inp.level.items()} }; "
        f"previous RTL outputs {rtl[max(bad - 3, 0):bad]}"
    )
    model = run_model(inp, block_to_cmd(impl))
    n = len(inp)
    # the model also reports the edge the last cycle's tick makes (cycle n), which no trace shows
    model_rises = [c for c in model.rises if c < n]
    model_dirs = [(c, d) for c, d in model.dir_changes if c < n]
    step = [o[0] for o in rtl]
    rises, _ = edges(step)
    rises = [c for c in rises if c > 0]
    assert rises == model_rises, f"{label}: RTL rises {rises[:20]}..., model {model_rises[:20]}..."
    dirs = [o[1] for o in rtl]
    dir_changes = [(c, dirs[c]) for c in range(1, len(dirs)) if dirs[c] != dirs[c - 1]]
    assert dir_changes == model_dirs, (
        f"{label}: RTL dir changes {dir_changes[-5:]}, model {model_dirs[-5:]}")
    waits = intervals([o[3] for o in rtl])
    assert waits == model.waits, f"{label}: RTL timing_wait {waits[:10]}, model {model.waits[:10]}"
    assert rtl_pos == model.pos, f"{label}: RTL final pos {rtl_pos}, model {model.pos}"


@IMPLS
@pytest.mark.parametrize("seed", range(8))
def test_random_sequences_match_docstring_reference_and_model(seed, impl):
    inp = random_inputs(seed, 6000)
    state = ReferenceStepGen(block_to_cmd(impl))
    ref = run_reference(inp, state)
    # the sequences must exercise what they are meant to: steps both ways, waits, drops
    rises = sum(1 for c in range(1, len(ref)) if ref[c][0] and not ref[c - 1][0])
    dir_flips = sum(1 for c in range(1, len(ref)) if ref[c][1] != ref[c - 1][1])
    waits = sum(o[3] for o in ref)
    assert rises > 300 and dir_flips > 40 and waits > 100 and state.drops > 20, (
        f"seed {seed}: weak sequence: {rises} rises, {dir_flips} dir flips, {waits} wait "
        f"cycles, {state.drops} drops")
    check_against_references(inp, f"seed {seed}", impl)


@IMPLS
def test_inputs_changing_every_cycle(impl):
    """Every input random every cycle: the generator must still agree with both references."""
    rng = random.Random(99)
    n = 1500
    base = rng.randrange(-(1 << 31), 1 << 31)
    inp = Inputs(
        cmd=[wrap32(base + rng.randint(-3, 3)) for _ in range(n)],
        timing={k: [rng.choice([0, 1, 2, 3, 65535]) if rng.random() < 0.02 else
                    rng.randrange(4) for _ in range(n)] for k in TIMINGS},
        level={k: [int(rng.random() < 0.3) for _ in range(n)] for k in LEVELS},
    ).from_reset()
    check_against_references(inp, "all inputs random", impl)


@IMPLS
def test_full_range_timing_values(impl):
    """Large step timings (up to 65535, 0 acts as 1) with a command that keeps moving."""
    n = 700
    rng = random.Random(5)
    inp = Inputs(
        cmd=[c // 3 - (c // 200) * 90 for c in range(n)],
        timing={k: [rng.choice([0, 1, 150, 65535, 40])] * n for k in TIMINGS},
        level={k: [0] * n for k in LEVELS},
    )
    inp.timing["step_len"] = [0] * 300 + [37] * (n - 300)
    inp = inp.from_reset()
    check_against_references(inp, "large timings", impl)


_TB = """
module tb;
  reg clk = 0, rst = 0;
  reg [31:0] cmd_in;
  reg [15:0] step_len, step_space, dir_setup, dir_hold;
  reg inhibit_pos, inhibit_neg, block;
  wire step, dir, timing_wait;
  wire [31:0] pos;
  stepgen dut(.clk(clk), .rst(rst), .CMD_PORT(cmd_in), .step_len(step_len),
              .step_space(step_space), .dir_setup(dir_setup), .dir_hold(dir_hold),
              .inhibit_pos(inhibit_pos), .inhibit_neg(inhibit_neg), .block(block),
              .step(step), .dir(dir), .pos(pos),
              .timing_wait(timing_wait));
  reg [98:0] stim [0:N - 1];
  integer c, f;
  initial begin
    $readmemh("stim.hex", stim);
    f = $fopen("out.txt", "w");
    for (c = 0; c < N; c = c + 1) begin
      {block, inhibit_neg, inhibit_pos, dir_hold, dir_setup, step_space, step_len, cmd_in}
        = stim[c];
      #1 $fwrite(f, "%0d %0d %0d %0d\\n", step, dir, pos, timing_wait);
      #1 clk = 1;
      #1 clk = 0;
    end
    $fclose(f);
    $finish;
  end
endmodule
"""


@pytest.mark.skipif(shutil.which("iverilog") is None, reason="Icarus Verilog not installed")
@IMPLS
def test_generated_verilog_matches_reference(tmp_path, impl):
    """The Verilog the core is built from (Icarus), not only the Amaranth simulation: the two
    can disagree, e.g. on the extension of a signed operand in a wider sum."""
    inp = random_inputs(11, 6000)
    n = len(inp)
    # as every simulation build: sim.runner.for_simulation wakes Yosys' always @* blocks at 0
    text = verilog.convert(impl(), name="stepgen", emit_src=False)
    (tmp_path / "stepgen.v").write_text(for_simulation(text))
    ahead = cmd_ahead(impl)
    (tmp_path / "tb.v").write_text(_TB.replace("N - 1", str(n - 1)).replace("< N", f"< {n}")
                                   .replace("CMD_PORT", "cmd_next" if ahead else "cmd"))
    rows = []
    assert inp.cmd[0] == 0
    for c in range(n):
        word = inp.cmd[min(c + ahead, n - 1)] & 0xFFFFFFFF  # cmd_next / cmd
        for k, name in enumerate(TIMINGS):
            word |= inp.timing[name][c] << (32 + 16 * k)
        for k, name in enumerate(LEVELS):
            word |= inp.level[name][c] << (96 + k)
        rows.append(f"{word:025x}")
    (tmp_path / "stim.hex").write_text("\n".join(rows) + "\n")
    subprocess.run(["iverilog", "-g2012", "-o", "tb.vvp", "tb.v", "stepgen.v"], cwd=tmp_path,
                   check=True, capture_output=True)
    subprocess.run(["vvp", "-n", "tb.vvp"], cwd=tmp_path, check=True, capture_output=True)
    got = [tuple(int(x) for x in line.split()) for line in
           (tmp_path / "out.txt").read_text().splitlines()]
    got = [(s, d, wrap32(p), w) for s, d, p, w in got]
    ref = run_reference(inp, ReferenceStepGen(block_to_cmd(impl)))
    assert len(got) == n, f"Icarus wrote {len(got)} cycles, expected {n}"
    bad = first_mismatch(got, ref)
    assert bad is None, (
        f"cycle {bad}: Verilog (step, dir, pos, timing_wait) = {got[bad]}, reference {ref[bad]}; "
        f"cmd={inp.cmd[bad]}")
