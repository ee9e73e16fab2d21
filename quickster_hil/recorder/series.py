"""Batched logging: rows are buffered per entity and sent with `rr.send_columns`.

A scalar group holds the rows of one message type's scalars (e.g. the 29 joint angles of
ROBOT_STATE), one row per message; adding a row is two list appends. Each `Series` of the group
is one entity fed by some of the row's columns: one column is one line, several columns are one
named line each on the same entity (joints per limb, covariance diagonal...), which shares the
row id and timestamp between them. `flush` makes one `send_columns` call per entity: never one
log call per scalar per tick.
The 3D drawing (<= 60 Hz) and the events are batched the same way with `ArchetypeRows`: one
row per pose or event, with any number of instances (boxes, points, arrows) per row.

Every temporal row of a recording goes through these buffers, so its chunks are cut only at
`flush` calls, which the converter makes at points fixed by the message stream: converting the
same messages twice (live, then from the log) gives the same chunks, and `rerun rrd compare`
can check a rebuild against the live recording.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import rerun as rr

from quickster_hil.recorder.paths import TIMELINE


def time_column(utimes: Sequence[int]) -> rr.TimeColumn:
    """The `sim_time` column for message utimes [us] (exact: no float rounding)."""
    return rr.TimeColumn(TIMELINE, duration=np.asarray(utimes, dtype=np.int64).astype("timedelta64[us]"))


@dataclass(frozen=True)
class Series:
    """One scalar entity fed by `columns` of its group's rows, one named line per column."""

    path: str
    columns: tuple[int, ...]
    names: tuple[str, ...]
    colors: tuple | None = None  # one RGB per line


def one_per_path(paths: Sequence[str], colors: Sequence | None = None) -> list[Series]:
    """Column j of the rows is the single line of entity paths[j] (named after its last part)."""
    return [Series(p, (j,), (p.rsplit("/", 1)[-1],), None if colors is None else (colors[j],))
            for j, p in enumerate(paths)]


class SeriesGroup:
    """Buffered rows of a fixed width, fanned out to its series' entities at flush."""

    def __init__(self, series: Sequence[Series]):
        self.series = tuple(series)
        self.width = 1 + max(max(s.columns) for s in self.series)
        self.utimes: list[int] = []
        self.rows: list[Sequence[float]] = []

    def add(self, utime: int, values: Sequence[float]) -> None:
        self.utimes.append(utime)
        self.rows.append(values)

    def __len__(self) -> int:
        return len(self.utimes)

    def flush(self, rec: rr.RecordingStream) -> None:
        if not self.utimes:
            return
        times, n = time_column(self.utimes), len(self.utimes)
        values = np.asarray(self.rows, dtype=np.float64).reshape(n, self.width)
        for s in self.series:
            if len(s.columns) == 1:
                columns = rr.Scalars.columns(scalars=values[:, s.columns[0]])
            else:
                columns = rr.Scalars.columns(scalars=values[:, s.columns].ravel()).partition([len(s.columns)] * n)
            rr.send_columns(s.path, indexes=[times], columns=columns, recording=rec)
        self.utimes, self.rows = [], []


class ArchetypeRows:
    """Buffered rows of one entity's archetype fields; a row's fields all have n instances.

    Numeric fields are arrays (n, ...); text fields (labels, TextLog text...) lists of n str.
    """

    def __init__(self, path: str, archetype: type):
        self.path, self.archetype = path, archetype
        self.utimes: list[int] = []
        self.lengths: list[int] = []
        self.fields: dict[str, list] = {}

    def add(self, utime: int, **fields) -> None:
        if self.utimes and set(fields) != set(self.fields):
            raise ValueError(f"{self.path}: rows must all give the fields {sorted(self.fields)}")
        self.utimes.append(utime)
        self.lengths.append(len(next(iter(fields.values()))))
        for k, v in fields.items():
            self.fields.setdefault(k, []).append(v)

    def flush(self, rec: rr.RecordingStream) -> None:
        if not self.utimes:
            return
        columns = self.archetype.columns(**{k: _concatenate(v) for k, v in self.fields.items()})
        rr.send_columns(self.path, indexes=[time_column(self.utimes)], columns=columns.partition(self.lengths),
                        recording=rec)
        self.utimes, self.lengths, self.fields = [], [], {}


def _concatenate(rows: list):
    if isinstance(rows[0], np.ndarray):
        return np.concatenate(rows)
    return [item for row in rows for item in row]


class SeriesBuffers:
    """All buffered entities of a recording, created on first use and flushed together."""

    def __init__(self, rec: rr.RecordingStream):
        self.rec = rec
        self.groups: dict[object, SeriesGroup] = {}
        self.archetypes: dict[str, ArchetypeRows] = {}

    def rows(self, path: str, archetype: type) -> ArchetypeRows:
        found = self.archetypes.get(path)
        if found is None:
            found = self.archetypes[path] = ArchetypeRows(path, archetype)
        return found

    def group(self, key: object, make_series: Callable[[], Sequence[Series]]) -> SeriesGroup:
        """The group for `key`; on first use its entities get a static style (names, colours)."""
        found = self.groups.get(key)
        if found is None:
            found = self.groups[key] = SeriesGroup(make_series())
            for s in found.series:
                self.rec.log(s.path, rr.SeriesLines(names=list(s.names), colors=s.colors), static=True)
        return found

    def add(self, key: object, paths: Sequence[str], utime: int, values: Sequence[float],
            colors: Sequence | None = None) -> None:
        """One scalar entity per path (column j -> paths[j])."""
        self.group(key, lambda: one_per_path(paths, colors)).add(utime, values)

    def add_named(self, key: object, path: str, names: Sequence[str], utime: int, values: Sequence[float]) -> None:
        """One entity with one named line per value (e.g. a covariance diagonal)."""
        self.group(key, lambda: [Series(path, tuple(range(len(names))), tuple(names))]).add(utime, values)

    def flush(self) -> None:
        for group in self.groups.values():
            group.flush(self.rec)
        for rows in self.archetypes.values():
            rows.flush(self.rec)
