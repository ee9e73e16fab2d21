"""ROBOT_STATE -> arrays for the filter core, refusing anything non-finite or mis-sized.

The node's validator (quickster_hil.validate.make_robot_state) already drops bad messages on
the bus; this second check keeps the pure core safe when it is driven directly (replay,
tests, another caller): a bad message raises BadInput before any filter state is touched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class BadInput(ValueError):
    """A ROBOT_STATE the core refuses (non-finite values, wrong sizes or joint names)."""


@dataclass(frozen=True)
class Sample:
    utime: int  # us
    q: np.ndarray  # rad, actuated joints in model order
    qd: np.ndarray  # rad/s
    quat_wxyz: tuple[float, float, float, float]  # R_world_imu from the AHRS
    omega_gyro: np.ndarray  # rad/s, IMU frame, raw (bias not removed)
    f_imu: np.ndarray  # m/s^2, specific force in the IMU frame, raw
    fz: tuple[float, float]  # N, [left, right] sole normal force
    tau_xy: np.ndarray  # N m, (2, 2) [left, right] sole torques about the sole origin, sole x, y axes


def read_robot_state(msg, joint_names: list[str]) -> Sample:
    """Parse and check one ROBOT_STATE; raise BadInput naming the first problem."""
    n = len(joint_names)
    if msg.num_joints != n or len(msg.q) != n or len(msg.qd) != n:
        raise BadInput(f"expected {n} joints, got num_joints={msg.num_joints}, "
                       f"len(q)={len(msg.q)}, len(qd)={len(msg.qd)}")
    if list(msg.joint_name) != joint_names:
        raise BadInput("joint names differ from the model")
    if (len(msg.imu_quat_wxyz) != 4 or len(msg.imu_gyro) != 3 or len(msg.imu_accel) != 3
            or len(msg.wrench_left_in_sole) != 6 or len(msg.wrench_right_in_sole) != 6):
        raise BadInput("IMU or wrench array has the wrong size")
    joints = np.array((msg.q, msg.qd), dtype=float)
    wl, wr = msg.wrench_left_in_sole, msg.wrench_right_in_sole
    imu = np.array((*msg.imu_quat_wxyz, *msg.imu_gyro, *msg.imu_accel, wl[2], wr[2],
                    wl[3], wl[4], wr[3], wr[4]), dtype=float)
    if not (np.isfinite(joints).all() and np.isfinite(imu).all()):
        raise BadInput("non-finite value in ROBOT_STATE")
    norm = math.sqrt(imu[0] ** 2 + imu[1] ** 2 + imu[2] ** 2 + imu[3] ** 2)
    if abs(norm - 1.0) > 1e-2:
        raise BadInput(f"imu_quat_wxyz has norm {norm:.4f}")
    return Sample(int(msg.utime), joints[0], joints[1], tuple(imu[0:4] / norm),
                  imu[4:7], imu[7:10], (float(imu[10]), float(imu[11])), imu[12:16].reshape(2, 2))
