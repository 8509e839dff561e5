"""Every GA planner reports the evaluations it spends to its progress sink, and closes it."""

from __future__ import annotations

import pytest

from sw.plan.ga import plan_ga
from sw.plan.ga_plus import plan_ga_plus
from sw.plan.paper_ga import plan_paper_ga
from tests.ga_cases import random_problem


class _Recorder:
    """A progress sink that remembers what it was told."""

    def __init__(self) -> None:
        self.updates: list[tuple[int, int]] = []
        self.closed = False

    def update(self, done: int, total: int) -> None:
        self.updates.append((done, total))

    def close(self) -> None:
        self.closed = True


@pytest.mark.parametrize("planner", [plan_ga, plan_paper_ga, plan_ga_plus],
                         ids=["ga", "paper-ga", "ga+"])
def test_progress_reports_evaluations_spent(planner) -> None:
    rec = _Recorder()
    out = planner(random_problem(2), seed=0, budget=600, progress=rec)
    done = [d for d, _ in rec.updates]
    assert rec.updates and all(t == 600 for _, t in rec.updates), rec.updates[:5]
    assert done == sorted(done) and done[-1] == out.evaluations, (done[-3:], out.evaluations)
    assert rec.closed
