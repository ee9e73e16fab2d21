"""Sensor models as pure functions of arrays and a seeded numpy Generator (no MuJoCo here).

`SensorReading` is one sample of everything ROBOT_STATE carries. The backend fills it with
exact values from MuJoCo; `NoiseModel.apply` returns the same sample as the sensors would
report it (white noise, constant turn-on biases, AHRS yaw drift). Draws happen in a fixed
order so that a run is a pure function of its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quickster_hil.rotations import quat_multiply_wxyz
from sim_server.config import NoiseConfig


@dataclass(frozen=True)
class SensorReading:
    q: np.ndarray  # rad, joint order of the robot config
    qd: np.ndarray  # rad/s
    tau: np.ndarray  # N m, applied joint torque
    imu_quat_wxyz: np.ndarray  # orientation of the IMU frame in world
    imu_gyro: np.ndarray  # rad/s, in the IMU frame
    imu_accel: np.ndarray  # m/s^2, specific force in the IMU frame (+g up at rest)
    wrench_left_in_sole: np.ndarray  # [fx fy fz tx ty tz] N, N m, ground on foot, sole frame
    wrench_right_in_sole: np.ndarray


def foot_wrenches_in_soles(force_on_foot_in_contact: np.ndarray, R_world_contact: np.ndarray,
                           p_contact_in_world: np.ndarray, foot_of_contact: np.ndarray,
                           p_sole_in_world: np.ndarray, R_world_sole: np.ndarray) -> np.ndarray:
    """Sum of the contact wrenches on each foot, about its sole origin, in its sole frame.

    Contact i, on foot s_i, exerts force f_i and pure torque t_i (both in contact frame i,
    whose axes are the columns of R_world_contact[i]) at point p_i. For foot s, origin o_s:
        f_s = Σ_{i: s_i = s} R_wc,i f_i,   t_s = Σ_{i: s_i = s} R_wc,i t_i + (p_i − o_s) × R_wc,i f_i
    in world, returned as rows [R_world_soleᵀ f_s, R_world_soleᵀ t_s]  (shape (feet, 6)).
    Shapes: (n, 6), (n, 3, 3), (n, 3), (n,) ints, (feet, 3), (feet, 3, 3).
    """
    num_feet = len(p_sole_in_world)
    if len(foot_of_contact) == 0:
        return np.zeros((num_feet, 6))
    f_world = np.matmul(R_world_contact, force_on_foot_in_contact[:, :3, None])[:, :, 0]
    t_world = np.matmul(R_world_contact, force_on_foot_in_contact[:, 3:, None])[:, :, 0]
    lever = p_contact_in_world - p_sole_in_world[foot_of_contact]
    wrench_world = np.hstack([f_world, t_world + _cross_rows(lever, f_world)])
    on_foot = (foot_of_contact[None, :] == np.arange(num_feet)[:, None]).astype(float)
    per_foot = (on_foot @ wrench_world).reshape(num_feet, 2, 3, 1)
    R_sole_world = np.swapaxes(R_world_sole, 1, 2)[:, None]
    return np.matmul(R_sole_world, per_foot).reshape(num_feet, 6)


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a × b for (n, 3) arrays (np.cross is slow for small arrays)."""
    i, j = [1, 2, 0], [2, 0, 1]
    return a[:, i] * b[:, j] - a[:, j] * b[:, i]


def ahrs_quat_wxyz(quat_true_wxyz: np.ndarray, rotation_noise_in_imu: np.ndarray,
                   yaw_drift: float) -> np.ndarray:
    """What an AHRS reports: q = q_z(yaw_drift) ⊗ q_true ⊗ exp(δ), δ a small rotation [rad]
    in the IMU frame; the drift is a rotation about world z (heading is unobservable from
    gravity). Unit-normalised, sign kept from q_true."""
    q = np.asarray(quat_true_wxyz, dtype=float)
    if yaw_drift != 0.0:
        q = quat_multiply_wxyz([math.cos(yaw_drift / 2), 0.0, 0.0, math.sin(yaw_drift / 2)], q)
    angle = math.sqrt(float(np.dot(rotation_noise_in_imu, rotation_noise_in_imu)))
    if angle > 0.0:
        axis_scale = math.sin(angle / 2) / angle
        q = quat_multiply_wxyz(q, [math.cos(angle / 2), *(axis_scale * rotation_noise_in_imu)])
    return q / np.linalg.norm(q)


class NoiseModel:
    """Sensor noise for a robot with `num_joints` joints, with constant turn-on biases drawn
    once from the Generator."""

    def __init__(self, cfg: NoiseConfig, rng: np.random.Generator, num_joints: int):
        self.cfg, self.rng, self.num_joints = cfg, rng, num_joints
        if cfg.enabled:
            self.gyro_bias = rng.normal(0.0, cfg.gyro_bias_std, 3)  # rad/s
            self.accel_bias = rng.normal(0.0, cfg.accel_bias_std, 3)  # m/s^2
        else:
            self.gyro_bias, self.accel_bias = np.zeros(3), np.zeros(3)
        # Per-entry std and bias of the flat [q, qd, tau, gyro, accel, wrench_l, wrench_r].
        n = num_joints
        sizes = [n, n, n, 3, 3, 6, 6]
        stds = [cfg.joint_position_std, cfg.joint_velocity_std, cfg.joint_torque_std,
                cfg.gyro_std, cfg.accel_std]
        self._std = np.concatenate([np.full(k, s) for k, s in zip(sizes, stds)]
                                   + [np.repeat([cfg.foot_force_std, cfg.foot_torque_std], 3)] * 2)
        self._bias = np.concatenate([np.zeros(3 * n), self.gyro_bias, self.accel_bias, np.zeros(12)])
        self._cuts = np.cumsum(sizes)[:-1].tolist()

    def apply(self, exact: SensorReading, t: float) -> SensorReading:
        """The reading the sensors report at sim time t [s] for the exact values. One
        standard-normal vector per call, scaled per channel, keeps the draw order fixed."""
        if not self.cfg.enabled:
            return exact
        if len(exact.q) != self.num_joints:
            raise ValueError(f"reading has {len(exact.q)} joints, noise model {self.num_joints}")
        z = self.rng.standard_normal(len(self._std) + 3)
        flat = np.concatenate([exact.q, exact.qd, exact.tau, exact.imu_gyro, exact.imu_accel,
                               exact.wrench_left_in_sole, exact.wrench_right_in_sole])
        q, qd, tau, gyro, accel, left, right = np.split(flat + self._std * z[:-3] + self._bias,
                                                        self._cuts)
        quat = ahrs_quat_wxyz(exact.imu_quat_wxyz, self.cfg.imu_orientation_std * z[-3:],
                              self.cfg.imu_yaw_drift_rate * t)
        return SensorReading(q, qd, tau, quat, gyro, accel, left, right)
