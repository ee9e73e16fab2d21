"""Fuzz: a 20 s walk at 0.5 m/s on the estimator of the full stack (real processes, real LCM, own
port) while a fuzzer sends 700 bad messages per second of sim time for 15 s over every subscribed
channel: byte-flipped copies of the run's first real messages (they decode, with a utime from the
start and wrong floats), exact replays of earlier real messages, truncations, random bytes, wrong
fingerprints, and NaN / absurd / mis-sized messages from a buggy sender of its own.

No process dies, the robot does not fall and walks at the commanded speed, the controller never
leaves ARMED, and every bad message is counted by its reason by every process that reads its
channel (final heartbeats) and by the launcher; nothing corrupted reaches summary.json.
"""

from __future__ import annotations

import json
import math

import pytest

from controller.messages import CONTROLLER_ARM
from fuzzer import CHANNELS, INTEGRITY, STRUCTURAL, Fuzzer
from helpers.procs import fresh_url, stop
from quickster_hil import channels
from quickster_hil.integrity import Reason
from quickster_hil.robot import load_robot
from safety_support import decoded, events, final_heartbeats, launch, log_tail, run_argv

pytestmark = pytest.mark.integration

DURATION_S, FUZZ_FROM_S, FUZZ_TO_S, RATE = 20.0, 3.0, 18.0, 700  # s, s, s, messages per s of sim time
TOTAL = int(RATE * (FUZZ_TO_S - FUZZ_FROM_S))
FUZZ_REASONS = (Reason.MALFORMED, Reason.CRC, Reason.INVALID, Reason.REPLAY, Reason.FOREIGN)
READERS = {  # process -> the channels it subscribes to and validates
    "sim": (channels.JOINT_COMMAND, channels.SIM_DISTURBANCE),
    "estimator": (channels.ROBOT_STATE,),
    "controller": (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.STATE_ESTIMATE, channels.WALKING_COMMAND,
                   CONTROLLER_ARM, channels.HEARTBEAT),
}
LAUNCHER_OWN_ONLY = (channels.SIM_TRUTH, channels.STATE_ESTIMATE, channels.CONTROLLER_STATUS)  # believes its children
RECORDER_GATED = (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.STATE_ESTIMATE, channels.CONTROLLER_STATUS,
                  channels.JOINT_COMMAND)  # one stream each: a second sender is counted, not drawn


@pytest.fixture(scope="module")
def fuzzed_walk(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    url, out = fresh_url(), tmp / "run"
    names = load_robot().config.joint_names
    fuzz = Fuzzer(url, names, TOTAL, t_start=FUZZ_FROM_S, t_end=FUZZ_TO_S, seed=7,
                  kinds=STRUCTURAL + INTEGRITY + ("semantic",))
    proc = launch(run_argv(url, out, "walk", "--vx", "0.5", "--duration", str(DURATION_S)), tmp / "launcher.log")
    try:
        fuzz.run_while(lambda: proc.poll() is None, timeout_s=1500.0)
        code = proc.wait(timeout=5)
    finally:
        stop(proc)
    return code, json.loads((out / "summary.json").read_text()), out, fuzz, tmp


def fuzz_counts(reported: dict[str, int]) -> dict[str, int]:
    """The reasons a fuzz message can be counted under (normal traffic adds repeats)."""
    return {r: n for r, n in reported.items() if r in FUZZ_REASONS and n}


def rejections_of(beat) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for ch, reason, n in zip(beat.rejection_channel, beat.rejection_reason, beat.rejection_count):
        out.setdefault(ch, {})[reason] = n
    return out


def test_the_walk_goes_on_untouched(fuzzed_walk, record_property):
    code, s, out, fuzz, tmp = fuzzed_walk
    record_property("measured", f"{sum(fuzz.sent.values())} bad messages: fell={s['fell']}, achieved vx "
                                f"{s['achieved']['vx']:.3f} vy {s['achieved']['vy']:.3f} yaw {s['achieved']['yaw_rate']:.3f}, "
                                f"steps {s['steps']}, controller {[c['state'] for c in s['controller_safety']]}")
    assert code == 0, (tmp / "launcher.log").read_text()[-3000:]
    assert sum(fuzz.sent.values()) == TOTAL and all(fuzz.sent_on(ch) >= TOTAL // len(CHANNELS) for ch in CHANNELS)
    assert s["outcome"] == "completed" and s["fell"] is False, s["fall_time_s"]
    assert s["achieved"]["vx"] == pytest.approx(0.5, abs=0.05), s["achieved"]
    assert abs(s["achieved"]["vy"]) <= 0.05 and abs(s["achieved"]["yaw_rate"]) <= 0.05, s["achieved"]
    assert s["clean_shutdown"] is True, {n: (p["exit"], p["stopped_by"]) for n, p in s["processes"].items()}
    assert [e for e in s["process_events"] if e["event"] == "died"] == []
    assert {c["state"] for c in s["controller_safety"]} == {"armed"}, log_tail(out, "controller")
    for name in ("sim", "estimator", "controller", "recorder"):
        assert "Traceback" not in log_tail(out, name, 100000), name


def test_nothing_corrupted_reaches_the_summary(fuzzed_walk):
    _, s, _, _, _ = fuzzed_walk

    def numbers(value):
        if isinstance(value, dict):
            for v in value.values():
                yield from numbers(v)
        elif isinstance(value, list):
            for v in value:
                yield from numbers(v)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            yield value
    assert all(math.isfinite(v) for v in numbers(s))
    assert 20 <= s["steps"] <= 40  # ~0.58 s steps over ~17 s of walking
    assert all(0.0 <= c["t_s"] <= DURATION_S for c in s["controller_safety"])
    assert s["sim_time_s"] == pytest.approx(DURATION_S, abs=0.01)
    assert s["estimator_error"]["position_rms_m"] < 0.1 and s["estimator_error"]["velocity_rms_mps"] < 0.1
    assert max(t["max"] for t in s["timing_ms"].values() if t["max"] is not None) < 1000.0


def test_every_bad_message_is_counted_by_its_reason(fuzzed_walk):
    _, s, out, fuzz, _ = fuzzed_walk
    beats = final_heartbeats(events(out / "log.lcm"))
    for process, read in READERS.items():
        assert beats[process].status == "exiting", (process, beats[process].status)
        reported = rejections_of(beats[process])
        for ch in read:
            assert fuzz_counts(reported.get(ch, {})) == fuzz.expected(ch), (process, ch)
        assert s["rejected"][process] == reported
    recorder = rejections_of(beats["recorder"])
    for ch in channels.TYPES:
        expected = fuzz.expected(ch)
        if ch not in RECORDER_GATED:
            expected.pop(Reason.INVALID, None)  # drawn: the recorder records what was on the bus
        else:
            expected[Reason.FOREIGN] = expected.pop(Reason.INVALID, 0)
        assert fuzz_counts(recorder.get(ch, {})) == {r: n for r, n in expected.items() if n}, ch
    launcher = s["rejected"]["launcher"]
    for ch in LAUNCHER_OWN_ONLY + (channels.HEARTBEAT,):
        assert fuzz_counts(launcher.get(ch, {})) == fuzz.expected(ch, ch in LAUNCHER_OWN_ONLY), ch
    for ch in CHANNELS:  # summary.json `messages`: the sum over the processes' final heartbeats
        expected = sum(dict(zip(b.channel, b.decode_errors)).get(ch, 0) for b in beats.values())
        assert s["messages"][ch]["decode_errors"] == expected, ch


def test_a_clean_shutdown_leaves_a_whole_log_and_recording(fuzzed_walk):
    """SIGINT: the controller's last commands are damping, the log and the recording are whole."""
    _, _, out, _, _ = fuzzed_walk
    log = events(out / "log.lcm")  # readable to the end
    names = load_robot().config.joint_names
    commands = [c for c in decoded(log, channels.JOINT_COMMAND) if c.num_joints == len(names)]
    assert {c.mode for c in commands[-20:]} == {commands[-1].MODE_DAMPING}
    assert "sent damping for 50 cycles" in log_tail(out, "controller", 40)
    assert (out / "recording.rrd").stat().st_size > 100_000
    assert "wrote" in log_tail(out, "recorder", 5)
