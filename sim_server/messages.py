"""ROBOT_STATE and SIM_TRUTH messages from plain arrays (pure; no MuJoCo)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

import lcmtypes
from sim_server.disturbance import Wrench
from sim_server.sensors import SensorReading


@dataclass(frozen=True)
class Truth:
    """Simulator ground truth at one tick (what SIM_TRUTH carries)."""

    p_base_in_world: np.ndarray  # m
    quat_wxyz_world_base: np.ndarray
    v_base_in_world: np.ndarray  # m/s, MuJoCo free joint qvel[0:3]
    omega_base_in_base: np.ndarray  # rad/s, MuJoCo free joint qvel[3:6]
    q: np.ndarray  # rad
    qd: np.ndarray  # rad/s
    p_com_in_world: np.ndarray  # m, CoM of the base's subtree (the whole robot)
    v_com_in_world: np.ndarray  # m/s
    foot_contact: tuple[bool, bool]  # [left, right]: the ground pushes on the sole
    p_sole_in_world: tuple[np.ndarray, np.ndarray]  # m, [left, right] sole frame origins
    terrain_height: float  # m, floor surface height


def robot_state(utime: int, joint_names: Sequence[str], reading: SensorReading) -> lcmtypes.robot_state_t:
    msg = lcmtypes.robot_state_t()
    msg.utime = int(utime)
    msg.num_joints, msg.joint_name = len(joint_names), list(joint_names)
    msg.q, msg.qd, msg.tau_measured = _list(reading.q), _list(reading.qd), _list(reading.tau)
    msg.imu_quat_wxyz = _list(reading.imu_quat_wxyz)
    msg.imu_gyro, msg.imu_accel = _list(reading.imu_gyro), _list(reading.imu_accel)
    msg.wrench_left_in_sole = _list(reading.wrench_left_in_sole)
    msg.wrench_right_in_sole = _list(reading.wrench_right_in_sole)
    return msg


def sim_truth(utime: int, joint_names: Sequence[str], truth: Truth,
              wrenches: Sequence[Wrench]) -> lcmtypes.sim_truth_t:
    """SIM_TRUTH; several simultaneous pushes are reported as 'body+body' and summed."""
    msg = lcmtypes.sim_truth_t()
    msg.utime = int(utime)
    msg.base_position_in_world = _list(truth.p_base_in_world)
    msg.base_quat_wxyz = _list(truth.quat_wxyz_world_base)
    msg.base_velocity_in_world = _list(truth.v_base_in_world)
    msg.base_angular_velocity_in_base = _list(truth.omega_base_in_base)
    msg.num_joints, msg.joint_name = len(joint_names), list(joint_names)
    msg.q, msg.qd = _list(truth.q), _list(truth.qd)
    msg.com_position_in_world = _list(truth.p_com_in_world)
    msg.com_velocity_in_world = _list(truth.v_com_in_world)
    msg.foot_contact = [bool(c) for c in truth.foot_contact]
    msg.foot_position_in_world = [_list(p) for p in truth.p_sole_in_world]
    msg.disturbance_body = "+".join(w.body for w in wrenches)
    msg.disturbance_force_in_world = _list(sum((w.force_in_world for w in wrenches), np.zeros(3)))
    msg.disturbance_torque_in_world = _list(sum((w.torque_in_world for w in wrenches), np.zeros(3)))
    msg.terrain_height_offset = float(truth.terrain_height)
    return msg


def _list(values) -> list[float]:
    return np.asarray(values, dtype=float).tolist()
