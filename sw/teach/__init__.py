"""Teach and playback storage on the ARM side: durable programs of taught points, with revisions.

:mod:`sw.teach.store` keeps programs in SQLite (every revision kept, a checksum per row checked
on every read); :mod:`sw.teach.session` jogs the axes through a small Protocol and records the
current position as the next point.
"""

from __future__ import annotations

from sw.teach.session import JogAxes, TeachSession
from sw.teach.store import (
    EXPORT_SCHEMA_VERSION,
    POINT_KINDS,
    Program,
    ProgramInfo,
    RevisionInfo,
    StoredPoint,
    TeachError,
    TeachPoint,
    TeachStore,
    point_checksum,
)

__all__ = [
    "EXPORT_SCHEMA_VERSION",
    "POINT_KINDS",
    "JogAxes",
    "Program",
    "ProgramInfo",
    "RevisionInfo",
    "StoredPoint",
    "TeachError",
    "TeachPoint",
    "TeachSession",
    "TeachStore",
    "point_checksum",
]
