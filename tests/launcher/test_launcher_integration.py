"""`quickster-hil run` with real OS processes over real LCM, each test on its own port.

The controller is the PD-hold responder (tests/helpers/pd_responder.py) until controller/cli.py
lands; the sim is the real one where it says so, else the kinematic stand-in
(fake_nodes.py sim), which lets the scenario plumbing (commands, pushes, falls) be checked
against exact answers; the estimator is the stand-in that reports truth + 1 cm in x.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import lcm
import pytest

import lcmtypes
from helpers.procs import ROOT, fresh_url, quickster, stop
from proc_scan import in_group, pids_mentioning, wait_gone
from quickster_hil import channels, scenarios

pytestmark = pytest.mark.integration

HERE = Path(__file__).resolve().parent
FAKE = HERE / "fake_nodes.py"
PD = HERE.parent / "helpers" / "pd_responder.py"
CONTRACT_KEYS = {"scenario", "sim_time_s", "wall_time_s", "real_time_factor", "state_source", "fell",
                 "fall_time_s", "commanded", "achieved", "distance_m", "steps", "timing_ms",
                 "estimator_error", "pushes", "messages", "recording", "lcm_log"}
REAL_SIM = importlib.util.find_spec("sim_server.cli") is not None
REAL_ESTIMATOR_AND_RECORDER = all(importlib.util.find_spec(m) is not None
                                  for m in ("estimator.cli", "quickster_hil.recorder.cli"))


def run_argv(url: str, out: Path, scenario: str, *extra: str, real_sim: bool = False,
             real_rest: bool = False) -> list[str]:
    """The launcher with the PD responder as controller; the stand-ins for sim (unless real_sim)
    and estimator (unless real_rest, which also keeps the real recorder)."""
    argv = quickster("run", scenario, "--out", str(out), "--lcm-url", url, "--quiet", "--startup-timeout", "60",
                     "--process-cmd", f"controller={{python}} {PD} --lcm-url {{lcm_url}} --model {{model}}")
    if not real_rest:
        argv += ["--no-recorder", "--process-cmd", f"estimator={{python}} {FAKE} estimator --lcm-url {{lcm_url}}"]
    if real_sim:  # patient lockstep: a loaded machine never turns a slow answer into a hold
        argv += ["--sim-set", "lockstep.tick_wait=2.0"]
    else:
        argv += ["--process-cmd", f"sim={{python}} {FAKE} sim --lcm-url {{lcm_url}}"]
    return argv + list(extra)


def launch(argv: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)


def finish(proc: subprocess.Popen, timeout_s: float = 120.0) -> int:
    try:
        return proc.wait(timeout=timeout_s)
    finally:
        stop(proc)


def wait_for_sim_time(url: str, t_s: float, timeout_s: float = 60.0) -> None:
    lc = lcm.LCM(url)
    latest = {"t": -1.0}
    lc.subscribe(channels.SIM_TRUTH, lambda _c, data: latest.update(t=lcmtypes.sim_truth_t.decode(data).utime * 1e-6))
    deadline = time.monotonic() + timeout_s
    while latest["t"] < t_s:
        assert time.monotonic() < deadline, f"sim time never reached {t_s} s"
        lc.handle_timeout(50)


def read_log(path: Path) -> list:
    return list(lcm.EventLog(str(path), "r"))


def assert_no_orphans(url: str, summary: dict) -> None:
    assert wait_gone(pids_mentioning(url), timeout_s=5.0), f"left behind: {pids_mentioning(url)}"
    for name, entry in summary["processes"].items():
        assert in_group(entry["pid"]) == [], f"{name}'s process group is still alive"


# 1 s at 1 kHz is 1001 messages per stream. lcm-logger (the log, and so the summary's counts)
# drops a few when it is starved of CPU (LCM's 30-message queue; it has no option to raise it):
# seen here 3 and 27 of 1001 while the other xdist worker ran a walking stack.
ONE_SECOND_AT_1KHZ = 950


def assert_counts_match_log(summary: dict) -> Counter:
    counted = Counter(event.channel for event in read_log(Path(summary["lcm_log"])))
    for channel, entry in summary["messages"].items():
        assert entry["count"] == counted.get(channel, 0), channel
    return counted


@pytest.mark.skipif(not REAL_SIM, reason="sim_server/cli.py has not landed")
def test_run_stand_with_the_real_sim_writes_the_contract_summary(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    code = finish(launch(run_argv(url, out, "stand", "--duration", "1.0", real_sim=True), tmp_path / "launcher.log"))
    assert code == 0, (tmp_path / "launcher.log").read_text()
    s = json.loads((out / "summary.json").read_text())
    assert CONTRACT_KEYS <= set(s)
    assert (s["scenario"], s["state_source"], s["outcome"], s["error"]) == ("stand", "estimate", "completed", None)
    assert s["sim_time_s"] == pytest.approx(1.0)
    assert s["real_time_factor"] > 0 and isinstance(s["fell"], bool)
    counted = assert_counts_match_log(s)
    assert counted[channels.SIM_TRUTH] >= ONE_SECOND_AT_1KHZ and counted[channels.JOINT_COMMAND] >= ONE_SECOND_AT_1KHZ
    assert counted[channels.WALKING_COMMAND] >= 5
    assert all(entry["decode_errors"] == 0 for entry in s["messages"].values())
    assert s["estimator_error"]["position_rms_m"] == pytest.approx(0.01, rel=1e-6)  # the stand-in's offset
    assert s["timing_ms"]["estimator_tick"]["max"] > 0
    assert s["steps"] is None and s["timing_ms"]["controller_tick"]["p50"] is None  # no CONTROLLER_STATUS
    assert s["recording"] is None and s["lcm_log"] == str(out / "log.lcm")
    assert {e["stopped_by"] for e in s["processes"].values()} == {"SIGINT"}
    assert {"scenario.toml", "run.toml", "robot.toml", "sim.toml"} <= set(s["config_files"])
    assert scenarios.load(out / "scenario.toml") == scenarios.build("stand", duration_s=1.0)
    assert_no_orphans(url, s)


@pytest.mark.skipif(not (REAL_SIM and REAL_ESTIMATOR_AND_RECORDER), reason="a process CLI has not landed")
def test_the_default_plan_but_the_controller_runs_and_records(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    code = finish(launch(run_argv(url, out, "stand", "--duration", "1.0", real_sim=True, real_rest=True),
                         tmp_path / "launcher.log"))
    assert code == 0, (tmp_path / "launcher.log").read_text()
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "completed" and list(s["processes"]) == ["logger", "recorder", "estimator", "sim",
                                                                   "controller"]
    assert s["recording"] == str(out / "recording.rrd") and (out / "recording.rrd").stat().st_size > 0
    assert s["estimator_samples_matched"] >= 900
    assert 0 <= s["estimator_error"]["position_rms_m"] < 0.1  # the real filter, standing for 1 s
    assert s["timing_ms"]["estimator_tick"]["p50"] > 0
    counted = assert_counts_match_log(s)
    assert counted[channels.STATE_ESTIMATE] >= ONE_SECOND_AT_1KHZ
    assert {e["stopped_by"] for e in s["processes"].values()} == {"SIGINT"}
    assert_no_orphans(url, s)


def test_walk_turn_and_pushes_are_played_at_their_sim_times(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    argv = run_argv(url, out, "walk", "--duration", "10", "--vx", "0.4", "--yaw-rate", "0.3",
                    "--push", "2.0,100,90,0.1", "--push", "5.5,500,0,0.1")  # 10 N s survives, 50 N s does not
    code = finish(launch(argv, tmp_path / "launcher.log"))
    assert code == 0, (tmp_path / "launcher.log").read_text()
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "fell" and s["fall_time_s"] == pytest.approx(5.6 + 0.2813, abs=2e-3)
    assert s["sim_time_s"] == pytest.approx(s["fall_time_s"] + 1.0, abs=2e-3)  # the fall grace
    # steady window [5 s, the fall]; the stand-in stops walking when the big push ends (5.6 s)
    assert s["steady_window_s"] == [5.0, s["fall_time_s"]]
    walked = (5.6 - 5.0) / (s["fall_time_s"] - 5.0)
    assert s["achieved"]["vx"] == pytest.approx(0.4 * walked, abs=2e-3)
    assert s["achieved"]["vy"] == pytest.approx(0.0, abs=2e-4)  # the stand-in's heading lags its velocity by a tick
    assert s["achieved"]["yaw_rate"] == pytest.approx(0.3 * walked, abs=2e-3)
    assert [p["survived"] for p in s["pushes"]] == [True, False]
    assert [p["applied_at_s"] for p in s["pushes"]] == [2.0, 5.5]  # on time, by sim time
    assert s["pushes"][0]["direction_world_deg"] == pytest.approx(math.degrees(0.3) + 90, abs=0.05)
    events = read_log(out / "log.lcm")
    truths = [lcmtypes.sim_truth_t.decode(e.data) for e in events if e.channel == channels.SIM_TRUTH]
    pushed = [m.utime for m in truths if any(m.disturbance_force_in_world)]
    assert pushed[0] == 2_000_000 and 2_099_000 in pushed and 2_100_000 not in pushed
    walk_sent = next(i for i, e in enumerate(events) if e.channel == channels.WALKING_COMMAND
                     and lcmtypes.walking_command_t.decode(e.data).walk)
    sim_time_then = max(lcmtypes.sim_truth_t.decode(e.data).utime for e in events[:walk_sent]
                        if e.channel == channels.SIM_TRUTH)
    assert 400_000 <= sim_time_then < 1_000_000  # sent ahead of its start (1 s)
    assert {lcmtypes.walking_command_t.decode(e.data).utime for e in events
            if e.channel == channels.WALKING_COMMAND} == {0, 1_000_000}
    assert_counts_match_log(s)
    assert_no_orphans(url, s)


def test_a_killed_child_is_named_the_rest_stopped_and_nothing_left(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    proc = launch(run_argv(url, out, "stand", "--duration", "120"), tmp_path / "launcher.log")
    try:
        wait_for_sim_time(url, 0.3)
        (victim,) = [p for p in pids_mentioning(url)
                     if b"estimator" in Path(f"/proc/{p}/cmdline").read_bytes() and p != proc.pid]
        os.kill(victim, signal.SIGKILL)
        code = proc.wait(timeout=60)
    finally:
        stop(proc)
    printed = (tmp_path / "launcher.log").read_text()
    assert code == 1
    assert "estimator exited unexpectedly (killed by SIGKILL)" in printed
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "error" and s["failed_process"] == "estimator"
    assert "estimator" in s["error"] and s["sim_time_s"] >= 0.3
    assert s["processes"]["estimator"]["stopped_by"] == "crashed"
    assert {e["stopped_by"] for n, e in s["processes"].items() if n != "estimator"} == {"SIGINT"}
    assert s["clean_shutdown"] is False
    assert_no_orphans(url, s)


def test_sigint_to_the_launcher_stops_cleanly_and_still_writes_the_summary(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    proc = launch(run_argv(url, out, "stand", "--duration", "120"), tmp_path / "launcher.log")
    try:
        wait_for_sim_time(url, 0.3)
        os.kill(proc.pid, signal.SIGINT)
        code = proc.wait(timeout=60)
    finally:
        stop(proc)
    assert code == 130
    s = json.loads((out / "summary.json").read_text())
    assert CONTRACT_KEYS <= set(s)
    assert s["outcome"] == "interrupted" and s["error"] is None and s["sim_time_s"] >= 0.3
    assert {(e["stopped_by"], e["exit_code"]) for e in s["processes"].values()} == {("SIGINT", 0)}
    assert s["clean_shutdown"] is True
    assert_counts_match_log(s)
    assert_no_orphans(url, s)


def test_a_sigkilled_launcher_takes_its_children_with_it(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    proc = launch(run_argv(url, out, "stand", "--duration", "120"), tmp_path / "launcher.log")
    try:
        wait_for_sim_time(url, 0.3)
        children = [p for p in pids_mentioning(url) if p != proc.pid]
        assert len(children) == 4  # logger, estimator, sim, controller
        proc.kill()
        proc.wait()
        assert wait_gone(children, timeout_s=5.0), f"orphans: {pids_mentioning(url)}"
    finally:
        stop(proc)
        for pid in pids_mentioning(url):
            os.kill(pid, signal.SIGKILL)


def test_a_process_that_never_becomes_ready_is_named(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    argv = run_argv(url, out, "stand", "--startup-timeout", "3",
                    "--process-cmd", "estimator={python} -c 'import time; time.sleep(60)'")
    code = finish(launch(argv, tmp_path / "launcher.log"))
    assert code == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["failed_process"] == "estimator"
    assert "estimator not ready after 3 s (waiting for a HEARTBEAT from process 'estimator'" in s["error"]
    assert "sim" not in s["processes"]  # later stages never started
    assert_no_orphans(url, s)


def test_another_run_on_the_same_url_is_refused(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    stray = subprocess.Popen([sys.executable, str(FAKE), "estimator", "--lcm-url", url],
                             cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        code = finish(launch(run_argv(url, out, "stand", "--duration", "5"), tmp_path / "launcher.log"))
    finally:
        stop(stray)
    assert code == 1
    s = json.loads((out / "summary.json").read_text())
    assert f"estimator (pid {stray.pid})" in s["error"] and "is in use, nothing was started" in s["error"]
    assert s["processes"] == {}  # refused before anything started
    assert_no_orphans(url, s)
