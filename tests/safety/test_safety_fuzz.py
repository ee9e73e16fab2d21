"""Fuzz: 10 000 malformed messages over every subscribed channel during a 10 s standing run and a
10 s walking run (0.5 m/s) of the full stack (real processes, real LCM, own port each).

No process dies, the robot does not fall, and every bad message is counted: each process that
reads a channel reports (final heartbeat) exactly as many decode errors on it as were sent. The
recorder only counts what does not decode (it does not validate, see the report), so for it the
expected count is the structural messages on the channels it knows (channels.TYPES).
"""

from __future__ import annotations

import json

import pytest

from controller.messages import CONTROLLER_ARM
from fuzzer import CHANNELS, Fuzzer
from helpers.procs import fresh_url, stop
from quickster_hil import channels
from quickster_hil.robot import load_robot
from safety_support import decoded, errors_of, events, final_heartbeats, launch, log_tail, run_argv

pytestmark = pytest.mark.integration

TOTAL = 10_000
READERS = {  # process -> the channels it subscribes to and validates
    "sim": (channels.JOINT_COMMAND, channels.SIM_DISTURBANCE),
    "estimator": (channels.ROBOT_STATE,),
    "controller": (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.STATE_ESTIMATE, channels.WALKING_COMMAND,
                   CONTROLLER_ARM),
}
LAUNCHER_FULL = (channels.CONTROLLER_STATUS, channels.HEARTBEAT)  # every fuzz kind rejected by the monitor
LAUNCHER_LIGHT = (channels.SIM_TRUTH, channels.STATE_ESTIMATE)  # only the fields it keeps are checked


def fuzzed_run(tmp_path, scenario: str, *extra: str):
    url, out = fresh_url(), tmp_path / "run"
    names = load_robot().config.joint_names
    fuzz = Fuzzer(url, names, TOTAL, t_start=0.5, t_end=9.0, seed=7)
    proc = launch(run_argv(url, out, scenario, "--duration", "10", *extra), tmp_path / "launcher.log")
    try:
        fuzz.run_while(lambda: proc.poll() is None, timeout_s=900.0)
        code = proc.wait(timeout=5)
    finally:
        stop(proc)
    summary = json.loads((out / "summary.json").read_text())
    return code, summary, out, fuzz


def check_counts(summary: dict, out, fuzz: Fuzzer) -> None:
    assert sum(fuzz.sent.values()) == TOTAL
    assert all(fuzz.sent_on(ch) >= TOTAL // len(CHANNELS) for ch in CHANNELS)
    beats = final_heartbeats(events(out / "log.lcm"))
    for process, read in READERS.items():
        assert beats[process].status == "exiting", (process, beats[process].status)
        errors = errors_of(beats[process])
        assert {ch: errors.get(ch) for ch in read} == {ch: fuzz.sent_on(ch) for ch in read}, process
    recorder = errors_of(beats["recorder"])
    assert {ch: recorder.get(ch, 0) for ch in CHANNELS} == \
        {ch: fuzz.sent_on(ch, "structural") if ch in channels.TYPES else 0 for ch in CHANNELS}
    # The launcher reads 3 channels at 1 kHz and lags on a loaded machine; LCM's default queue of
    # 30 messages per subscription (quickster_hil/bus.py does not raise it) then drops some.
    launcher = summary["launcher_decode_errors"]
    for ch in LAUNCHER_FULL:
        assert 0.9 * fuzz.sent_on(ch) <= launcher[ch] <= fuzz.sent_on(ch), ch
    for ch in LAUNCHER_LIGHT:
        assert 0.9 * fuzz.sent_on(ch, "structural") <= launcher[ch] <= fuzz.sent_on(ch), ch
    for ch in CHANNELS:  # summary.json `messages`: the sum over the processes' final heartbeats
        expected = sum(errors_of(b).get(ch, 0) for b in beats.values())
        assert summary["messages"][ch]["decode_errors"] == expected, ch


@pytest.mark.parametrize("scenario, extra", [("stand", ()), ("walk", ("--vx", "0.5"))], ids=["stand", "walk"])
def test_malformed_messages_are_counted_and_change_nothing(tmp_path, scenario, extra):
    code, s, out, fuzz = fuzzed_run(tmp_path, scenario, *extra)
    assert code == 0, (tmp_path / "launcher.log").read_text()
    assert s["outcome"] == "completed" and s["fell"] is False, s["fall_time_s"]
    assert s["clean_shutdown"] is True, {n: (p["exit"], p["stopped_by"]) for n, p in s["processes"].items()}
    assert [e["event"] for e in s["process_events"] if e["event"] == "died"] == []
    if scenario == "walk":
        assert s["achieved"]["vx"] == pytest.approx(0.5, abs=0.1)
    assert {c["state"] for c in s["controller_safety"]} == {"armed"}, log_tail(out, "controller")
    check_counts(s, out, fuzz)
    check_clean_shutdown(out)


def check_clean_shutdown(out) -> None:
    """SIGINT: the controller's last commands are damping, the log and the recording are whole."""
    log = events(out / "log.lcm")  # readable to the end
    commands = [c for c in decoded(log, channels.JOINT_COMMAND) if c.num_joints == len(load_robot().config.joint_names)]
    assert {c.mode for c in commands[-20:]} == {commands[-1].MODE_DAMPING}
    assert "sent damping for 50 cycles" in log_tail(out, "controller", 40)
    assert (out / "recording.rrd").stat().st_size > 100_000
    assert "wrote" in log_tail(out, "recorder", 5)
