"""The real estimator process: offline replay of an LCM log, and the live node over LCM."""

import json
import os
import signal
import subprocess

import lcm
import numpy as np
import pytest

import lcmtypes
from estimator_synthetic import Noise, sensor_messages, sim_truth
from helpers.procs import ROOT, fresh_url, quickster, started, stop
from quickster_hil import channels
from quickster_hil.bus import Bus

pytestmark = pytest.mark.integration
TIMESTAMP_OFFSET = 1_700_000_000_000_000  # us: log timestamps are wall time, not sim time


def nan_state(msg):
    bad = lcmtypes.robot_state_t.decode(msg.encode())
    bad.q = [float("nan")] + list(bad.q[1:])
    return bad


def write_log(path, truth, states):
    """ROBOT_STATE + SIM_TRUTH per tick, plus a duplicate, a garbage and a NaN ROBOT_STATE."""
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for i, msg in enumerate(states):
        t = TIMESTAMP_OFFSET + int(msg.utime) + 7
        log.write_event(t, channels.ROBOT_STATE, msg.encode())
        log.write_event(t + 1, channels.SIM_TRUTH, sim_truth(truth, i).encode())
        if i == 0:
            log.write_event(t + 2, channels.ROBOT_STATE, msg.encode())  # re-published at start-up
        if i == 500:
            log.write_event(t + 2, channels.ROBOT_STATE, b"\x00garbage")
            log.write_event(t + 3, channels.ROBOT_STATE, nan_state(states[501]).encode())
    log.close()


def test_replay_writes_one_estimate_per_good_robot_state(tmp_path, stand_truth):
    states = sensor_messages(stand_truth, Noise(), seed=9)[:1500]
    log, out, summary_path = tmp_path / "in.lcm", tmp_path / "out.lcm", tmp_path / "summary.json"
    write_log(log, stand_truth, states)
    result = subprocess.run(quickster("estimator", "--replay", str(log), "--out", str(out),
                                      "--summary-json", str(summary_path)),
                            cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "vs SIM_TRUTH" in result.stdout
    events = list(lcm.EventLog(str(out), "r"))
    assert {e.channel for e in events} == {channels.STATE_ESTIMATE}
    estimates = [lcmtypes.state_estimate_t.decode(e.data) for e in events]
    assert len(estimates) == len(states) + 1  # + the duplicate, answered with the same estimate
    utimes = [m.utime for m in estimates]
    assert utimes == [states[0].utime] + [m.utime for m in states]
    timestamps = [e.timestamp for e in events]
    assert timestamps[2:] == [TIMESTAMP_OFFSET + u + 7 for u in utimes[2:]]
    assert timestamps[1] == timestamps[0] + 2  # the duplicate's own event time
    assert estimates[1].base_position_in_world == estimates[0].base_position_in_world
    summary = json.loads(summary_path.read_text())
    assert (summary["rejected"], summary["duplicates"], summary["resets"]) == (2, 1, 0)
    err = summary["error_vs_truth"]
    assert err["samples"] == len(states)
    assert err["position_rms_m"] < 5e-3 and err["velocity_rms_mps"] < 1e-2
    p = np.array([m.base_position_in_world for m in estimates])
    assert np.abs(p[-1] - stand_truth.p_base[len(states) - 1]).max() < 5e-3


def test_replay_of_a_missing_log_fails_cleanly(tmp_path):
    result = subprocess.run(quickster("estimator", "--replay", str(tmp_path / "nope.lcm"), "--out",
                                      str(tmp_path / "o.lcm")), cwd=ROOT, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode != 0 and "Traceback" not in result.stderr


def test_live_node_answers_every_robot_state_with_the_same_utime(tmp_path, stand_truth):
    url = fresh_url()
    states = sensor_messages(stand_truth, Noise(), seed=10)[:400]
    bus = Bus(url, log_errors=False)
    estimates, heartbeats = {}, []
    bus.subscribe(channels.STATE_ESTIMATE, lambda m: estimates.setdefault(m.utime, []).append(m))
    bus.subscribe(channels.HEARTBEAT, lambda m: heartbeats.append(m) if m.process == "estimator" else None)
    with started(quickster("estimator", "--lcm-url", url), log_path=tmp_path / "estimator.log") as proc:
        bus.handle_until(lambda: bool(heartbeats), 60.0, "the estimator's first heartbeat")
        assert heartbeats[0].status == "waiting"
        for k, msg in enumerate(states):
            bus.publish(channels.ROBOT_STATE, msg)
            bus.handle_until(lambda: msg.utime in estimates, 5.0, f"STATE_ESTIMATE for tick {k}")
            if k == 200:  # a NaN message: dropped by the validator, never answered
                bad = nan_state(states[201])
                bad.utime = msg.utime + 500
                bus.publish(channels.ROBOT_STATE, bad)
        bus.handle_until(lambda: heartbeats[-1].status == "ok", 5.0, "an ok heartbeat")
        assert stop(proc) == 0
    bus.drain()
    assert sorted(estimates) == [m.utime for m in states]
    assert all(len(v) == 1 for v in estimates.values())
    answers = [v[0] for v in estimates.values()]
    assert all(a.valid and a.tick_time_ms > 0.0 for a in answers)
    final = heartbeats[-1]
    assert final.status == "exiting"
    counts = dict(zip(final.channel, zip(final.received, final.decode_errors)))
    assert counts[channels.ROBOT_STATE] == (len(states), 1)


def test_estimator_imports_neither_mujoco_nor_other_processes():
    code = ("import sys, estimator.cli, estimator.node, estimator.replay, estimator.evaluation; "
            "from estimator.core import Estimator; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('mujoco', 'sim_server', 'controller')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    result = subprocess.run([quickster()[0], "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


def test_print_config_is_loadable_toml(tmp_path):
    result = subprocess.run(quickster("estimator", "--print-config", "--set", "noise.gyro_std=0.005"),
                            cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    path = tmp_path / "resolved.toml"
    path.write_text(result.stdout)
    from estimator.config import load_config
    assert load_config(path).noise.gyro_std == 0.005
    bad = subprocess.run(quickster("estimator", "--print-config", "--set", "noise.nope=1"),
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "noise.nope" in bad.stderr


def test_live_node_exits_cleanly_on_sigterm(tmp_path):
    url = fresh_url()
    bus = Bus(url, log_errors=False)
    heartbeats = []
    bus.subscribe(channels.HEARTBEAT, lambda m: heartbeats.append(m) if m.process == "estimator" else None)
    with started(quickster("estimator", "--lcm-url", url), log_path=tmp_path / "estimator.log") as proc:
        bus.handle_until(lambda: bool(heartbeats), 60.0, "the estimator's first heartbeat")
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    bus.drain()
    assert heartbeats[-1].status == "exiting"
