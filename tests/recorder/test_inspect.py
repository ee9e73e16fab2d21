"""`quickster-hil inspect` and the log analysis behind it, on synthetic logs with known answers."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import matplotlib.image
import numpy as np
import pytest

from quickster_hil import channels
from quickster_hil.recorder.log_analysis import analyze, channel_counts, read_events
from quickster_hil.recorder.quantities import FALL_HEIGHT_FRACTION
from quickster_hil.robot import load_robot
from synthetic_stream import BASE_HEIGHT, PUSH_DURATION, SINK_RATE, VX, SyntheticRun, steps_after, write_log

RUN = SyntheticRun(duration_s=6.0, walk_start_s=1.0, push_at_s=2.0, fall_at_s=5.0)
BAD, UNKNOWN, WALL_PER_SIM = 5, 2, 2.0


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("inspect") / "log.lcm"
    write_log(RUN, path, bad=BAD, unknown=UNKNOWN, wall_per_sim=WALL_PER_SIM)
    return path


@pytest.fixture(scope="module")
def summary(log):
    return analyze(read_events(log))


def expected_fall_time() -> float:
    threshold = FALL_HEIGHT_FRACTION * load_robot().config.standing_base_height
    t = RUN.fall_at_s + (BASE_HEIGHT - threshold) / SINK_RATE
    return np.ceil(t * 1000) / 1000  # first tick below the threshold


def test_counts_durations_and_decode_errors(summary):
    sim = (RUN.utime(RUN.num_ticks - 1) - RUN.utime(0)) * 1e-6
    assert summary.sim_duration_s == pytest.approx(sim)
    assert summary.wall_duration_s == pytest.approx(WALL_PER_SIM * sim, abs=1e-6)
    counts = RUN.message_counts()
    for channel, n in counts.items():
        bad = BAD if channel == channels.ROBOT_STATE else 0
        assert (summary.channels[channel].count, summary.channels[channel].decode_errors) == (n + bad, bad)
    assert summary.channels["SOMEONE_ELSES_CHANNEL"].count == UNKNOWN


def test_channel_counts_alone_match_the_full_analysis(log, summary):
    counts = channel_counts(read_events(log))
    assert {c: (s.count, s.decode_errors) for c, s in counts.items()} == \
           {c: (s.count, s.decode_errors) for c, s in summary.channels.items()}


def test_distance_speed_steps_falls_pushes(summary):
    walked = RUN.fall_at_s - RUN.walk_start_s
    assert summary.motion_source == channels.SIM_TRUTH
    assert summary.distance_m == pytest.approx(VX * walked, abs=1e-9)
    assert summary.displacement_m == pytest.approx(VX * walked, abs=1e-9)
    assert summary.mean_velocity["vx"] == pytest.approx(VX * walked / RUN.duration_s, abs=1e-3)
    assert summary.mean_velocity["vy"] == 0.0 and summary.mean_velocity["yaw_rate"] == 0.0
    assert summary.steps == steps_after(walked) == 8
    assert summary.falls_s == [pytest.approx(expected_fall_time())]
    (push,) = summary.pushes
    assert push == {"t_s": pytest.approx(1.999), "force_n": pytest.approx(150.0), "direction_deg": pytest.approx(90.0),
                    "duration_s": PUSH_DURATION, "body": "pelvis"}
    assert summary.statuses == {"controller": ["damping: fall detected"]}


def test_timing_percentiles(summary):
    assert summary.timing_ms["controller_tick"] == pytest.approx({"p50": 1.45, "p99": 1.9, "max": 1.9})
    assert summary.timing_ms["qp_solve"] == pytest.approx({"p50": 0.725, "p99": 0.95, "max": 0.95})
    assert summary.timing_ms["estimator_tick"] == pytest.approx({"p50": 0.22, "p99": 0.24, "max": 0.24})


def test_estimate_is_the_motion_source_without_truth(tmp_path, log):
    events = [e for e in read_events(log) if e[0] != channels.SIM_TRUTH]
    summary = analyze(events)
    assert summary.motion_source == channels.STATE_ESTIMATE
    assert summary.distance_m == pytest.approx(VX * (RUN.fall_at_s - RUN.walk_start_s), abs=1e-9)
    assert summary.mean_velocity["vx"] == pytest.approx(0.98 * VX * 4.0 / 6.0, abs=1e-3)
    assert summary.falls_s == []  # falls come from SIM_TRUTH only


def inspect_cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quickster_hil", "inspect", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_inspect_prints_the_numbers(log):
    result = inspect_cli(log)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "duration: 5.999 s sim time, 11.998 s wall" in out
    assert re.search(r"ROBOT_STATE\s+6005 msgs\s+1001\.0 Hz sim\s+500\.4 Hz wall\s+5 undecodable", out)
    assert re.search(r"SIM_TRUTH\s+6000 msgs\s+1000\.2 Hz sim", out)
    assert re.search(r"HEARTBEAT\s+180 msgs", out) and re.search(r"SOMEONE_ELSES_CHANNEL\s+2 msgs", out)
    assert "decode errors: 5 undecodable in the log; reported by heartbeats: none" in out
    assert "motion (SIM_TRUTH): distance 2.000 m, displacement 2.000 m, mean vx 0.333 m/s" in out
    assert "steps: 8" in out
    assert f"falls: 1  at {expected_fall_time():.3f} s" in out
    assert "pushes: 1\n  at 1.999 s: 150.0 N toward 90 deg for 0.100 s on pelvis" in out
    assert re.search(r"timing controller_tick\s+p50 1\.450  p99 1\.900  max 1\.900 ms", out)
    assert re.search(r"timing estimator_tick\s+p50 0\.220  p99 0\.240  max 0\.240 ms", out)


def test_inspect_a_run_folder_and_write_plots(log, tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "log.lcm").write_bytes(log.read_bytes())
    (run_dir / "summary.json").write_text(json.dumps({"scenario": "walk_forward", "fell": True,
                                                      "real_time_factor": 0.5, "state_source": "estimate"}))
    result = inspect_cli(run_dir, "--plot", tmp_path / "plots")
    assert result.returncode == 0, result.stderr
    assert "run: scenario walk_forward  fell True  real-time factor 0.5" in result.stdout
    names = sorted(p.name for p in (tmp_path / "plots").glob("*.png"))
    assert names == ["com_cop.png", "joint_torques.png", "leg_length.png", "velocity_tracking.png"]
    for name in names:
        image = matplotlib.image.imread(tmp_path / "plots" / name)
        assert image.shape[0] > 300 and image.shape[1] > 600
        assert image[..., :3].std() > 0.05  # something is drawn, not a blank canvas


def test_inspect_reports_a_missing_log(tmp_path):
    result = inspect_cli(tmp_path)
    assert result.returncode == 2 and "no log.lcm" in result.stderr
