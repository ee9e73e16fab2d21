"""The recorder's small parts: derived quantities, kinematics of the drawn geometry, framing."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from quickster_hil.model import configuration, load_model, neutral_standing
from quickster_hil.recorder.context import Decimator
from quickster_hil.recorder.kinematics import RobotKinematics
from quickster_hil.recorder.quantities import FallDetector, heading_velocity, landed_side
from quickster_hil.recorder.receiver import FrameReader, encode_frame, with_recv_buf
from quickster_hil.rotations import quat_from_axis_angle_wxyz, quat_multiply_wxyz, quat_wxyz_to_matrix, yaw_of


@pytest.fixture(scope="module")
def kinematics():
    return RobotKinematics(load_model())


def test_heading_velocity_matches_the_rotation_matrix():
    rng = np.random.default_rng(3)
    for _ in range(50):
        quat = rng.normal(size=4)
        v_world, omega_base = rng.normal(size=3), rng.normal(size=3)
        R = quat_wxyz_to_matrix(quat)
        yaw = yaw_of(R)
        R_heading = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        expected_xy = R_heading.T @ v_world[:2]
        vx, vy, yaw_rate = heading_velocity(quat, v_world, omega_base)
        assert np.allclose([vx, vy], expected_xy)
        assert yaw_rate == pytest.approx((R @ omega_base)[2])


def test_heading_velocity_of_a_robot_walking_sideways_while_turned():
    yawed = quat_from_axis_angle_wxyz([0, 0, 1], np.pi / 2)
    quat = quat_multiply_wxyz(yawed, quat_from_axis_angle_wxyz([0, 1, 0], 0.2))  # and pitched
    vx, vy, yaw_rate = heading_velocity(quat, [0.0, 0.3, 0.0], [0.0, 0.0, 0.0])  # world +y is heading forward
    assert (vx, vy) == pytest.approx((0.3, 0.0))
    assert yaw_rate == pytest.approx(0.0)


@pytest.mark.parametrize("before,after,landed", [
    (1, 0, "right"), (2, 0, "left"), (1, 2, "right"), (2, 1, "left"),
    (0, 1, None), (0, 2, None), (-1, 0, None), (1, -1, None), (1, 1, None),
])
def test_landing_foot_from_support_changes(before, after, landed):
    assert landed_side(before, after) == landed


def test_fall_detector_fires_once_per_fall_with_hysteresis():
    detector = FallDetector(standing_base_height=1.0)
    heights = [1.0, 0.9, 0.5, 0.3, 0.6, 0.5, 0.8, 0.4]
    assert [detector.update(h) for h in heights] == [False, False, True, False, False, False, False, True]


def test_decimator_keeps_at_most_one_per_period():
    decimator = Decimator(period_us=16667)
    kept = [t for t in range(0, 1_000_000, 1000) if decimator.due("x", t)]
    assert len(kept) == 59 and min(np.diff(kept)) >= 16667
    assert decimator.due("x", 5000)  # time went backwards (a new run): starts again


def test_frames_survive_any_chunking():
    events = [("ROBOT_STATE", bytes(range(200)), 1.5), ("", b"", 2.0), ("X" * 60, b"\x00" * 3000, 3.25)]
    stream = b"".join(encode_frame(*e) for e in events)
    for size in (1, 7, 64, len(stream)):
        reader, got = FrameReader(), []
        for i in range(0, len(stream), size):
            got += reader.feed(stream[i:i + size])
        assert got == events and not reader.buffer


def test_socket_buffer_is_added_to_udpm_urls_only():
    assert with_recv_buf("udpm://239.255.76.67:7667?ttl=0") == "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
    assert with_recv_buf("udpm://239.255.76.67:7667") == "udpm://239.255.76.67:7667?recv_buf_size=4194304"
    assert with_recv_buf("udpm://239.255.76.67:7667?ttl=0&recv_buf_size=1") .endswith("recv_buf_size=1")
    assert with_recv_buf("memq://") == "memq://"


def test_visual_geometry_comes_from_the_model(kinematics):
    counts = {kind: len(s.geom_ids) for kind, s in kinematics.shapes.items()}
    assert counts == {"boxes": 8, "capsules": 8, "spheres": 1}  # + nothing from the collision group


def test_capsules_span_their_links(kinematics):
    """The drawn thigh capsule (Rerun: from its origin along +z for `length`) spans hip to knee."""
    robot = kinematics.robot
    q, _ = neutral_standing(robot)
    kinematics.update(q[:3], [q[6], *q[3:6]], robot.joint_names, q[7:])
    capsules = kinematics.shape_poses("capsules")
    thigh = [kinematics.geom_model.geometryObjects[g].name for g in kinematics.shapes["capsules"].geom_ids].index(
        "left_thighGeom_0")
    data = kinematics.data
    p_knee = data.oMi[robot.joint_id("left_knee")].translation
    p_hip = data.oMi[robot.joint_id("left_hip_pitch")].translation
    R = pin.Quaternion(*capsules.quat_xyzw[thigh][[3, 0, 1, 2]]).toRotationMatrix()
    length = 2 * kinematics.shapes["capsules"].sizes[thigh][1]
    ends = [capsules.positions[thigh], capsules.positions[thigh] + R[:, 2] * length]
    assert np.allclose(ends[0], p_hip, atol=1e-9) and np.allclose(ends[1], p_knee, atol=1e-9)


def test_soles_are_on_the_floor_when_standing(kinematics):
    robot = kinematics.robot
    q, _ = neutral_standing(robot)
    kinematics.update(q[:3], [q[6], *q[3:6]], robot.joint_names, q[7:])
    for side in ("left", "right"):
        assert kinematics.sole_pose(side).translation[2] == pytest.approx(0.0, abs=0.01)


def test_joint_order_of_a_message_does_not_matter(kinematics):
    robot = kinematics.robot
    rng = np.random.default_rng(0)
    q_joints = robot.nominal_joint_positions() + rng.normal(scale=0.1, size=robot.num_joints)
    order = rng.permutation(robot.num_joints)
    names = [robot.joint_names[i] for i in order]
    assert np.allclose(kinematics.joint_positions(names, q_joints[order]), q_joints)
    assert np.allclose(kinematics.joint_positions(names[:-1], q_joints[order][:-1])[order[-1]],
                       robot.nominal_joint_positions()[order[-1]])  # a missing joint: nominal
    assert configuration([0, 0, 1], [1, 0, 0, 0], q_joints).shape == (robot.nq,)
