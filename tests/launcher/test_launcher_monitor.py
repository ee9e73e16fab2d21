"""The bus monitor fed messages directly: fall detection and the run's end, heartbeats by pid."""

from __future__ import annotations

import math

import pytest

import lcmtypes
from quickster_hil import channels
from quickster_hil.monitor import FallCriteria, Monitor
from quickster_hil.robot import load_robot
from synthetic import STANDING_HEIGHT

NAMES = load_robot().config.joint_names


class HandlerBus:
    """Stands in for Bus: keeps the monitor's handlers so a test can call them."""

    def __init__(self):
        self.handlers = {}

    def subscribe(self, channel, handler, validate=None, publishers=None):
        self.handlers[channel] = (handler, validate)  # what a foreign publisher is: tested in test_integrity

    def deliver(self, channel, msg):
        handler, validate = self.handlers[channel]
        if validate is not None:
            validate(msg)
        handler(msg)


def truth(t: float, x: float = 0.0, z: float = STANDING_HEIGHT, heading: float = 0.0) -> lcmtypes.sim_truth_t:
    msg = lcmtypes.sim_truth_t()
    msg.utime = round(t * 1e6)
    msg.base_position_in_world = [x, 0.0, z]
    msg.base_quat_wxyz = [math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)]
    msg.num_joints, msg.joint_name = len(NAMES), list(NAMES)
    msg.q, msg.qd = [0.0] * len(NAMES), [0.0] * len(NAMES)
    return msg


def heartbeat(process: str, pid: int, errors: int = 0) -> lcmtypes.heartbeat_t:
    msg = lcmtypes.heartbeat_t()
    msg.process, msg.pid, msg.status = process, pid, "ok"
    msg.num_channels, msg.channel, msg.received, msg.decode_errors = 1, [channels.ROBOT_STATE], [10], [errors]
    return msg


def make_monitor(end_s: float = 5.0, grace_s: float = 0.5):
    bus = HandlerBus()
    return bus, Monitor(bus, FallCriteria.for_robot(STANDING_HEIGHT), end_s, grace_s)


def test_run_ends_at_the_duration_and_keeps_nothing_after_it():
    bus, m = make_monitor(end_s=1.0)
    for k in range(1500):
        bus.deliver(channels.SIM_TRUTH, truth(k * 1e-3, x=0.3 * k * 1e-3))
    assert m.finished and m.sim_time_s == pytest.approx(1.0)
    assert len(m.truth()) == 1001
    assert m.recent_speed() == pytest.approx(0.3)


def test_a_fall_ends_the_run_after_the_grace():
    bus, m = make_monitor(end_s=10.0, grace_s=0.5)
    for k in range(3000):
        t = k * 1e-3
        bus.deliver(channels.SIM_TRUTH, truth(t, z=STANDING_HEIGHT if t < 1.2 else 0.3))
        if m.finished:
            break
    assert m.fall_time_s == pytest.approx(1.2)
    assert m.sim_time_s == pytest.approx(1.7)


def test_freeze_drops_everything_newer():
    bus, m = make_monitor()
    bus.deliver(channels.SIM_TRUTH, truth(0.5))
    m.freeze()
    bus.deliver(channels.SIM_TRUTH, truth(0.6))
    assert m.truth_t == [0.5]


def test_heading_and_its_rate():
    bus, m = make_monitor()
    for k in range(500):
        bus.deliver(channels.SIM_TRUTH, truth(k * 1e-3, heading=3.1 + 0.4 * k * 1e-3))  # wraps past π
    heading, rate = m.heading()
    assert heading == pytest.approx(math.remainder(3.1 + 0.4 * 0.499, math.tau))
    assert rate == pytest.approx(0.4, rel=1e-6)


def test_heartbeats_are_kept_per_pid_and_strangers_are_found():
    bus, m = make_monitor()
    bus.deliver(channels.HEARTBEAT, heartbeat("sim", 100))
    bus.deliver(channels.HEARTBEAT, heartbeat("sim", 999, errors=4))  # another run's sim
    bus.deliver(channels.HEARTBEAT, heartbeat("sim", 100, errors=2))
    assert m.heartbeat("sim", 100).last.decode_errors == [2]
    m.our_pids.add(100)
    assert m.strangers() == [("sim", 999)]
    assert list(m.final_heartbeats({"sim": 100, "controller": 5})) == ["sim"]


def test_invalid_truth_is_refused_by_the_validator():
    bus, m = make_monitor()
    bad = truth(0.1)
    bad.base_position_in_world = [float("nan"), 0.0, 1.0]
    with pytest.raises(Exception, match="not finite"):
        bus.deliver(channels.SIM_TRUTH, bad)


def test_the_first_tick_repeated_while_waiting_for_a_controller_is_kept_once():
    bus, m = make_monitor()
    for _ in range(3):
        bus.deliver(channels.SIM_TRUTH, truth(0.0))
    waited = m.first_truth_wall
    bus.deliver(channels.SIM_TRUTH, truth(0.0))
    bus.deliver(channels.SIM_TRUTH, truth(0.001))
    assert m.truth_t == [0.0, 0.001]
    assert m.first_truth_wall > waited  # the wall clock of the run starts when the sim does


@pytest.mark.parametrize("end_s, fall_at_s", [(10.3, None), (20.0, 8.435)])
def test_the_run_ends_when_utime_rounds_just_short_of_the_end_time(end_s, fall_at_s):
    """10300000·1e-6 = 10.299999999999999 < 10.3, and a fall at 8.435 s plus 1 s of grace ends at
    9.435 s, where 9435000·1e-6 is short by the same rounding: both runs must still finish (they
    used to run on until the stall timeout and end as errors)."""
    bus, m = make_monitor(end_s=end_s, grace_s=1.0)
    for k in range(round(end_s * 1000) + 100):
        t = k * 1e-3
        bus.deliver(channels.SIM_TRUTH, truth(t, z=STANDING_HEIGHT if fall_at_s is None or t < fall_at_s else 0.3))
        if m.finished:
            break
    assert m.finished
    assert m.sim_time_s == pytest.approx(end_s if fall_at_s is None else fall_at_s + 1.0)
