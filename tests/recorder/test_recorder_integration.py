"""The recorder process against real LCM: lcm-logger, the recorder and a publisher process of
every channel at 1 kHz of utime, on a fresh port. Checks no loss over 60 s of sim time, that the
rebuild from the log matches the live recording, and that Ctrl-C mid-stream leaves readable files."""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import lcm
import numpy as np
import pytest

import lcmtypes

from helpers.procs import fresh_url, quickster, started, stop
from quickster_hil import channels
from quickster_hil.recorder import paths as P
from quickster_hil.recorder.log_analysis import channel_counts, read_events
from quickster_hil.recorder.rebuild import rebuild
from rrd_contents import blueprint_views, rerun_cli, scalars, static_entities, temporal_rows
from synthetic_stream import PROCESSES, UNKNOWN_CHANNEL

# exclusive: 15 000 messages/s through lcm-logger and the recorder, measured without a second stack
# on the other core; one xdist group: the module fixture runs once.
pytestmark = [pytest.mark.integration, pytest.mark.exclusive, pytest.mark.xdist_group("recorder_live")]
PUBLISHER = Path(__file__).resolve().parent / "synthetic_publisher.py"
PROBE = "RECORDER_TEST_PROBE"
SIM_SECONDS, SPEED, BAD, UNKNOWN = 60.0, 3.0, 10, 5


def lcm_logger_argv(url: str, path: Path) -> list[str]:
    binary = shutil.which("lcm-logger") or str(Path(sys.executable).parent / "lcm-logger")
    return [binary, f"--lcm-url={url}&recv_buf_size=4194304", "--force", "--quiet", str(path)]


class BusWatch:
    """Our own subscriber: the recorder's heartbeats (its converted counts)."""

    def __init__(self, url: str):
        self.lc = lcm.LCM(url)
        self.recorder: dict[str, int] = {}
        self.lc.subscribe(channels.HEARTBEAT, self._on_heartbeat)

    def _on_heartbeat(self, _channel: str, data: bytes) -> None:
        msg = lcmtypes.heartbeat_t.decode(data)
        if msg.process == "recorder":
            self.recorder = {c: r + e for c, r, e in zip(msg.channel, msg.received, msg.decode_errors)}

    def wait(self, predicate, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise TimeoutError(f"timed out waiting for {what}; recorder reports {self.recorder}")
            self.lc.handle_timeout(50)


def wait_until_both_listen(url: str, watch: BusWatch, log: Path) -> None:
    """Publish probes until lcm-logger has written one and the recorder has converted one."""
    deadline = time.monotonic() + 30
    while not (watch.recorder.get(PROBE) and log.exists() and PROBE in channel_counts(read_events(log))):
        assert time.monotonic() < deadline, "lcm-logger or the recorder never started listening"
        watch.lc.publish(PROBE, b"probe")
        watch.lc.handle_timeout(100)


@dataclass
class Session:
    folder: Path
    sent: dict[str, int]
    recorder_rc: int
    logger_rc: int


def publisher_argv(url: str, seconds: float, speed: float) -> list[str]:
    return [sys.executable, str(PUBLISHER), "--lcm-url", url, "--duration-s", str(seconds),
            "--speed", str(speed), "--bad", str(BAD), "--unknown", str(UNKNOWN)]


def recorder_argv(url: str, folder: Path) -> list[str]:
    config = folder / "resolved_config.toml"
    config.write_text('scenario = "synthetic"\n')
    return quickster("recorder", "--lcm-url", url, "--out", str(folder / "recording.rrd"),
                     "--lcm-log", str(folder / "recorder_log.lcm"), "--config-file", str(config))


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Session:
    folder, url = tmp_path_factory.mktemp("live"), fresh_url()
    watch = BusWatch(url)
    with started(lcm_logger_argv(url, folder / "log.lcm"), folder / "logger.out") as logger, \
            started(recorder_argv(url, folder), folder / "recorder.out") as recorder:
        wait_until_both_listen(url, watch, folder / "log.lcm")
        with started(publisher_argv(url, SIM_SECONDS, SPEED), folder / "publisher.out") as publisher:
            publisher.wait(timeout=SIM_SECONDS / SPEED * 4 + 60)
        sent = json.loads((folder / "publisher.out").read_text().splitlines()[-1])["sent"]
        sent[channels.ROBOT_STATE] += sent.pop("ROBOT_STATE (bad)")
        expected = {c: n for c, n in sent.items() if c != channels.HEARTBEAT}  # + the recorder's own
        watch.wait(lambda: all(watch.recorder.get(c, 0) >= n for c, n in expected.items()), 180,
                   "the recorder to catch up")
        time.sleep(1.0)  # lcm-logger flushes every 100 ms
        logger_rc = stop(logger, grace_s=10)  # first: then it cannot hold a message the recorder has not
        recorder_rc = stop(recorder, grace_s=60)
    return Session(folder, sent, recorder_rc, logger_rc)


def rrd_messages(path: Path) -> Counter:
    """Messages per channel recorded in a .rrd: good (count rows) + undecodable (error rows)."""
    rows, out = temporal_rows(path), Counter()
    for entity, n in rows.items():
        for prefix in (P.BUS_COUNT, P.BUS_DECODE_ERRORS, P.BUS_UNKNOWN):
            if entity.startswith(prefix + "/"):
                out[entity[len(prefix) + 1:].replace("\\", "")] += n
    return out


def log_messages(path: Path) -> Counter:
    """Events per channel in an LCM log (decodable or not: the .rrd counts both)."""
    return Counter(channel for channel, _, _ in read_events(path))


def test_processes_exit_cleanly_and_files_verify(session):
    assert session.recorder_rc == 0, (session.folder / "recorder.out").read_text()
    assert session.logger_rc == 0
    result = rerun_cli("rrd", "verify", str(session.folder / "recording.rrd"))
    assert result.returncode == 0, result.stderr


def heartbeats_by_process(log: Path) -> Counter:
    return Counter(lcmtypes.heartbeat_t.decode(data).process for channel, data, _ in read_events(log)
                   if channel == channels.HEARTBEAT)


def test_no_message_is_lost(session):
    recorded = rrd_messages(session.folder / "recording.rrd")
    assert session.sent[channels.ROBOT_STATE] == SIM_SECONDS * 1000 + BAD
    assert session.sent[UNKNOWN_CHANNEL] == UNKNOWN
    for channel, n in session.sent.items():
        if channel != channels.HEARTBEAT:
            assert recorded[channel] == n, channel  # every message the publisher sent is in the .rrd
    assert temporal_rows(session.folder / "recording.rrd")[P.channel_decode_errors(channels.ROBOT_STATE)] == BAD
    archive = log_messages(session.folder / "recorder_log.lcm")
    assert recorded == archive  # per channel, the .rrd holds exactly what the recorder's log holds
    heartbeats = heartbeats_by_process(session.folder / "recorder_log.lcm")
    assert sum(heartbeats[p] for p in PROCESSES) == session.sent[channels.HEARTBEAT]
    assert heartbeats["recorder"] == recorded[channels.HEARTBEAT] - session.sent[channels.HEARTBEAT] > 0
    # lcm-logger keeps at most 30 unhandled messages per subscription (LCM's default queue) and
    # drops the rest under CPU load: it must never hold a message the recorder missed.
    logger = log_messages(session.folder / "log.lcm")
    print(f"lcm-logger dropped {sum(session.sent.values()) - sum(logger[c] for c in session.sent)} of "
          f"{sum(session.sent.values())} messages")
    for channel in session.sent:
        assert logger[channel] <= recorded[channel], channel


def test_recording_has_every_element(session):
    rows = temporal_rows(session.folder / "recording.rrd")
    required = [P.robot_shapes("truth", "boxes"), P.robot_shapes("estimate", "capsules"), P.CONTACT_FORCES,
                P.FOOTSTEPS_PLANNED, P.FOOTSTEPS_ACTUAL, P.FOOTSTEP_TARGET, P.SWING_TARGET, P.COM_TRUTH, P.COP_MEASURED,
                P.velocity("vx", "commanded"), P.velocity("vx", "estimated"), P.velocity("vx", "true"),
                P.alip("L_y", "predicted"), f"{P.LEG_LENGTH}/length", P.STATE_FSM, P.STATE_SUPPORT,
                f"{P.QP}/solve_time_ms", f"{P.TIMING}/estimator_tick_ms", f"{P.ESTIMATOR}/covariance",
                P.reported("received", "recorder"), P.EVENT_DISTURBANCE, P.EVENT_HEARTBEAT,
                P.joint("tau_measured", "right_leg")]
    assert [p for p in required if not rows[p]] == []
    assert rows[P.robot_shapes("truth", "boxes")] <= SIM_SECONDS * 60 + 1
    live = session.folder / "recording.rrd"
    assert P.config_document("resolved_config.toml") in static_entities(live)
    assert ("3D", "Robot (estimate solid, truth wireframe)", P.WORLD) in blueprint_views(live)


def test_rebuild_from_the_log_matches_the_live_recording(session):
    """60 s: equal rows per entity and equal values of the per-message series. (`rerun rrd
    compare` on these 140 MB files takes ~50 s here; the Ctrl-C test below runs it on a short one.)"""
    folder = session.folder
    rebuild(folder / "recorder_log.lcm", folder / "rebuilt.rrd", config_files=[folder / "resolved_config.toml"])
    live, rebuilt = folder / "recording.rrd", folder / "rebuilt.rrd"
    assert temporal_rows(live) == temporal_rows(rebuilt)
    for entity in (P.channel_count(channels.ROBOT_STATE), P.velocity("vx", "true"), f"{P.QP}/solve_time_ms"):
        t_live, v_live = scalars(live, entity)
        t_rebuilt, v_rebuilt = scalars(rebuilt, entity)
        assert np.array_equal(t_live, t_rebuilt) and np.array_equal(v_live, v_rebuilt), entity


def test_ctrl_c_mid_stream_leaves_readable_files(tmp_path):
    url = fresh_url()
    watch = BusWatch(url)
    with started(lcm_logger_argv(url, tmp_path / "log.lcm"), tmp_path / "logger.out") as logger, \
            started(recorder_argv(url, tmp_path), tmp_path / "recorder.out") as recorder:
        wait_until_both_listen(url, watch, tmp_path / "log.lcm")
        with started(publisher_argv(url, 30.0, 1.0), tmp_path / "publisher.out") as publisher:
            watch.wait(lambda: watch.recorder.get(channels.ROBOT_STATE, 0) > 2000, 60, "2 s of stream")
            assert stop(recorder, grace_s=30) == 0  # SIGINT while messages keep arriving
            assert stop(logger, grace_s=10) == 0
            assert publisher.poll() is None  # the stream was still running
    assert rerun_cli("rrd", "verify", str(tmp_path / "recording.rrd")).returncode == 0
    recorded = rrd_messages(tmp_path / "recording.rrd")
    assert 2000 < recorded[channels.ROBOT_STATE] < 30_000
    assert recorded == log_messages(tmp_path / "recorder_log.lcm")
    assert log_messages(tmp_path / "log.lcm")[channels.ROBOT_STATE] > 2000  # lcm-logger's log reads too
    # The rebuild from the recorder's log is the same recording. --unordered: static rows pass
    # through the SDK's batcher thread, so their place in the file differs between runs; every
    # temporal chunk is cut at the same stream-defined flush points.
    rebuild(tmp_path / "recorder_log.lcm", tmp_path / "rebuilt.rrd", config_files=[tmp_path / "resolved_config.toml"])
    result = rerun_cli("rrd", "compare", "--unordered", str(tmp_path / "recording.rrd"), str(tmp_path / "rebuilt.rrd"))
    assert result.returncode == 0, result.stderr[-3000:]
