"""Read a .rrd back with the Rerun SDK (rerun.chunk.RrdReader) and the `rerun` CLI, for tests."""

from __future__ import annotations

import os
import subprocess
from collections import Counter
from functools import lru_cache
from pathlib import Path

import numpy as np
import rerun as rr

from quickster_hil.recorder.paths import TIMELINE


def chunks(path: Path):
    return rr.chunk.RrdReader(str(path)).stream()


def temporal_rows(path: Path) -> Counter:
    """Rows per entity on the sim_time timeline (static rows, such as styles, excluded)."""
    return Counter(_temporal_rows(str(path), Path(path).stat().st_mtime_ns))


@lru_cache(maxsize=8)
def _temporal_rows(path: str, _mtime_ns: int) -> dict[str, int]:
    rows: Counter = Counter()
    for chunk in chunks(Path(path)):
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    return dict(rows)


def chunk_counts(path: Path) -> Counter:
    return Counter(chunk.entity_path for chunk in chunks(path) if not chunk.is_static)


def static_entities(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in chunks(path) if chunk.is_static}


def column(path: Path, entity: str, component: str) -> tuple[np.ndarray, list]:
    """(sim_time [s], values) of one component of one entity, sorted by time."""
    times, values = [], []
    for chunk in chunks(path):
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        times += [t.value * 1e-9 for t in batch.column(TIMELINE)]
        values += batch.column(component).to_pylist()
    order = np.argsort(times, kind="stable")
    return np.asarray(times)[order], [values[i] for i in order]


def scalars(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], value) of a single-line scalar entity."""
    t, values = column(path, entity, "Scalars:scalars")
    return t, np.asarray([v[0] for v in values], dtype=float)


def scalar_rows(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], values (rows, lines)) of a scalar entity with several named lines."""
    t, values = column(path, entity, "Scalars:scalars")
    return t, np.asarray(values, dtype=float)


def static_values(path: Path, entity: str, component: str) -> list:
    return [value for chunk in chunks(path) if chunk.entity_path == entity and chunk.is_static
            and component in (batch := chunk.to_record_batch()).schema.names
            for value in batch.column(component).to_pylist()]


def texts(path: Path, entity: str) -> list[tuple[float, str]]:
    t, values = column(path, entity, "TextLog:text")
    return [(ti, v[0]) for ti, v in zip(t, values)]


def blueprint_views(path: Path) -> list[tuple[str, str, str]]:
    """(class, display name, origin) of every view of the recording's default blueprint."""
    reader = rr.chunk.RrdReader(str(path))
    views = []
    for blueprint in reader.blueprints():
        for chunk in reader.stream(store=blueprint):
            batch = chunk.to_record_batch()
            if "ViewBlueprint:class_identifier" in batch.schema.names:
                get = lambda name: batch.column(f"ViewBlueprint:{name}").to_pylist()[0][0]  # noqa: E731
                views.append((get("class_identifier"), get("display_name"), get("space_origin")))
    return views


def rerun_cli(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RERUN_TELEMETRY_ENABLED": "false"}
    return subprocess.run(["rerun", *args], capture_output=True, text=True, env=env, timeout=300)
