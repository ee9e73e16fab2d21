"""Sensor models against physics: foot wrenches, sole frames, IMU, noise statistics."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from quickster_hil.backend import JointCommandArrays
from quickster_hil.robot import load_robot
from quickster_hil.rotations import (log_so3, quat_from_axis_angle_wxyz, quat_multiply_wxyz,
                                     quat_wxyz_to_matrix)
from sim_server.config import NoiseConfig, SimConfig
from sim_server.mujoco_backend import MujocoBackend, foot_contact_wrenches
from sim_server.mujoco_index import ContactIndex
from sim_server.sensors import NoiseModel, SensorReading, foot_wrenches_in_soles

G = 9.81  # m/s^2, MuJoCo's default gravity


def stiff_hold(backend: MujocoBackend) -> JointCommandArrays:
    """A PD hold of the nominal posture stiff enough (k_p 2000 on legs and spine) that the
    robot stands as one rigid body instead of tipping over; k_d = k_p / 5 damps its sway."""
    robot = load_robot().config
    names = backend.joint_names
    arm = np.array([any(k in n for k in ("shoulder", "elbow", "wrist")) for n in names])
    kp = np.where(arm, 100.0, 2000.0)
    q_des = np.array([robot.nominal_posture[n] for n in names])
    zeros = np.zeros(len(names))
    return JointCommandArrays(False, zeros, q_des, zeros.copy(), kp, kp / 5.0)


@pytest.fixture(scope="module")
def standing():
    """A noise-free backend after 1 s of stiff, well-damped standing (sway has died out)."""
    backend = MujocoBackend(load_robot(), SimConfig(noise=NoiseConfig(enabled=False)))
    backend.write_command(stiff_hold(backend))
    for _ in range(1000):
        backend.advance()
    return backend


def test_standing_feet_carry_the_weight_under_the_com(standing):
    state, truth = standing.read_sensors(), standing.truth()
    mass = standing.model.body_subtreemass[standing.index.base_body]
    wrenches = [np.array(state.wrench_left_in_sole), np.array(state.wrench_right_in_sole)]
    assert sum(w[2] for w in wrenches) == pytest.approx(mass * G, rel=0.02)
    assert all(w[2] > 0.3 * mass * G for w in wrenches) and truth.foot_contact == (True, True)
    # Centre of pressure in world (soles are flat here): p_sole + R [−t_y/f_z, t_x/f_z, 0].
    cops = []
    for w, site in zip(wrenches, standing.index.contacts.sole_sites):
        R = standing.data.site_xmat[site].reshape(3, 3)
        cops.append(standing.data.site_xpos[site] + R @ [-w[4] / w[2], w[3] / w[2], 0.0])
    cop = sum(w[2] * c for w, c in zip(wrenches, cops)) / sum(w[2] for w in wrenches)
    np.testing.assert_allclose(cop[:2], truth.p_com_in_world[:2], atol=0.02)


TILTED_FEET = """
<mujoco>
  <option timestep="0.0005" cone="elliptic"/>
  <worldbody>
    <body name="floor" mocap="true" quat="{floor_quat}">
      <geom type="box" size="5 5 0.05" pos="0 0 -0.05"/>
    </body>
    <body name="left_foot" pos="{left_pos}" quat="{floor_quat}">
      <freejoint/>
      <geom type="box" size="0.125 0.06 0.03" pos="0 0 0.03" mass="20"/>
      <site name="left_sole" pos="0.05 0 0"/>
    </body>
    <body name="right_foot" pos="{right_pos}" quat="{right_quat}">
      <freejoint/>
      <geom type="box" size="0.125 0.06 0.03" pos="0 0 0.03" mass="30"/>
      <site name="right_sole" pos="-0.04 0.02 0"/>
    </body>
  </worldbody>
</mujoco>"""


def text(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def test_wrenches_of_feet_resting_on_a_slope_are_expressed_in_their_sole_frames():
    """Two box feet at rest on a floor tilted 0.2 rad about y, the right one also yawed
    0.7 rad about its sole normal, sole sites off their centres. At rest the ground carries
    each weight: f = R_soleᵀ m g ẑ and t = R_soleᵀ ((p_com − p_sole) × m g ẑ)."""
    tilt = quat_from_axis_angle_wxyz([0, 1, 0], 0.2)
    R_tilt = quat_wxyz_to_matrix(tilt)
    right = quat_multiply_wxyz(tilt, quat_from_axis_angle_wxyz([0, 0, 1], 0.7))
    m = mujoco.MjModel.from_xml_string(TILTED_FEET.format(
        floor_quat=text(tilt), right_quat=text(right),
        left_pos=text(R_tilt @ [0, 0.3, 0]), right_pos=text(R_tilt @ [0, -0.3, 0])))
    d = mujoco.MjData(m)
    for _ in range(2000):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    contacts = ContactIndex.build(m, ("left_foot", "right_foot"), ("left_sole", "right_sole"))
    wrenches, pushed = foot_contact_wrenches(m, d, contacts)
    assert pushed.tolist() == [True, True]
    for wrench, body, site in zip(wrenches, ("left_foot", "right_foot"), contacts.sole_sites):
        b = m.body(body).id
        R_world_sole = d.site_xmat[site].reshape(3, 3)
        weight = np.array([0.0, 0.0, m.body_mass[b] * G])
        expected = np.concatenate([R_world_sole.T @ weight,
                                   R_world_sole.T @ np.cross(d.xipos[b] - d.site_xpos[site], weight)])
        np.testing.assert_allclose(wrench, expected, atol=0.05)
        assert abs(wrench[0]) > 30.0  # the slope really shows up in the sole frame


def test_contact_wrench_math_for_a_rotated_frame():
    """One contact 0.1 m ahead of the sole origin pushing straight up with 100 N on a sole
    pitched by 0.3 rad: f_sole = R_yᵀ [0, 0, 100], t = R_yᵀ ([0.1, 0, 0] × [0, 0, 100])."""
    R_sole = quat_wxyz_to_matrix(quat_from_axis_angle_wxyz([0, 1, 0], 0.3))
    R_contact = quat_wxyz_to_matrix(quat_from_axis_angle_wxyz([0, 1, 0], -np.pi / 2))  # x up
    wrench = foot_wrenches_in_soles(np.array([[100.0, 0, 0, 0, 0, 0]]), R_contact[None],
                                    np.array([[0.1, 0, 0]]), np.array([1]),
                                    np.zeros((2, 3)), np.stack([np.eye(3), R_sole]))
    np.testing.assert_allclose(wrench[0], np.zeros(6), atol=1e-12)
    expected_t = R_sole.T @ np.cross([0.1, 0, 0], [0, 0, 100.0])
    np.testing.assert_allclose(wrench[1], np.concatenate([R_sole.T @ [0, 0, 100.0], expected_t]),
                               atol=1e-9)


def test_imu_reads_plus_g_up_and_the_base_orientation_at_rest(standing):
    state, truth = standing.read_sensors(), standing.truth()
    R_world_imu = quat_wxyz_to_matrix(state.imu_quat_wxyz)
    np.testing.assert_allclose(state.imu_quat_wxyz, truth.quat_wxyz_world_base, atol=1e-12)
    np.testing.assert_allclose(state.imu_accel, R_world_imu.T @ [0.0, 0.0, G], atol=0.15)
    assert state.imu_accel[2] > 9.6
    np.testing.assert_allclose(state.imu_gyro, np.zeros(3), atol=0.05)


def exact_reading(num_joints: int = 29) -> SensorReading:
    rng = np.random.default_rng(7)
    quat = rng.normal(size=4)
    return SensorReading(q=rng.normal(size=num_joints), qd=rng.normal(size=num_joints),
                         tau=rng.normal(size=num_joints), imu_quat_wxyz=quat / np.linalg.norm(quat),
                         imu_gyro=rng.normal(size=3), imu_accel=rng.normal(size=3),
                         wrench_left_in_sole=rng.normal(size=6), wrench_right_in_sole=rng.normal(size=6))


def test_noise_has_the_configured_mean_and_std():
    cfg, exact, samples = NoiseConfig(), exact_reading(), 20000
    noise = NoiseModel(cfg, np.random.default_rng(3), 29)
    readings = [noise.apply(exact, 0.0) for _ in range(samples)]
    checks = [("q", cfg.joint_position_std, 0.0), ("qd", cfg.joint_velocity_std, 0.0),
              ("tau", cfg.joint_torque_std, 0.0), ("imu_gyro", cfg.gyro_std, noise.gyro_bias),
              ("imu_accel", cfg.accel_std, noise.accel_bias)]
    for field, std, mean in checks:
        error = np.array([getattr(r, field) for r in readings]) - getattr(exact, field)
        np.testing.assert_allclose(error.std(axis=0), std, rtol=0.04, err_msg=field)
        np.testing.assert_allclose(error.mean(axis=0), mean, atol=5 * std / np.sqrt(samples), err_msg=field)
    wrench_error = np.array([r.wrench_left_in_sole for r in readings]) - exact.wrench_left_in_sole
    np.testing.assert_allclose(wrench_error.std(axis=0), [cfg.foot_force_std] * 3 + [cfg.foot_torque_std] * 3,
                               rtol=0.04)
    R_exact = quat_wxyz_to_matrix(exact.imu_quat_wxyz)
    rotation = np.array([log_so3(R_exact.T @ quat_wxyz_to_matrix(r.imu_quat_wxyz)) for r in readings])
    np.testing.assert_allclose(rotation.std(axis=0), cfg.imu_orientation_std, rtol=0.04)


def test_turn_on_biases_are_drawn_with_the_configured_std():
    cfg = NoiseConfig()
    biases = np.array([NoiseModel(cfg, np.random.default_rng(seed), 29).gyro_bias for seed in range(3000)])
    np.testing.assert_allclose(biases.std(axis=0), cfg.gyro_bias_std, rtol=0.06)
    assert np.all(np.abs(biases.mean(axis=0)) < 5 * cfg.gyro_bias_std / np.sqrt(3000))


def test_yaw_drift_rotates_the_reported_heading_about_world_z():
    cfg = replace(NoiseConfig(), imu_yaw_drift_rate=0.01, imu_orientation_std=0.0)
    exact = exact_reading()
    reported = NoiseModel(cfg, np.random.default_rng(0), 29).apply(exact, 10.0)
    R_exact, R_reported = (quat_wxyz_to_matrix(q) for q in (exact.imu_quat_wxyz, reported.imu_quat_wxyz))
    R_drift = R_reported @ R_exact.T  # applied on the world side: a heading change
    np.testing.assert_allclose(R_drift, quat_wxyz_to_matrix(quat_from_axis_angle_wxyz([0, 0, 1], 0.1)),
                               atol=1e-12)


def test_noise_off_is_exact_and_the_seed_decides_the_noise():
    exact = exact_reading()
    assert NoiseModel(NoiseConfig(enabled=False), np.random.default_rng(0), 29).apply(exact, 1.0) is exact
    robot = load_robot()
    encoded = [MujocoBackend(robot, SimConfig(seed=seed)).read_sensors().encode() for seed in (5, 5, 6)]
    assert encoded[0] == encoded[1] != encoded[2]
