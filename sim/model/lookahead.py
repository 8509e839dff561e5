"""Undo a look-ahead of the step generator models (:mod:`sim.model.stepgen`).

The full-core model advances the step generators to the end of a chunk before the datapath
processes it, to find the first cycle ``timing_wait`` rises (the interlocks may stop motion in
that very cycle). If one does, the chunk is cut there: these snapshots put the generators and
their command tracks back where they were, so the datapath can process the shorter chunk with
the new levels. They copy only what ``advance`` / ``generate`` change (lists are truncated,
their last element restored). No change to the block models themselves. Pure integers.
"""

from __future__ import annotations

from dataclasses import dataclass

from .stepgen import CmdTrack, StepGenModel

__all__ = ["StepGenSnap", "TrackSnap", "restore_stepgen", "restore_track", "snap_stepgen",
           "snap_track"]


@dataclass
class StepGenSnap:
    """What one step generator model's ``advance`` changes (to undo a look-ahead)."""

    regs: tuple[int, ...]
    n_rises: int
    n_dirs: int
    n_waits: int
    last_wait: tuple[int, int] | None


_SG_REGS = ("c", "step", "dir", "pos", "slip", "t_high", "t_space", "t_hold", "t_setup")


@dataclass
class TrackSnap:
    """What ``CmdTrack.generate`` changes beyond trimming pieces that end before it started."""

    gen: int
    last_v: int
    n_ev: int
    last_ev: tuple[int, int] | None


def snap_track(tr: CmdTrack) -> TrackSnap:
    return TrackSnap(tr.gen, tr.last_v, len(tr.ev_c),
                      (tr.ev_c[-1], tr.ev_v[-1]) if tr.ev_c else None)


def restore_track(tr: CmdTrack, s: TrackSnap) -> None:
    tr.gen, tr.last_v = s.gen, s.last_v
    del tr.ev_c[s.n_ev:]
    del tr.ev_v[s.n_ev:]
    if s.last_ev is not None:
        tr.ev_c[-1], tr.ev_v[-1] = s.last_ev


def snap_stepgen(sg: StepGenModel) -> StepGenSnap:
    return StepGenSnap(tuple(getattr(sg, r) for r in _SG_REGS), len(sg.rises), len(sg.dir_changes),
                   len(sg.waits), sg.waits[-1] if sg.waits else None)


def restore_stepgen(sg: StepGenModel, s: StepGenSnap) -> None:
    for r, v in zip(_SG_REGS, s.regs, strict=True):
        setattr(sg, r, v)
    del sg.rises[s.n_rises:]
    del sg.dir_changes[s.n_dirs:]
    del sg.waits[s.n_waits:]
    if s.last_wait is not None:
        sg.waits[-1] = s.last_wait

