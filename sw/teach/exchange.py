"""JSON exchange of teach programs: the export document, its schema version, its validation.

:func:`export_document` writes programs with their whole history as one JSON document
(``format`` ``"packmotion-teach"``, ``schema_version`` :data:`EXPORT_SCHEMA_VERSION`);
:func:`parse_document` checks such a document completely before anything is written and names
the first bad field. :meth:`sw.teach.store.TeachStore.export_json` and
:meth:`~sw.teach.store.TeachStore.import_json` are the entry points; this module holds the
format.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from sw.teach.validate import (
    TeachError,
    TeachPoint,
    check_axes,
    check_name,
    check_note,
    check_point_for_axes,
)

if TYPE_CHECKING:
    from sw.teach.store import TeachStore

__all__ = [
    "EXPORT_SCHEMA_VERSION",
    "ImportProgram",
    "ImportRevision",
    "export_document",
    "parse_document",
]

EXPORT_SCHEMA_VERSION = 1
"""Version of the JSON export document (field ``schema_version``)."""


@dataclass(frozen=True)
class ImportRevision:
    """One validated revision of an import document; ``created_s`` [s since the Unix epoch]."""

    revision: int
    created_s: float
    note: str
    points: tuple[TeachPoint, ...]


@dataclass(frozen=True)
class ImportProgram:
    """One validated program of an import document, revisions in order 1, 2, ..."""

    name: str
    axis_names: tuple[str, ...]
    steps_per_unit: tuple[float, ...]
    created_s: float
    revisions: tuple[ImportRevision, ...]


def export_document(store: TeachStore, names: Sequence[str] | None) -> str:
    """JSON document of the named programs of ``store`` (all when ``None``), whole history."""
    chosen = [p.name for p in store.programs()] if names is None else list(names)
    programs = []
    for name in chosen:
        history = store.revisions(name)
        first = store.load(name, history[0].revision)
        revisions = []
        for info in history:
            prog = store.load(name, info.revision)
            revisions.append({
                "revision": prog.revision, "created_s": prog.revised_s, "note": prog.note,
                "points": [{"kind": p.kind, "label": p.label, "steps": list(p.steps),
                            "units": list(p.units)} for p in prog.points]})
        programs.append({
            "name": name, "created_s": first.created_s,
            "axes": [{"name": a, "steps_per_unit": k}
                     for a, k in zip(first.axis_names, first.steps_per_unit, strict=True)],
            "revisions": revisions})
    doc = {"format": _FORMAT, "schema_version": EXPORT_SCHEMA_VERSION, "programs": programs}
    return json.dumps(doc, indent=1, allow_nan=False)


_FORMAT = "packmotion-teach"


def _fields(obj: object, where: str, keys: set[str]) -> dict:
    if not isinstance(obj, dict) or set(obj) != keys:
        got = sorted(obj) if isinstance(obj, dict) else type(obj).__name__
        raise TeachError(f"{where} must be an object with exactly the fields {sorted(keys)}, "
                         f"not {got!r}")
    return obj


def _time(value: object, where: str) -> float:
    if type(value) not in (int, float) or not math.isfinite(value) or value < 0:
        raise TeachError(f"{where} must be a finite non-negative time [s], not {value!r}")
    return float(value)


def parse_document(text: str) -> list[ImportProgram]:
    """Validate an export document completely; raise TeachError at the first problem."""
    if not isinstance(text, str):
        raise TeachError(f"Import document must be a JSON string, not {type(text).__name__}")
    try:
        # parse_constant rejects NaN / Infinity, which Python's json accepts by default.
        doc = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise TeachError(f"Import document is not valid JSON: {exc}") from None
    doc = _fields(doc, "Import document", {"format", "schema_version", "programs"})
    if doc["format"] != _FORMAT:
        raise TeachError(f"format must be {_FORMAT!r}, not {doc['format']!r}")
    if type(doc["schema_version"]) is not int or doc["schema_version"] != EXPORT_SCHEMA_VERSION:
        raise TeachError(f"schema_version must be {EXPORT_SCHEMA_VERSION}, "
                         f"not {doc['schema_version']!r}")
    if not isinstance(doc["programs"], list):
        raise TeachError(f"programs must be a list, not {doc['programs']!r}")
    out: list[ImportProgram] = []
    for i, prog in enumerate(doc["programs"]):
        where = f"programs[{i}]"
        prog = _fields(prog, where, {"name", "created_s", "axes", "revisions"})
        try:
            name = check_name(prog["name"])
        except TeachError as exc:
            raise TeachError(f"{where}.name: {exc}") from None
        if any(p.name == name for p in out):
            raise TeachError(f"{where}.name {name!r} appears twice in the document")
        if not isinstance(prog["axes"], list):
            raise TeachError(f"{where}.axes must be a list, not {prog['axes']!r}")
        axes = [_fields(a, f"{where}.axes[{k}]", {"name", "steps_per_unit"})
                for k, a in enumerate(prog["axes"])]
        try:
            names, spu = check_axes([a["name"] for a in axes], [a["steps_per_unit"] for a in axes])
        except TeachError as exc:
            raise TeachError(f"{where}.axes: {exc}") from None
        revs = prog["revisions"]
        if not isinstance(revs, list) or not revs:
            raise TeachError(f"{where}.revisions must be a non-empty list, not {revs!r}")
        parsed = []
        for r, rev in enumerate(revs):
            rw = f"{where}.revisions[{r}]"
            rev = _fields(rev, rw, {"revision", "created_s", "note", "points"})
            if type(rev["revision"]) is not int or rev["revision"] != r + 1:
                raise TeachError(f"{rw}.revision must be {r + 1} (revisions are numbered "
                                 f"1, 2, ... in order), not {rev['revision']!r}")
            try:
                check_note(rev["note"])
            except TeachError as exc:
                raise TeachError(f"{rw}.note: {exc}") from None
            if not isinstance(rev["points"], list):
                raise TeachError(f"{rw}.points must be a list, not {rev['points']!r}")
            pts = []
            for k, pt in enumerate(rev["points"]):
                pw = f"{rw}.points[{k}]"
                pt = _fields(pt, pw, {"kind", "label", "steps", "units"})
                try:
                    point = TeachPoint(pt["steps"], pt["units"], pt["kind"], pt["label"])
                except TeachError as exc:
                    raise TeachError(f"{pw}: {exc}") from None
                pts.append(check_point_for_axes(point, spu, pw))
            parsed.append(ImportRevision(r + 1, _time(rev["created_s"], f"{rw}.created_s"),
                                          rev["note"], tuple(pts)))
        out.append(ImportProgram(name, names, spu, _time(prog["created_s"], f"{where}.created_s"),
                                  tuple(parsed)))
    return out


def _reject_constant(name: str) -> None:
    raise TeachError(f"Import document holds {name}; only finite numbers are allowed")
