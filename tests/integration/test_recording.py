"""Recordings of real multi-process runs (issue: Rerun recordings, LCM logs, rebuild, inspect)."""

import json
import os
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import lcm
import numpy as np
import pytest

from helpers.procs import ROOT, fresh_url, quickster, stop
from quickster_hil import channels
from quickster_hil.recorder import paths as P
from recorder.rrd_contents import rerun_cli, scalars, temporal_rows
from runs import describe, run

pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("standing_minute")]
CONTRACT = [c for c in channels.ALL if c != channels.HEARTBEAT]
# the 1 kHz streams, whose utime is the sim time of their tick (the recorder's time for them too)
TICKED = (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.STATE_ESTIMATE, channels.JOINT_COMMAND,
          channels.CONTROLLER_STATUS)
# of these, the sim and the estimator publish one message every tick (the controller answers only
# the newest state, so a tick can go unanswered: JOINT_COMMAND and CONTROLLER_STATUS may skip one)
EVERY_TICK, TICK_US = (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.STATE_ESTIMATE), 1000


def rrd_messages(path: Path) -> Counter:
    """Messages per channel in a .rrd: one `/bus/count/CH` row per good message, plus errors."""
    out = Counter()
    for entity, n in temporal_rows(path).items():
        for prefix in (P.BUS_COUNT, P.BUS_DECODE_ERRORS, P.BUS_UNKNOWN):
            if entity.startswith(prefix + "/"):
                out[entity[len(prefix) + 1:].replace("\\", "")] += n
    return out


def log_messages(path: Path) -> Counter:
    return Counter(event.channel for event in lcm.EventLog(str(path), "r"))


def log_utimes(path: Path) -> dict[str, Counter]:
    """Per channel, the messages of the log by utime (every contract type starts with int64 utime)."""
    out: dict[str, Counter] = {}
    for event in lcm.EventLog(str(path), "r"):
        out.setdefault(event.channel, Counter())[int.from_bytes(event.data[8:16], "big", signed=True)] += 1
    return out


def rrd_utimes(path: Path, channel: str) -> Counter:
    """The recording's messages on `channel` by utime: the sim_time of its `/bus/count` rows."""
    t, _ = scalars(path, P.channel_count(channel))
    return Counter(np.round(t * 1e6).astype(np.int64).tolist())


def missed_ticks(utimes: Counter) -> list[int]:
    """The 1 ms ticks between the first and the last of `utimes` that it lacks."""
    return sorted(set(range(min(utimes), max(utimes) + TICK_US, TICK_US)) - set(utimes))


def logger_losses(rrd: Path, log: Path) -> dict[str, list[int]]:
    """Per 1 kHz channel, the utimes the recording holds and lcm-logger (our reference) lost.

    Asserts that the recording holds (a) on the EVERY_TICK channels, a message for every sim tick
    from the first to the last, 1 ms apart, whatever the log says, and (b) every logged message:
    each one at its utime, except that a message of utime 0 (the first tick's) goes on the
    recorder's clock, the latest tick it has seen (recorder/core.py), wherever that was. An extra
    row at a utime the log lacks entirely is a message lcm-logger lost; one at a utime the log has
    must be such a utime-0 message, not a duplicate. lcm-logger drops when it is descheduled: LCM
    gives its receiver a 30-message queue, and this VM's vCPUs stall (17 % steal time seen here;
    one 3 ms stall cost it 12 messages in 2e73a54's CI)."""
    logged, lost = log_utimes(log), {}
    for channel in TICKED:
        recorded, in_log = rrd_utimes(rrd, channel), logged.get(channel, Counter())
        missed = missed_ticks(recorded) if channel in EVERY_TICK else []
        assert not missed, (channel, missed[:10])
        stamped = Counter({u: n for u, n in in_log.items() if u > 0})
        assert not stamped - recorded, (channel, sorted(stamped - recorded)[:10])  # nothing logged is missing
        extra = list((recorded - stamped).elements())
        on_logged = [u for u in extra if u in in_log]
        assert len(on_logged) <= in_log[0], (channel, on_logged[:10], in_log[0])
        if gaps := sorted(u for u in extra if u not in in_log):
            lost[channel] = gaps
    return lost


@pytest.fixture(scope="module")
def standing_minute(tmp_path_factory):
    return run(tmp_path_factory.mktemp("minute"), "stand", "--duration", "60", recorder=True)


# not exclusive: a lockstep run has no deadline to miss, the recorder queues 10 000 messages per
# channel, and logger_losses tells lcm-logger's drops (its queue holds 30) from the recording's
def test_recording_verifies_and_holds_every_message_of_the_log(standing_minute):
    r = standing_minute
    assert r.exit_code == 0 and not r.summary["fell"], describe(r)
    rrd, log = r.out / "recording.rrd", r.out / "log.lcm"
    assert rerun_cli("rrd", "verify", str(rrd)).returncode == 0
    recorded, logged = rrd_messages(rrd), log_messages(log)
    assert logged[channels.ROBOT_STATE] >= 60_000
    lost = logger_losses(rrd, log)  # no loss in the recording, message by message, over 60 s at 1 kHz
    print(f"\nlcm-logger lost {sum(map(len, lost.values()))} of {sum(logged.values())} messages: {lost}")
    assert sum(map(len, lost.values())) <= 1e-3 * sum(logged.values()), lost  # stalls' worth, not a leak
    for channel in CONTRACT:
        assert recorded[channel] == logged[channel] + len(lost.get(channel, [])), channel
    assert r.summary["messages"][channels.ROBOT_STATE]["count"] == logged[channels.ROBOT_STATE]


def test_recording_has_the_robot_the_plots_and_the_events(standing_minute):
    rows = temporal_rows(standing_minute.out / "recording.rrd")
    required = [P.robot_shapes("truth", "boxes"), P.robot_shapes("estimate", "capsules"), P.CONTACT_FORCES,
                P.COM_TRUTH, P.COP_MEASURED, P.COP_DESIRED, P.velocity("vx", "estimated"), P.velocity("vx", "true"),
                P.alip("L_y", "current"), f"{P.LEG_LENGTH}/length", P.STATE_FSM, f"{P.QP}/solve_time_ms",
                f"{P.TIMING}/controller_tick_ms", f"{P.TIMING}/estimator_tick_ms", f"{P.ESTIMATOR}/covariance",
                P.joint("q", "left_leg"), P.joint("tau_measured", "right_leg"), P.EVENT_HEARTBEAT]
    assert [p for p in required if not rows[p]] == []
    assert rows[P.robot_shapes("truth", "boxes")] <= 60 * 60 + 1  # drawn at <= 60 Hz


def test_rebuilt_recording_matches_the_live_one(standing_minute, tmp_path):
    """Equal rows per entity, except the heartbeats and LCM's self-test that the logger records
    before the recorder subscribes or after it has stopped."""
    r = standing_minute
    rebuilt = tmp_path / "rebuilt.rrd"
    configs = sorted(str(p) for p in r.out.glob("*.toml"))
    cmd = quickster("record", "--from", str(r.out / "log.lcm"), "--out", str(rebuilt),
                    *[a for c in configs for a in ("--config-file", c)])
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, timeout=900)
    live_rows, rebuilt_rows = temporal_rows(r.out / "recording.rrd"), temporal_rows(rebuilt)
    differ = {e for e in set(live_rows) | set(rebuilt_rows) if live_rows.get(e) != rebuilt_rows.get(e)}
    benign = {e for e in differ if "HEARTBEAT" in e or "LCM_SELF_TEST" in e or e.startswith(
        (P.EVENT_HEARTBEAT, "/bus/reported", "/states/process"))}
    # the log lacks the few messages lcm-logger lost (see logger_losses): an entity fed by them
    # has that many rows fewer, no more (none when nothing was lost)
    n_lost = sum(map(len, logger_losses(r.out / "recording.rrd", r.out / "log.lcm").values()))
    short = {e: live_rows.get(e, 0) - rebuilt_rows.get(e, 0) for e in differ - benign}
    assert all(0 < d <= n_lost for d in short.values()), sorted(short.items())[:20]


def test_ctrl_c_still_leaves_a_readable_recording_and_log(tmp_path):
    out = tmp_path / "run"
    argv = quickster("run", "walk", "--vx", "0.4", "--duration", "60", "--out", str(out),
                     "--lcm-url", fresh_url(), "--quiet")
    proc = subprocess.Popen(argv, cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not (out / "recording.rrd").exists():
            time.sleep(0.5)
        time.sleep(20.0)  # well into the run
        os.kill(proc.pid, signal.SIGINT)
        assert proc.wait(timeout=180) == 130
    finally:
        stop(proc)
    assert rerun_cli("rrd", "verify", str(out / "recording.rrd")).returncode == 0
    assert sum(1 for _ in lcm.EventLog(str(out / "log.lcm"), "r")) > 1000
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "interrupted" and summary["sim_time_s"] > 1.0
