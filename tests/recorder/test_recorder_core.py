"""The conversion core on a synthetic run of every channel: decoding, counting, time, entity
paths and what each element shows, read back from the written .rrd with the Rerun SDK."""

from __future__ import annotations

import numpy as np
import pytest

from quickster_hil import channels
from quickster_hil.integrity import Sealer
from quickster_hil.recorder import paths as P
from quickster_hil.recorder.core import Converter
from quickster_hil.recorder.output import close_recording, open_recording
from rrd_contents import (blueprint_views, chunk_counts, column, rerun_cli, scalar_rows, scalars, static_entities,
                          static_values, temporal_rows, texts)
from synthetic_stream import SEALER, STEP_TIME, VX, SyntheticRun, joint_names, steps_after

RUN = SyntheticRun(duration_s=4.0, walk_start_s=1.0, push_at_s=2.0, fall_at_s=3.5)
TRUNCATED = "truncated"
MALFORMED = {  # channel -> bad payloads fed after the run
    channels.ROBOT_STATE: [b"", b"\x00" * 7, b"not lcm at all"],
    channels.CONTROLLER_STATUS: [TRUNCATED],
    channels.HEARTBEAT: [b"\xff" * 40],
}
UNKNOWN = {"SOMEONE_ELSES_CHANNEL": 3}
LIMBS = ("left_leg", "right_leg", "spine", "left_arm", "right_arm")


def bad_payloads(channel: str, events) -> list[bytes]:
    good = next(data for ch, data in events if ch == channel)
    return [good[: len(good) // 2] if p == TRUNCATED else p for p in MALFORMED[channel]]


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("core") / "synthetic.rrd"
    sealer = Sealer()
    events = [(ch, sealer.encode(ch, msg)) for k in range(RUN.num_ticks) for ch, msg in RUN.messages(k)]
    rec = open_recording(out)
    converter = Converter(rec)
    for i, (channel, data) in enumerate(events):
        converter.feed(channel, data, receive_time=i * 1e-5)
    for channel in MALFORMED:
        for payload in bad_payloads(channel, events):
            converter.feed(channel, payload, receive_time=1.0)
    for channel, n in UNKNOWN.items():
        for _ in range(n):
            converter.feed(channel, b"opaque", receive_time=1.0)
    converter.close()
    close_recording(rec)
    return out, converter


def test_every_message_is_counted_and_bad_ones_skipped(recording):
    out, converter = recording
    expected = RUN.message_counts()
    counts = converter.counts()
    for channel, n in expected.items():
        assert counts[channel] == {"count": n, "decode_errors": len(MALFORMED.get(channel, []))}, channel
    assert counts["SOMEONE_ELSES_CHANNEL"]["count"] == 3
    rows = temporal_rows(out)
    for channel, n in expected.items():
        assert rows[P.channel_count(channel)] == n, channel  # one row per good message
    for channel, bad in MALFORMED.items():
        assert rows[P.channel_decode_errors(channel)] == len(bad)
        _, values = scalars(out, P.channel_decode_errors(channel))
        assert values[-1] == len(bad)
    assert rows[P.unknown_channel_count("SOMEONE_ELSES_CHANNEL")] == 3
    warnings = [text for _, text in texts(out, P.EVENT_BUS)]
    assert any(w.startswith("ROBOT_STATE: message #1 not drawn (") for w in warnings)
    rejected = converter.stats[channels.ROBOT_STATE].rejected
    assert sum(rejected.values()) == len(MALFORMED[channels.ROBOT_STATE]) and set(rejected) <= {"crc", "malformed"}
    assert any("unknown channel SOMEONE_ELSES_CHANNEL" in w for w in warnings)


def test_unset_messages_of_every_channel_are_recorded_without_errors(tmp_path):
    """Default-constructed messages (zeros, empty strings, zero quaternions: e.g. a controller
    that does not fill CONTROLLER_STATUS yet) are counted and logged, and nothing fails."""
    config = tmp_path / "run.toml"
    config.write_text("[controller]\nlam = 0.0\n")
    rec = open_recording(tmp_path / "unset.rrd")
    converter = Converter(rec)
    converter.log_config_file(config)
    for k in range(3):
        for channel, msg_type in channels.TYPES.items():
            msg = msg_type()
            msg.utime = 1000 * (k + 1)
            converter.feed(channel, SEALER.encode(channel, msg), receive_time=0.0)
    converter.close()
    close_recording(rec)
    assert {c: n["count"] for c, n in converter.counts().items()} == {c: 3 for c in channels.TYPES}
    assert texts(tmp_path / "unset.rrd", P.EVENT_BUS) == []  # no "message not drawn" warnings
    rows = temporal_rows(tmp_path / "unset.rrd")
    assert rows[f"{P.QP}/status"] == 3 and rows[P.alip("x", "predicted")] == 3
    assert rows[P.robot_shapes("estimate", "boxes")] == 0  # no orientation, nothing drawn
    (document,) = static_values(tmp_path / "unset.rrd", P.config_document("run.toml"), "TextDocument:text")
    assert "lam = 0.0" in document[0]


def test_rerun_verifies_the_file(recording):
    result = rerun_cli("rrd", "verify", str(recording[0]))
    assert result.returncode == 0, result.stderr


def test_time_comes_from_utime(recording):
    out, _ = recording
    t, values = scalars(out, P.channel_count(channels.ROBOT_STATE))
    assert np.allclose(t, [RUN.utime(k) * 1e-6 for k in range(RUN.num_ticks)])
    assert np.array_equal(values, np.arange(1, RUN.num_ticks + 1))
    # SIM_DISTURBANCE has utime 0 ("at once"): placed at the bus time when it arrived.
    (t_push, text), = [e for e in texts(out, P.EVENT_DISTURBANCE) if e[1].startswith("push")]
    assert t_push == pytest.approx(RUN.utime(RUN.push_tick() - 1) * 1e-6)
    assert text == "push: 150 N toward 90 deg for 0.10 s on pelvis"


ELEMENT_PATHS = [
    P.FLOOR, P.COM_TRUTH, P.COM_CONTROLLER, P.COP_DESIRED, P.COP_MEASURED, P.CONTACT_FORCES,
    P.FOOTSTEP_TARGET, P.FOOTSTEPS_PLANNED, P.FOOTSTEPS_ACTUAL, P.SWING_TARGET, P.PENDULUM_BASE, P.DISTURBANCE,
    *[P.robot_shapes(v, k) for v in P.ROBOT_VARIANTS for k in P.SHAPE_KINDS],
    *[P.robot_base(v) for v in P.ROBOT_VARIANTS],
    *[P.velocity(a, s) for a in P.VELOCITY_AXES for s in P.VELOCITY_SOURCES],
    *[P.alip(a, w) for a in P.ALIP_AXES for w in ("current", "predicted")],
    f"{P.LEG_LENGTH}/length", P.STATE_LEG_PHASE, P.STATE_FSM, P.STATE_SAFETY, P.STATE_SUPPORT,
    f"{P.GAIT}/support_side", f"{P.GAIT}/step_count",
    f"{P.QP}/status", f"{P.QP}/iterations", f"{P.QP}/solve_time_ms",
    f"{P.TIMING}/controller_tick_ms", f"{P.TIMING}/estimator_tick_ms",
    f"{P.ESTIMATOR}/covariance", f"{P.ESTIMATOR}/innovation", f"{P.CONTACT}/fz/left", f"{P.IMU}/gyro",
    P.reported("received", "controller"), P.reported("decode_errors", "sim"),
    P.EVENT_GAIT, P.EVENT_SAFETY, P.EVENT_HEARTBEAT, P.EVENT_DISTURBANCE, P.EVENT_FALL, P.EVENT_COMMAND,
    *[P.joint(q, limb) for q in P.JOINT_QUANTITIES for limb in LIMBS],
]


def test_every_element_has_its_entity(recording):
    out, _ = recording
    present = set(temporal_rows(out)) | static_entities(out)
    missing = [p for p in ELEMENT_PATHS if p not in present]
    assert not missing
    assert P.config_document("robot_nadia_like.toml") in static_entities(out)
    assert {p for p in present if p.startswith(f"{P.JOINTS}/q/")} == {P.joint("q", limb) for limb in LIMBS}


def test_joint_series_are_named_per_joint(recording):
    out, _ = recording
    names = []
    for limb in LIMBS:
        (legend,) = static_values(out, P.joint("tau_measured", limb), "SeriesLines:names")
        names += legend
        t, rows = scalar_rows(out, P.joint("tau_measured", limb))
        assert rows.shape == (RUN.num_ticks, len(legend))
    assert sorted(names) == sorted(joint_names())
    t, rows = scalar_rows(out, P.joint("tau_measured", "left_leg"))
    knee = static_values(out, P.joint("tau_measured", "left_leg"), "SeriesLines:names")[0].index("left_knee")
    j = joint_names().index("left_knee")
    assert np.allclose(rows[:, knee], 10.0 * np.sin(2 * np.pi * t + j))  # the synthetic torque


def test_scalars_are_batched_not_logged_per_tick(recording):
    out, _ = recording
    knee = P.joint("q", "left_leg")
    assert temporal_rows(out)[knee] == RUN.num_ticks
    assert chunk_counts(out)[knee] <= RUN.duration_s / 1.0 + 2  # one chunk per flush (1 s of sim)


def test_3d_is_decimated_to_60_hz(recording):
    out, _ = recording
    rows = temporal_rows(out)
    for path in (P.robot_shapes("truth", "boxes"), P.robot_shapes("estimate", "capsules"), P.COP_MEASURED):
        assert RUN.duration_s * 55 <= rows[path] <= RUN.duration_s * 60 + 1, path


def test_speed_tracking_series(recording):
    out, _ = recording
    t, vx_true = scalars(out, P.velocity("vx", "true"))
    walking = (t > RUN.walk_start_s + 0.01) & (t < RUN.fall_at_s)
    assert np.allclose(vx_true[walking], VX)
    _, vx_est = scalars(out, P.velocity("vx", "estimated"))
    assert np.allclose(vx_est[walking], 0.98 * VX)
    _, vx_cmd = scalars(out, P.velocity("vx", "commanded"))
    assert np.allclose(vx_cmd[walking], VX)


def test_footsteps_at_every_landing(recording):
    out, _ = recording
    landings = steps_after(RUN.fall_at_s - RUN.walk_start_s)
    assert temporal_rows(out)[P.FOOTSTEPS_ACTUAL] == landings
    t, centers = column(out, P.FOOTSTEPS_ACTUAL, "Boxes3D:centers")
    assert len(centers[-1]) == landings  # the last row holds every foothold so far
    assert t[0] == pytest.approx(RUN.walk_start_s + 0.45 + 0.001, abs=1e-6)
    assert np.diff(t) == pytest.approx(STEP_TIME, abs=2e-3)


def test_events_tell_the_story(recording):
    out, _ = recording
    heartbeat = [text for _, text in texts(out, P.EVENT_HEARTBEAT)]
    assert "controller: ok -> damping: fall detected" in heartbeat
    (t_fall, fall), = texts(out, P.EVENT_FALL)
    assert fall.startswith("fall: base")
    assert RUN.fall_at_s < t_fall < RUN.fall_at_s + 0.5
    gait = [text for _, text in texts(out, P.EVENT_GAIT)]
    assert "fsm: stand -> walk" in gait and "fsm: walk -> fallen" in gait
    assert any(text.startswith("support: double -> left") for text in gait)
    assert "safety: armed -> damping" in [text for _, text in texts(out, P.EVENT_SAFETY)]


def test_blueprint_shows_robot_and_speed_tracking(recording):
    views = blueprint_views(recording[0])
    assert ("3D", "Robot (estimate solid, truth wireframe)", P.WORLD) in views
    origins = {origin for _, _, origin in views}
    assert {f"{P.VELOCITY}/{a}" for a in P.VELOCITY_AXES} <= origins
    assert {"TextLog", "StateTimeline", "TextDocument"} <= {cls for cls, _, _ in views}
    assert len(views) >= 20



def _estimate_error(tmp_path, swap: bool) -> tuple[np.ndarray, np.ndarray]:
    """The estimate-error plot of a short synthetic run whose SIM_TRUTH and STATE_ESTIMATE of
    each tick are fed in publishing order, or swapped (two publishers: either order happens)."""
    run = SyntheticRun(duration_s=0.3, walk_start_s=0.1, push_at_s=0.2, fall_at_s=10.0)
    out = tmp_path / f"swap_{swap}.rrd"
    rec = open_recording(out)
    converter = Converter(rec)
    for k in range(run.num_ticks):
        tick = run.messages(k)
        names = [ch for ch, _ in tick]
        i, j = names.index(channels.SIM_TRUTH), names.index(channels.STATE_ESTIMATE)
        if swap:
            tick[i], tick[j] = tick[j], tick[i]
        for channel, msg in tick:
            converter.feed(channel, SEALER.encode(channel, msg), receive_time=0.0)
    converter.close()
    close_recording(rec)
    return scalars(out, f"{P.ESTIMATOR}/error/velocity")


def test_the_estimate_error_does_not_depend_on_the_arrival_order(tmp_path):
    t_in_order, e_in_order = _estimate_error(tmp_path, swap=False)
    t_swapped, e_swapped = _estimate_error(tmp_path, swap=True)
    assert len(t_in_order) == round(0.3 / 1e-3)  # every tick once, whichever message came second
    np.testing.assert_array_equal(t_in_order, t_swapped)
    np.testing.assert_array_equal(e_in_order, e_swapped)
