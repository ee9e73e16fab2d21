"""The estimator's stale/inconsistent-sensor watchdog (estimator/watchdog.py) and its use in the
node (estimator/node.py), driven directly with ROBOT_STATE messages and a recording bus stub."""

from __future__ import annotations

import math

import numpy as np
import pytest

import lcmtypes
from estimator.config import load_config
from estimator.core import Estimator
from estimator.node import EstimatorNode
from estimator.watchdog import SensorWatchdog, WatchdogConfig, rotation_angle
from quickster_hil import channels
from quickster_hil.model import load_model

G = [0.0, 0.0, 9.81]
UP = (1.0, 0.0, 0.0, 0.0)


def yaw_quat(angle: float) -> tuple[float, float, float, float]:
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def feed(dog: SensorWatchdog, utime: int, quat=UP, gyro=(0.0, 0.0, 0.0), accel=G, wall: float = 0.0):
    return dog.sample(utime, quat, gyro, accel, wall)


def test_a_steady_stream_is_fed_and_valid():
    dog = SensorWatchdog()
    for k in range(100):
        v = feed(dog, k * 1000, yaw_quat(0.5 * k * 1e-3), (0.0, 0.0, 0.5))  # turning at 0.5 rad/s
        assert v.feed and v.invalid == ""
    assert dog.counts == {"utime jump": 0, "imu jump": 0, "implausible": 0}


def test_stale_after_the_configured_wall_time():
    dog = SensorWatchdog(WatchdogConfig(stale_time=0.1))
    assert dog.stale(100.0) == ""  # never started: nothing to call stale
    feed(dog, 0, wall=10.0)
    assert dog.stale(10.09) == ""
    assert dog.stale(10.25) == "stale: no ROBOT_STATE for 250 ms"


@pytest.mark.parametrize("t0, text", [(501_000, "+500 ms"), (-3_000, "-4 ms")])
def test_a_utime_jump_is_fed_but_invalid_for_the_recovery_time(t0, text):
    dog = SensorWatchdog(WatchdogConfig(recovery_time=0.02))
    feed(dog, 1000)
    v = feed(dog, t0)
    assert v.feed and v.invalid.startswith("utime jump") and text in v.invalid
    assert feed(dog, t0 + 10_000).invalid  # still recovering
    assert feed(dog, t0 + 21_000).invalid == ""
    assert dog.counts["utime jump"] == 1


def test_an_imu_orientation_jump_is_not_fed_and_marks_invalid():
    dog = SensorWatchdog(WatchdogConfig(recovery_time=0.02))
    feed(dog, 0)
    v = feed(dog, 1000, yaw_quat(math.radians(30)))
    assert not v.feed and v.invalid == "IMU orientation jumped 30.0 deg in 1 ms"
    # it stays there (a re-anchored AHRS): consistent with the jumped sample, fed, still invalid
    v = feed(dog, 2000, yaw_quat(math.radians(30)))
    assert v.feed and v.invalid
    assert feed(dog, 25_000, yaw_quat(math.radians(30))).invalid == ""
    assert dog.counts["imu jump"] == 1


def test_a_fast_but_physical_rotation_is_not_a_jump():
    dog = SensorWatchdog()  # 20 rad/s * dt + 0.05 rad
    feed(dog, 0)
    assert feed(dog, 1000, yaw_quat(0.06)).invalid == ""
    assert feed(dog, 2000, yaw_quat(0.06 + 0.08)).invalid.startswith("IMU orientation jumped")


@pytest.mark.parametrize("gyro, accel", [((0.0, 0.0, 0.0), (0.0, 0.0, 150.0)), ((25.0, 0.0, 0.0), G)])
def test_implausible_imu_values_are_not_fed(gyro, accel):
    dog = SensorWatchdog()
    feed(dog, 0)
    v = feed(dog, 1000, UP, gyro, accel)
    assert not v.feed and v.invalid.startswith("implausible IMU")


def test_rotation_angle_ignores_the_quaternion_sign():
    q = yaw_quat(0.3)
    assert rotation_angle(q, tuple(-x for x in q)) == pytest.approx(0.0, abs=1e-7)
    assert rotation_angle(UP, q) == pytest.approx(0.3)


# --- the node -----------------------------------------------------------------------------------

class RecordingBus:
    """Enough of quickster_hil.bus.Bus for EstimatorNode: remembers what is published."""

    url = "stub"

    def __init__(self):
        self.published: list[tuple[str, object]] = []
        self.handlers = {}

    def subscribe(self, channel, handler, validate=None, msg_type=None, **_gate):
        self.handlers[channel] = (handler, validate)

    def publish(self, channel, msg):
        self.published.append((channel, lcmtypes.state_estimate_t.decode(msg.encode())))

    def deliver(self, msg):
        handler, validate = self.handlers[channels.ROBOT_STATE]
        validate(msg)
        handler(msg)


@pytest.fixture(scope="module")
def standing_state():
    """One ROBOT_STATE of the robot standing still in its nominal posture."""
    robot = load_model()
    msg = lcmtypes.robot_state_t()
    msg.num_joints, msg.joint_name = robot.num_joints, list(robot.joint_names)
    msg.q = robot.nominal_joint_positions().tolist()
    msg.qd = [0.0] * robot.num_joints
    msg.tau_measured = [0.0] * robot.num_joints
    msg.imu_quat_wxyz, msg.imu_gyro, msg.imu_accel = list(UP), [0.0, 0.0, 0.0], list(G)
    weight = robot.total_mass * 9.81 / 2
    msg.wrench_left_in_sole = msg.wrench_right_in_sole = [0.0, 0.0, weight, 0.0, 0.0, 0.0]
    return robot, msg


def test_the_node_marks_inconsistent_and_stale_input_invalid(standing_state):
    robot, template = standing_state
    bus = RecordingBus()
    node = EstimatorNode(bus, Estimator(load_config(), robot))

    def state(utime: int, quat=UP):
        msg = lcmtypes.robot_state_t.decode(template.encode())
        msg.utime, msg.imu_quat_wxyz = utime, list(quat)
        return msg

    for k in range(50):
        bus.deliver(state(k * 1000))
    assert [m.valid for _, m in bus.published] == [True] * 50
    bus.deliver(state(50_000, yaw_quat(math.radians(40))))
    jumped = bus.published[-1][1]
    assert (jumped.utime, jumped.valid) == (50_000, False)
    assert jumped.status.startswith("IMU orientation jumped 40.0 deg")
    assert np.allclose(jumped.base_position_in_world, bus.published[-2][1].base_position_in_world)
    assert node.estimator.diagnostics.ticks == 50  # the jumped sample never reached the filter
    wall = node.watchdog.last_wall
    assert node.check_stale(wall + 0.05) == "" and len(bus.published) == 51
    assert node.check_stale(wall + 0.2).startswith("stale: no ROBOT_STATE for 200 ms")
    stale = bus.published[-1][1]
    assert (stale.utime, stale.valid) == (49_000, False) and stale.status.startswith("stale")
    node.check_stale(wall + 0.21)
    assert len(bus.published) == 52  # re-published on a timer, not on every check
    node.check_stale(wall + 0.26)
    assert len(bus.published) == 53
