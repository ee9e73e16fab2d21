"""When the controller may arm (controller/arming.py): bus discovery and the checks it runs."""

from __future__ import annotations

import numpy as np

import lcmtypes
from controller.arming import Arming, BusKind
from controller.safety import SafetyConfig
from fake_driver import at_rest
from quickster_hil.robot import load_robot

ROBOT = load_robot().config


def state(k: int, fault: str = "none", period_us: int = 1000):
    msg = at_rest(ROBOT.joint_names, ROBOT.nominal_posture, np.random.default_rng(k), fault)
    msg.utime = period_us * k
    return lcmtypes.robot_state_t.decode(msg.encode())


def test_a_bus_is_a_sim_once_sim_truth_is_seen_else_a_robot_after_the_discovery_time():
    a = Arming(SafetyConfig(discovery_time=0.5), ROBOT.joint_names)
    assert a.kind(10.0) is BusKind.UNKNOWN  # nothing yet
    a.add(state(0), 10.0)
    assert a.kind(10.4) is BusKind.UNKNOWN and a.kind(10.5) is BusKind.ROBOT
    a.sim_seen = True
    assert a.kind(10.6) is BusKind.SIM


def test_a_robot_bus_needs_the_rate_over_the_window_and_no_rejections():
    a = Arming(SafetyConfig(arm_window=0.5, expected_rate_hz=1000.0), ROBOT.joint_names)
    a.note_rejections(0.0, 0)
    for k in range(600):
        a.add(state(k), k * 1e-3)
    assert a.window_full(0.6) and a.refusal(a.checks(0.6, "")) == ""
    slow = Arming(SafetyConfig(), ROBOT.joint_names)
    for k in range(150):
        slow.add(state(k, period_us=4000), k * 4e-3)  # 250 Hz
    refusal = slow.refusal(slow.checks(0.6, ""))
    assert refusal.startswith("rate: 250.0 Hz on the robot's clock") and "expected 1000 Hz" in refusal
    late = Arming(SafetyConfig(), ROBOT.joint_names)
    for k in range(150):
        late.add(state(k), k * 4e-3)  # stamped at 1 kHz, arriving at 250 Hz
    assert "250.0 Hz arriving" in late.refusal(late.checks(0.6, ""))
    a.note_rejections(0.55, 3)  # three bad ROBOT_STATEs in the window
    assert a.refusal(a.checks(0.6, "MessageRejected: imu_accel is not finite")) == \
        "rejected: 3 ROBOT_STATE rejected in the last 0.5 s (MessageRejected: imu_accel is not finite)"
    assert a.refusal(a.checks(1.2, "")) .startswith("received: no")  # nothing in the last 0.5 s


def test_a_sim_bus_checks_the_latest_state_only_and_not_at_rest():
    a = Arming(SafetyConfig(), ROBOT.joint_names)
    a.sim_seen = True
    falling = state(0)
    falling.imu_accel = [0.0, 0.0, 3.9]  # tick 0 of a lockstep sim: the robot is not held yet
    a.add(falling, 0.0)
    assert a.refusal(a.checks(0.0, "")) == ""
    a.add(state(1, "wrong_names"), 0.001)
    assert a.refusal(a.checks(0.001, "")).startswith("joint names:")
