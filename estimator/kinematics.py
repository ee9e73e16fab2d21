"""Leg kinematics in the base frame (Pinocchio, the same MJCF the sim runs).

The base is held at the identity, so Pinocchio's world frame *is* the base frame here:
    r_sole_in_base = fk(q)                      [m]   sole frame origin relative to the base
    d r_sole_in_base / dt = J_leg(q) q̇_leg      [m/s] J_leg: 3 × 6, the leg's joint columns
This is the only estimator module that imports pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from quickster_hil.model import RobotModel
from quickster_hil.robot import SIDES


@dataclass(frozen=True)
class LegGeometry:
    """What the filter needs from both legs at the current joint angles, rows [left, right]."""

    r_sole_in_base: np.ndarray  # (2, 3) m
    J_leg: np.ndarray  # (2, 3, 6) m/rad, ∂ r_sole_in_base / ∂ q_leg


class LegKinematics:
    """Forward kinematics and translational Jacobians of both soles, relative to the base."""

    def __init__(self, robot: RobotModel):
        self.model = robot.model
        self.data = self.model.createData()
        self.sole_frame = dict(robot.sole_frame)
        cfg = robot.files.config
        # Columns of each leg's joints in v (6 + index among actuated joints).
        self.leg_v_index = {s: np.array([robot.joint_v_index(n) for n in cfg.legs[s].joints])
                            for s in SIDES}
        # ... and their rows in the actuated-joint arrays q[num_joints] of ROBOT_STATE, (2, 6).
        self.leg_joint_rows = np.array([self.leg_v_index[s] - 6 for s in SIDES])
        self._q = pin.neutral(self.model)  # base at the origin, identity orientation
        self.X_base_imu = _imu_placement(robot)

    def legs(self, q_joints: np.ndarray) -> LegGeometry:
        """Sole positions and Jacobians in the base frame for actuated joint angles q_joints."""
        self._q[7:] = q_joints
        pin.computeJointJacobians(self.model, self.data, self._q)
        r, J = np.empty((2, 3)), np.empty((2, 3, 6))
        for i, side in enumerate(SIDES):
            fid = self.sole_frame[side]
            r[i] = pin.updateFramePlacement(self.model, self.data, fid).translation
            J[i] = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)[
                :3, self.leg_v_index[side]]
        return LegGeometry(r, J)

    def sole_position(self, q_joints: np.ndarray, side: str) -> np.ndarray:
        """r_sole_in_base by forward kinematics only (used by tests and initialisation)."""
        self._q[7:] = q_joints
        pin.framesForwardKinematics(self.model, self.data, self._q)
        return self.data.oMf[self.sole_frame[side]].translation.copy()


def _imu_placement(robot: RobotModel) -> pin.SE3:
    """X_base_imu; the IMU must be rigidly attached to the base body (joint 1, the free joint)."""
    frame = robot.model.frames[robot.imu_frame]
    base = robot.model.frames[robot.base_frame]
    if frame.parentJoint != 1 or base.parentJoint != 1:
        raise ValueError(f"{robot.files.model_path}: the IMU site must be on the base body")
    return base.placement.inverse() * frame.placement
