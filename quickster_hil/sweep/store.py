"""A sweep's folder: DIR/points/<folder>/point.json per point (written by the driver once the
point is over, atomically) next to the run's own files, and DIR/results.csv.

point.json: key, values {axis: value}, argv, status ("ok": the run completed or fell; "failed":
it errored, timed out or its worker died, after its retries), survived (ok and no fall),
attempts, error, exit_code, wall_s, host, cpu, ran_in, summary (summary.json's row keys),
metrics (metrics.py). A point whose point.json says "ok" with its key is finished: a later sweep
into DIR skips it. Failed points run again.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

from quickster_hil.sweep.points import Point

POINTS = "points"
RECORD = "point.json"
OK_OUTCOMES = ("completed", "fell")
# results.csv: after the axes, (column, path into a record)
COLUMNS = (
    ("status", ("status",)), ("survived", ("survived",)), ("outcome", ("summary", "outcome")),
    ("fell", ("summary", "fell")), ("fall_time_s", ("summary", "fall_time_s")),
    ("achieved_vx", ("summary", "achieved", "vx")), ("achieved_vy", ("summary", "achieved", "vy")),
    ("achieved_yaw_rate", ("summary", "achieved", "yaw_rate")), ("steps", ("summary", "steps")),
    ("max_com_height_accel_g", ("summary", "max_com_height_accel_g")),
    ("rms_power_w", ("metrics", "rms_power_w")), ("rms_power_leg_pitch_w", ("metrics", "rms_power_leg_pitch_w")),
    ("sum_rms_power_w", ("metrics", "sum_rms_power_w")),
    ("com_positive_work_per_step_j", ("metrics", "com_positive_work_per_step_j")),
    ("com_negative_work_per_step_j", ("metrics", "com_negative_work_per_step_j")),
    ("event_phase", ("metrics", "event_phase")),
    ("estimator_position_rms_m", ("summary", "estimator_error", "position_rms_m")),
    ("estimator_velocity_rms_mps", ("summary", "estimator_error", "velocity_rms_mps")),
    ("estimator_orientation_rms_rad", ("summary", "estimator_error", "orientation_rms_rad")),
    ("controller_tick_p50_ms", ("summary", "timing_ms", "controller_tick", "p50")),
    ("controller_tick_p99_ms", ("summary", "timing_ms", "controller_tick", "p99")),
    ("qp_solve_p50_ms", ("summary", "timing_ms", "qp_solve", "p50")),
    ("estimator_tick_p50_ms", ("summary", "timing_ms", "estimator_tick", "p50")),
    ("sim_time_s", ("summary", "sim_time_s")), ("real_time_factor", ("summary", "real_time_factor")),
    ("point_wall_s", ("wall_s",)), ("attempts", ("attempts",)), ("error", ("error",)), ("folder", ("folder",)),
)


def point_dir(out_dir: Path, point: Point) -> Path:
    return out_dir / POINTS / point.folder


def load_record(out_dir: Path, point: Point) -> dict | None:
    """The point's point.json if it is this point's (same key), else None."""
    try:
        record = json.loads((point_dir(out_dir, point) / RECORD).read_text())
    except (OSError, ValueError):
        return None
    return record if record.get("key") == point.key else None


def finished(record: dict | None) -> bool:
    return record is not None and record.get("status") == "ok"


def make_record(point: Point, result: dict, attempts: int) -> dict:
    """point.json's content for a point's last attempt (result: worker.run_point's)."""
    summary = result.get("summary") or {}
    ok = result.get("error") is None and result.get("exit_code") == 0 and summary.get("outcome") in OK_OUTCOMES
    result = {k: v for k, v in result.items() if k != "files"}
    return {"key": point.key, "folder": point.folder, "values": dict(point.values), "argv": list(point.argv),
            "status": "ok" if ok else "failed", "survived": (not summary.get("fell")) if ok else None,
            "attempts": attempts, **result}


def write_record(out_dir: Path, point: Point, record: dict, files: dict[str, str] | None = None) -> None:
    """point.json (and, for a point run on another node, its small files) into its folder."""
    folder = point_dir(out_dir, point)
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in (files or {}).items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        write_atomic(folder / name, text)
    write_atomic(folder / RECORD, json.dumps(record, indent=2) + "\n")


def write_atomic(path: Path, text: str) -> None:
    """Write via a temporary file and a rename: a reader (or a Ctrl-C) never sees half a file."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def field(record: dict, path: tuple[str, ...]) -> Any:
    value: Any = record
    for part in path:
        value = value.get(part) if isinstance(value, dict) else None
    return value


def results_csv(axes: list[str], records: list[dict]) -> str:
    """results.csv: a column per axis, then COLUMNS; one row per point, in sweep order."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(axes + [name for name, _ in COLUMNS])
    for record in records:
        row = [record["values"].get(a) for a in axes] + [field(record, path) for _, path in COLUMNS]
        writer.writerow(["" if v is None else _cell(v) for v in row])
    return buffer.getvalue()


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value).replace("\n", " ")
