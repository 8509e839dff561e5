"""kill -9 proof of the teach store: a writer subprocess is SIGKILLed at random (seeded) moments.

After every kill the harness reopens the file and checks: ``PRAGMA integrity_check`` is ok,
every acknowledged point is present in its revision with a matching checksum and the values the
writer derives from (program, index), and no partial point is visible (every revision of the
programs written in that run verifies: declared count, contiguous indices, each row complete).
The same harness run on a deliberately unsafe writer must report violations, which shows the
harness can fail.

The default run does 50 kills (seconds); ``--run-slow`` adds the 1,000-kill campaign.
"""

from __future__ import annotations

import importlib.util
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from sw.teach.store import TeachError, TeachStore

WRITER = Path(__file__).with_name("teach_writer.py")
_spec = importlib.util.spec_from_file_location("teach_writer", WRITER)
assert _spec is not None and _spec.loader is not None
writer = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(writer)

MAX_DELAY_S = 0.05
"""Kill moments are uniform in [0, MAX_DELAY_S] after the writer reports ready."""


@dataclass
class Campaign:
    """What a kill campaign saw: kills done, points acknowledged and the violations found."""

    kills: int = 0
    acked: int = 0
    lost: int = 0
    violations: list[str] = field(default_factory=list)
    kills_with_violation: int = 0

    def summary(self) -> str:
        head = "; ".join(self.violations[:3])
        return (f"{self.kills} kills, {self.acked} acknowledged points, {self.lost} lost, "
                f"{len(self.violations)} violations in {self.kills_with_violation} kills: {head}")


def _kill_once(db: Path, mode: str, delay_s: float) -> list[tuple[int, str, int, int]]:
    """Start the writer, SIGKILL it ``delay_s`` after ready; return its acknowledgements."""
    # stderr to a file and stdout read through the same buffered object that read "ready":
    # communicate() would read the raw pipe and drop what readline() had already buffered.
    with tempfile.TemporaryFile("w+") as errf, subprocess.Popen(
            [sys.executable, str(WRITER), str(db), mode], stdout=subprocess.PIPE, stderr=errf,
            text=True) as proc:
        assert proc.stdout is not None
        try:
            first = proc.stdout.readline()
            if first == "ready\n":
                time.sleep(delay_s)
                proc.send_signal(signal.SIGKILL)
            out = proc.stdout.read()
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
        errf.seek(0)
        err = errf.read()
    if first != "ready\n":
        raise AssertionError(f"writer did not start: {first!r}, stderr: {err[-2000:]}")
    if proc.returncode != -signal.SIGKILL:
        raise AssertionError(f"writer ended by itself (rc {proc.returncode}) before the kill; "
                             f"stderr: {err[-2000:]}")
    acks = []
    for line in out.splitlines(keepends=True):
        if not line.endswith("\n"):
            continue    # a line cut by the kill was never fully acknowledged
        tag, point_id, name, revision, index = line.split()
        assert tag == "ack", line
        acks.append((int(point_id), name, int(revision), int(index)))
    return acks


def _check(db: Path, acks: list[tuple[int, str, int, int]], full: bool) -> list[str]:
    """Every violation of the durability contract visible in ``db`` after a kill."""
    bad: list[str] = []
    store = TeachStore(db)
    try:
        ok = store.connection().execute("PRAGMA integrity_check").fetchall()
        if ok != [("ok",)]:
            bad.append(f"integrity_check: {ok[:3]}")
        touched = sorted({name for _, name, _, _ in acks})
        # The newest program too: a kill right after create_program / an unacknowledged
        # commit writes to it without any acknowledgement.
        newest = store.connection().execute(
            "SELECT name FROM program ORDER BY id DESC LIMIT 1").fetchone()
        if newest and newest[0] not in touched:
            touched.append(newest[0])
        names = [i.name for i in store.programs()] if full else touched
        for name in names:
            try:
                history = store.revisions(name)
            except TeachError as exc:
                bad.append(str(exc))
                continue
            for info in history:
                try:
                    prog = store.load(name, info.revision)
                except TeachError as exc:
                    bad.append(str(exc))
                    continue
                for p in prog.points:
                    if p.steps != writer.expected_steps(name, p.index):
                        want = writer.expected_steps(name, p.index)
                        bad.append(f"{name} revision {info.revision} point {p.index}: steps "
                                   f"{p.steps}, writer wrote {want}")
        for point_id, name, revision, index in acks:
            what = f"acknowledged point {point_id} ({name} r{revision} #{index})"
            try:
                prog = store.load(name, revision)
            except TeachError as exc:
                bad.append(f"{what} lost: its revision is unreadable: {exc}")
                continue
            if index >= len(prog.points) or prog.points[index].point_id != point_id:
                bad.append(f"{what} lost: its revision has {len(prog.points)} points")
                continue
            try:
                latest = store.load(name)
            except TeachError:
                continue    # the scan above has reported the broken current revision
            if index >= len(latest.points) or latest.points[index].steps != \
                    prog.points[index].steps:
                bad.append(f"{what} lost: missing from current revision {latest.revision}")
    finally:
        store.close()
    return bad


def run_campaign(db: Path, mode: str, kills: int, seed: int, full_every: int = 25) -> Campaign:
    """Kill the writer ``kills`` times at seeded random moments, checking after each kill.

    The whole file is scanned every ``full_every`` kills and after the last; in between only
    the programs the run wrote, so a long campaign stays roughly linear in its length.
    """
    rng = random.Random(seed)
    result = Campaign()
    seen: set[str] = set()
    for k in range(kills):
        acks = _kill_once(db, mode, rng.uniform(0.0, MAX_DELAY_S))
        result.kills += 1
        result.acked += len(acks)
        full = k % full_every == full_every - 1 or k == kills - 1
        new = [v for v in _check(db, acks, full)
               if v not in seen]
        result.lost += sum(1 for v in new if v.startswith("acknowledged point"))  # one each
        if new:
            result.kills_with_violation += 1
            seen.update(new)
            result.violations.extend(new)
    return result


def _report(label: str, c: Campaign) -> None:
    print(f"\n[kill9 {label}] {c.summary()}")


def test_safe_writer_survives_50_kills(tmp_path: Path) -> None:
    c = run_campaign(tmp_path / "teach.db", "safe", kills=50, seed=20261212)
    _report("safe", c)
    assert c.kills == 50
    # ~1,700 on an idle machine, ~140 with the CPUs saturated: at least a few per kill.
    assert c.acked >= 10, f"too few points acknowledged to mean anything: {c.summary()}"
    assert c.violations == [] and c.lost == 0, c.summary()
    with TeachStore(tmp_path / "teach.db") as store:
        assert store.verify() >= c.acked


def test_unsafe_control_writer_is_caught(tmp_path: Path) -> None:
    """Acknowledging before commit and splitting a point over two transactions must show."""
    c = run_campaign(tmp_path / "unsafe.db", "unsafe", kills=50, seed=20261212)
    _report("unsafe", c)
    assert c.kills == 50
    assert c.violations, f"the harness missed the unsafe writer's violations: {c.summary()}"
    assert c.lost > 0, f"no acknowledged point reported lost: {c.summary()}"


@pytest.mark.slow
def test_safe_writer_survives_1000_kills(tmp_path: Path) -> None:
    c = run_campaign(tmp_path / "teach.db", "safe", kills=1000, seed=7, full_every=100)
    _report("safe-1000", c)
    assert c.kills == 1000
    assert c.violations == [] and c.lost == 0, c.summary()
