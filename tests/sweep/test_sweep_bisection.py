"""The bisection and the sweep loop on a synthetic point function called in this process (no
sim, no Ray): known thresholds, resumption, retries and failed points."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from quickster_hil.sweep import run_args
from quickster_hil.sweep.backends import InProcessBackend
from quickster_hil.sweep.engine import Sweep
from quickster_hil.sweep.points import Bisection
from quickster_hil.sweep.report import write_report
from quickster_hil.sweep.spec import BisectAxis, load_spec

THRESHOLD_NS = {0: 47.3, 90: 500.0, 180: 3.0}  # largest survived impulse per direction [N s]
SPEC = """scenario = "walk"
record = "none"
[args]
vx = 0.5
duration = 11.6
push_time_s = 8.0
[grid]
push_direction_deg = [0, 90, 180]
[bisect]
push_impulse_ns = { low = 10, high = 120, resolution = 5 }
"""


def search(threshold: float, axis=BisectAxis("x", 10.0, 120.0, 5.0)) -> Bisection:
    b = Bisection(axis)
    while (value := b.next_value()) is not None:
        b.record(value, value <= threshold)
    return b


@pytest.mark.parametrize("threshold", [10.0, 12.5, 47.3, 64.9, 65.0, 117.0, 119.99])
def test_bisection_brackets_the_threshold_to_the_resolution(threshold):
    b = search(threshold)
    assert b.survived <= threshold < b.failed
    assert b.failed - b.survived <= 5.0 + 1e-9
    assert all(ok == (v <= threshold) for v, ok in b.probes)
    assert len(b.probes) <= b.expected_probes() + 1
    assert all(round((v - 10.0) / 5.0, 9).is_integer() for v, _ in b.probes if v != 120.0)


def test_bisection_ends_at_once_when_high_survives_and_probes_low_when_nothing_survives():
    top = search(1000.0)
    assert (top.survived, top.failed, len(top.probes)) == (120.0, None, 1)
    none = search(1.0)
    assert (none.survived, none.failed) == (None, 10.0)
    assert none.probes[-1] == (10.0, False)


def synthetic(calls: list, fail_once: set | None = None, bad_args: set | None = None):
    """A point function: falls when the push's impulse exceeds its direction's threshold."""
    def point_fn(task: dict) -> dict:
        push = run_args.parse_run_argv(task["argv"]).push[0]
        impulse, direction = push.force_n * push.duration_s, push.direction_deg
        calls.append((direction, round(impulse, 6)))
        if fail_once is not None and (direction, round(impulse, 6)) in fail_once:
            fail_once.discard((direction, round(impulse, 6)))
            raise RuntimeError("the worker died")
        if bad_args and direction in bad_args:
            return {"exit_code": 2, "error": "bad argument", "summary": None, "metrics": {}}
        fell = impulse > THRESHOLD_NS[direction]
        summary = {"outcome": "fell" if fell else "completed", "fell": fell, "fall_time_s": 9.0 if fell else None}
        return {"exit_code": 0, "error": None, "summary": summary, "metrics": {"event_phase": "left +0.10 s"},
                "wall_s": 0.0}
    return point_fn


def run(tmp_path: Path, point_fn, retries: int = 1):
    spec_path = tmp_path / "synthetic.toml"
    spec_path.write_text(SPEC)
    spec = load_spec(spec_path)
    sweep = Sweep(spec, tmp_path / "out", InProcessBackend(point_fn), "none", retries)
    result = sweep.run()
    write_report(spec, sweep.out_dir, result)
    return result


def test_a_sweep_bisects_each_group_and_writes_its_tables(tmp_path):
    calls: list = []
    result = run(tmp_path, synthetic(calls))
    found = {b["push_direction_deg"]: (b["largest_survived"], b["smallest_failed"]) for b in result.bisections}
    assert found == {0: (45.0, 50.0), 90: (120.0, None), 180: (None, 10.0)}
    assert len(result.records) == len(calls) == result.ran and result.failed == 0
    rows = list(csv.DictReader((tmp_path / "out" / "results.csv").open()))
    assert len(rows) == len(calls)
    assert {r["push_direction_deg"] for r in rows} == {"0", "90", "180"}
    assert all(r["survived"] == str(float(r["push_impulse_ns"]) <= THRESHOLD_NS[int(r["push_direction_deg"])])
               for r in rows)
    bisect_rows = list(csv.DictReader((tmp_path / "out" / "bisect.csv").open()))
    assert [r["push_impulse_ns_largest_survived"] for r in bisect_rows] == ["45.0", "120.0", ""]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "45 / 50" in report and "≥ 120" in report and "< 10" in report
    assert (tmp_path / "out" / "push_map.png").stat().st_size > 10_000


def test_a_second_sweep_into_the_same_folder_runs_nothing(tmp_path):
    first: list = []
    run(tmp_path, synthetic(first))
    again: list = []
    result = run(tmp_path, synthetic(again))
    assert again == [] and result.skipped == len(first) and result.ran == 0
    assert {b["push_direction_deg"]: b["largest_survived"] for b in result.bisections} == {0: 45.0, 90: 120.0,
                                                                                           180: None}


def test_a_failed_attempt_is_retried_and_bad_arguments_are_not(tmp_path):
    calls: list = []
    result = run(tmp_path, synthetic(calls, fail_once={(0, 120.0)}, bad_args={180}))
    first = next(r for r in result.records if r["values"]["push_direction_deg"] == 0)
    assert first["attempts"] == 2 and first["status"] == "ok"
    assert calls.count((0, 120.0)) == 2 and calls.count((180, 120.0)) == 1
    failed = [r for r in result.records if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["error"] == "bad argument"
    record = json.loads((tmp_path / "out" / "points" / failed[0]["folder"] / "point.json").read_text())
    assert record["status"] == "failed" and record["exit_code"] == 2
    assert next(b for b in result.bisections if b["push_direction_deg"] == 180)["status"] == "error"
