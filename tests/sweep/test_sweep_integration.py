"""`quickster-hil sweep` end to end: real `run` stacks (sim, estimator, controller as separate
processes, each point on its own private bus), on a local Ray and on a real one-node Ray
cluster started with `ray start --head` on 127.0.0.1.

Kept short for CI: 3 s walks and 2 s stands, and one grid sweep serves several tests. The group
keeps them on one xdist worker, one after the other (each starts a Ray of its own)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

import lcmtypes
from helpers.procs import ROOT
from sweeps import mentioning, ray_head, rows, sweep

pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("sweep")]

GRID = """scenario = "walk"
[args]
duration = 3
[grid]
vx = [0.3, 0.5]
"controller.walking.alip.lam" = [0.0, 0.2]
"""
# The largest fall height (m, base above the floor below which the robot counts as fallen) at
# which a standing robot survives is its lowest base height: a search with a known answer.
FALL_HEIGHT = """scenario = "stand"
record = "lcm"
[args]
duration = 2
[bisect]
fall_height = { low = 0.5, high = 1.3, resolution = 0.2 }
"""
STANDS = """scenario = "stand"
[args]
duration = 2
[grid]
seed = [1, 2, 3]
"""


def write(folder: Path, name: str, text: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(text)
    return folder / name


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    """The 4-point grid of 3 s walks, on 2 local workers, without recording."""
    folder = tmp_path_factory.mktemp("grid")
    spec = write(folder, "grid.toml", GRID)
    done, wall_s = sweep(spec, folder / "out", "--workers", "2", "--no-record")
    return spec, folder / "out", done, wall_s


def test_a_4_point_grid_on_2_workers_writes_4_rows(grid, record_property):
    spec, out, done, wall_s = grid
    assert done.returncode == 0, done.stdout[-4000:]
    table = rows(out)
    assert len(table) == 4
    assert {(r["vx"], r["controller.walking.alip.lam"]) for r in table} == {("0.3", "0"), ("0.3", "0.2"),
                                                                           ("0.5", "0"), ("0.5", "0.2")}
    for r in table:
        assert (r["status"], r["outcome"], r["survived"]) == ("ok", "completed", "True"), r
        assert int(r["steps"]) >= 1 and 0 < float(r["rms_power_w"]) < 2000, r
        assert float(r["estimator_position_rms_m"]) < 0.05, r
        point = out / "points" / r["folder"]
        summary = json.loads((point / "summary.json").read_text())
        assert summary["commanded"]["vx"] == float(r["vx"]) and summary["outcome"] == "completed"
        assert not (point / "log.lcm").exists() and not (point / "recording.rrd").exists()  # --no-record
        assert f"walking.alip.lam={float(r['controller.walking.alip.lam'])!r}" in (point / "run.toml").read_text()
    urls = {json.loads((out / "points" / r["folder"] / "summary.json").read_text())["lcm_url"] for r in table}
    assert len(urls) == 4  # a private bus per point
    assert (out / "report.md").is_file() and (out / "speed_ladder.png").is_file()
    record_property("measured", f"4 points of 3 s on 2 workers in {wall_s:.0f} s")


def test_rerunning_skips_every_finished_point(grid, record_property):
    spec, out, first, _ = grid
    assert first.returncode == 0, first.stdout[-4000:]
    stamps = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/point.json")}
    again, wall_s = sweep(spec, out, "--workers", "2", "--no-record")
    assert again.returncode == 0, again.stdout[-4000:]
    assert "4 points (0 run, 4 finished before, 0 failed)" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/point.json")} == stamps
    assert len(rows(out)) == 4
    record_property("measured", f"the re-run skipped 4 of 4 points in {wall_s:.1f} s")


def test_a_point_with_a_bad_config_value_fails_alone(grid):
    spec, out, first, _ = grid
    assert first.returncode == 0, first.stdout[-4000:]
    wider = write(spec.parent, "wider.toml", GRID.replace("[0.0, 0.2]", "[0.0, 0.2, 7.0]"))
    done, _ = sweep(wider, out, "--workers", "2", "--no-record", "--retries", "0")
    assert done.returncode == 0, done.stdout[-4000:]  # failed points are results, unless --strict
    assert "6 points (2 run, 4 finished before, 2 failed)" in done.stdout
    table = rows(out)
    failed = [r for r in table if r["status"] == "failed"]
    assert len(table) == 6 and {r["controller.walking.alip.lam"] for r in failed} == {"7"}
    assert all("alip.lam' must be in [0, 1)" in r["error"] for r in failed), failed
    assert all(r["status"] == "ok" for r in table if r not in failed)
    strict, _ = sweep(wider, out, "--workers", "2", "--no-record", "--retries", "0", "--strict")
    assert strict.returncode == 1, strict.stdout[-4000:]


def min_base_height_m(log: Path, until_s: float) -> float:
    """The lowest base height above the floor under it in a run's SIM_TRUTH until its end [m]
    (the log goes on while the run stops its processes: the controller first, then the sim)."""
    truth = [lcmtypes.sim_truth_t.decode(e.data) for e in lcm.EventLog(str(log), "r") if e.channel == "SIM_TRUTH"]
    return min(m.base_position_in_world[2] - m.terrain_height_offset for m in truth if m.utime <= until_s * 1e6)


def test_a_real_bisection_on_a_real_ray_cluster(tmp_path, record_property):
    spec = write(tmp_path, "fall_height.toml", FALL_HEIGHT)
    out = tmp_path / "out"
    with ray_head(num_cpus=2) as (address, env, ray_temp):
        done, wall_s = sweep(spec, out, "--address", address, "--ship", env=env)
    assert done.returncode == 0, done.stdout[-4000:]
    (search,) = rows(out, "bisect.csv")
    assert (search["fall_height_largest_survived"], search["fall_height_smallest_failed"]) == ("0.9", "1.1")
    assert search["probes"] == "3" and search["status"] == "done"
    probes = rows(out)
    assert [(r["fall_height"], r["survived"]) for r in probes] == [("1.3", "False"), ("0.9", "True"),
                                                                   ("1.1", "False")]
    assert all(float(r["fall_time_s"]) < 0.01 for r in probes if r["survived"] == "False")
    survivor = out / "points" / probes[1]["folder"]
    lowest = min_base_height_m(survivor / "log.lcm", json.loads((survivor / "summary.json").read_text())["sim_time_s"])
    assert 0.9 <= lowest < 1.1, lowest  # the known answer: the standing robot's lowest base height
    record = json.loads((survivor / "point.json").read_text())
    model = json.loads((survivor / "summary.json").read_text())["processes"]["sim"]["argv"]
    model_path = model[model.index("--model") + 1]
    assert model_path.startswith(str(ray_temp)) and not model_path.startswith(str(ROOT))  # shipped by runtime_env
    assert record["ran_in"] == str(survivor)  # one node: the point ran in the sweep's own folder
    record_property("measured", f"3-probe search on a one-node Ray cluster in {wall_s:.0f} s; "
                                f"lowest standing base height {lowest:.4f} m")


def test_ctrl_c_keeps_finished_points_and_a_resumed_sweep_runs_the_rest(tmp_path):
    spec = write(tmp_path, "stands.toml", STANDS)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "quickster_hil", "sweep", str(spec), "--out", str(out), "--workers", "1",
           "--no-record"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 600
        while not list((out / "points").glob("*/point.json")) and time.monotonic() < deadline:
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)  # what a Ctrl-C on the terminal sends
        output, _ = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, output[-4000:]
    finished = rows(out)
    assert 1 <= len(finished) < 3 and all(r["status"] == "ok" for r in finished), output[-4000:]
    for r in finished:
        assert json.loads((out / "points" / r["folder"] / "summary.json").read_text())["outcome"] == "completed"
    assert mentioning(str(out)) == []  # no run of the sweep is left
    resumed, _ = sweep(spec, out, "--workers", "1", "--no-record")
    assert resumed.returncode == 0, resumed.stdout[-4000:]
    assert f"3 points ({3 - len(finished)} run, {len(finished)} finished before, 0 failed)" in resumed.stdout
