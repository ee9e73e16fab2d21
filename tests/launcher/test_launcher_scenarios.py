"""Scenario timelines, --push / --terrain parsing, what the launcher sends when."""

from __future__ import annotations

import argparse
import math

import pytest

from quickster_hil import channels, config, scenarios
from quickster_hil.config import ConfigError
from quickster_hil.launcher import EVENT_LEAD_S, RESEND_PERIOD_S, Dispatcher


def test_stand_holds_still_and_measures_the_second_half():
    s = scenarios.build("stand", duration_s=4.0)
    assert [seg.walk for seg in s.timeline] == [False]
    assert s.steady_window_s == (2.0, 4.0)
    assert (s.commanded.vx, s.commanded.vy, s.commanded.yaw_rate) == (0.0, 0.0, 0.0)


def test_walk_stands_one_second_then_walks_at_the_commanded_speed():
    s = scenarios.build("walk", duration_s=12.0, vx=0.5, vy=-0.1, yaw_rate=0.2, step_width=0.3)
    stand, walk = s.timeline
    assert (stand.t_s, stand.walk) == (0.0, False)
    assert (walk.t_s, walk.walk, walk.vx, walk.vy, walk.yaw_rate, walk.step_width) == (1.0, True, 0.5, -0.1, 0.2, 0.3)
    assert s.steady_window_s == (6.0, 12.0)
    assert s.commanded == walk


def test_demo_tour_visits_every_gait_and_ends_standing():
    s = scenarios.build("demo")
    timeline = s.timeline
    assert 30.0 <= s.duration_s <= 40.0
    assert timeline[0].walk is False and timeline[-1].walk is False
    walking = [seg for seg in timeline if seg.walk]
    assert any(seg.vx > 0 and seg.yaw_rate == 0 for seg in walking)  # forward
    assert any(seg.yaw_rate != 0 for seg in walking)  # turn
    assert any(seg.vy != 0 and seg.vx == 0 for seg in walking)  # side step
    assert any(seg.vx < 0 for seg in walking)  # back
    assert s.commanded.vx > 0 and s.commanded.yaw_rate == 0.0


def test_speed_options_only_apply_to_walk():
    with pytest.raises(ConfigError, match="only apply to the 'walk'"):
        scenarios.build("stand", vx=0.3)


def test_a_steady_window_past_the_end_is_rejected_with_the_key_named():
    with pytest.raises(ConfigError, match="steady_window_s"):
        scenarios.build("demo", duration_s=4.0)


def test_events_after_the_end_are_rejected():
    with pytest.raises(ConfigError, match="pushes"):
        scenarios.build("stand", duration_s=2.0, pushes=(scenarios.Push(2.5, 100, 0, 0.1),))


def test_scenario_round_trips_through_toml(tmp_path):
    s = scenarios.build("demo", pushes=(scenarios.parse_push("3,150,90,0.1"),),
                        terrain=(scenarios.parse_terrain("20,0.05"),))
    path = tmp_path / "scenario.toml"
    path.write_text(config.dump_toml(s))
    assert scenarios.build(str(path)) == s
    assert scenarios.build(str(path), duration_s=30.0).duration_s == 30.0


def test_unknown_scenario_names_the_built_ins():
    with pytest.raises(ConfigError, match="stand, walk, demo"):
        scenarios.build("jog")


def test_parse_push():
    push = scenarios.parse_push("3.5,150,-90,0.2")
    assert (push.t_s, push.force_n, push.direction_deg, push.duration_s) == (3.5, 150.0, -90.0, 0.2)


@pytest.mark.parametrize("text, message", [
    ("3,150,90", "3 values instead of 4"),
    ("3,150,90,0.1,7", "5 values instead of 4"),
    ("3,lots,90,0.1", "FORCE_N = 'lots' is not a number"),
    ("3,150,nan,0.1", "DIRECTION_DEG must be finite"),
    ("3,-150,90,0.1", "force_n' must be > 0"),
    ("3,150,90,0", "duration_s' must be > 0"),
    ("-1,150,90,0.1", "t_s' must be >= 0"),
])
def test_parse_push_errors_say_what_is_wrong(text, message):
    with pytest.raises(argparse.ArgumentTypeError) as info:
        scenarios.parse_push(text)
    assert message in str(info.value)
    assert "T,FORCE_N,DIRECTION_DEG,DURATION_S" in str(info.value) or "--push" in str(info.value)


def test_bad_push_on_the_command_line_is_an_argparse_error(capsys):
    from quickster_hil.cli import main
    with pytest.raises(SystemExit) as info:
        main(["run", "stand", "--out", "/nonexistent", "--push", "3,150"])
    assert info.value.code == 2
    assert "argument --push" in capsys.readouterr().err


def test_push_direction_is_relative_to_the_heading():
    push = scenarios.Push(1.0, 100.0, 90.0, 0.1)  # to the left
    msg = scenarios.push_disturbance(push, heading_rad=math.radians(30))
    assert msg.utime == 1_000_000 and msg.kind == msg.KIND_WRENCH and msg.body == ""
    assert msg.force_in_world == pytest.approx([100 * math.cos(math.radians(120)), 100 * math.sin(math.radians(120)), 0.0])
    assert msg.duration == 0.1


class RecordingBus:
    def __init__(self):
        self.sent = []

    def publish(self, channel, msg):
        self.sent.append((channel, msg))

    def of(self, channel):
        return [m for ch, m in self.sent if ch == channel]


def test_commands_are_sent_ahead_with_their_start_time_and_repeated():
    scenario = scenarios.build("walk", duration_s=4.0, vx=0.4)
    bus, lead = RecordingBus(), scenarios.command_lead_s(scenario.timeline)
    dispatcher = Dispatcher(bus, scenario)
    for k in range(0, 2001):  # 2 s of 1 kHz sim time
        dispatcher.update(k * 1e-3, 0.0, 0.0)
    sent = bus.of(channels.WALKING_COMMAND)
    first_walk = next(i for i, m in enumerate(sent) if m.walk)
    assert all(m.utime == 0 and not m.walk for m in sent[:first_walk])
    assert all(m.utime == 1_000_000 and m.vx == 0.4 for m in sent[first_walk:])
    # the walk command went out `lead` before its start, then every RESEND_PERIOD_S
    assert len(sent[first_walk:]) == pytest.approx((2.0 - (1.0 - lead)) / RESEND_PERIOD_S, abs=1.5)
    assert len(sent[:first_walk]) == pytest.approx((1.0 - lead) / RESEND_PERIOD_S, abs=1.5)


def test_no_segment_is_skipped_even_when_short():
    timeline = [scenarios.CommandSegment(0.0), scenarios.CommandSegment(1.0, True, 0.3),
                scenarios.CommandSegment(1.2, True, 0.0, 0.1), scenarios.CommandSegment(1.3)]
    lead = scenarios.command_lead_s(timeline)
    seen = {scenarios.command_to_send(timeline, k * 1e-3, lead).t_s for k in range(2000)}
    assert seen == {0.0, 1.0, 1.2, 1.3}


def test_a_push_is_sent_once_ahead_with_the_heading_predicted_for_its_start():
    scenario = scenarios.build("stand", duration_s=5.0, pushes=(scenarios.Push(2.0, 100.0, 0.0, 0.1),))
    bus = RecordingBus()
    dispatcher = Dispatcher(bus, scenario)
    dispatcher.update(None, 0.0, 0.0)
    assert not bus.of(channels.SIM_DISTURBANCE)  # no heading yet, no push
    sent_at = []
    for k in range(3000):
        t = k * 1e-3
        dispatcher.update(t, 0.5 * t, 0.5)  # turning at 0.5 rad/s
        sent_at += [t] * (len(bus.of(channels.SIM_DISTURBANCE)) - len(sent_at))
    (push,) = bus.of(channels.SIM_DISTURBANCE)
    assert sent_at == [pytest.approx(2.0 - EVENT_LEAD_S, abs=2e-3)]
    assert push.utime == 2_000_000
    assert math.atan2(push.force_in_world[1], push.force_in_world[0]) == pytest.approx(1.0, abs=1e-6)
    assert dispatcher.push_angles_rad == {2.0: pytest.approx(1.0, abs=1e-6)}


def test_terrain_changes_are_scheduled_by_sim_time():
    scenario = scenarios.build("stand", duration_s=5.0, terrain=(scenarios.parse_terrain("1.0,0.04"),))
    bus = RecordingBus()
    dispatcher = Dispatcher(bus, scenario)
    for k in range(1500):
        dispatcher.update(k * 1e-3, 0.0, 0.0)
    (msg,) = bus.of(channels.SIM_DISTURBANCE)
    assert (msg.kind, msg.utime, msg.terrain_height) == (msg.KIND_TERRAIN, 1_000_000, 0.04)
