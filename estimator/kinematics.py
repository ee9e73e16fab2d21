"""Leg kinematics in the base frame (Pinocchio, the same MJCF the sim runs).

The base is held at the identity, so Pinocchio's world frame *is* the base frame here:
    r_sole_in_base = fk(q)                      [m]   sole frame origin relative to the base
    d r_sole_in_base / dt = J_leg(q) q̇_leg      [m/s] J_leg: 3 × 6, the leg's joint columns
The filter tracks each foot's contact point c (fixed in the sole for the tick, see
`cop_in_sole`), the point of a rolling foot that does not move:
    r_c_in_base = r_sole_in_base + R_base_sole c,   J_c = J_leg − [R_base_sole c]× J_ω,leg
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

    r_sole_in_base: np.ndarray  # (2, 3) m, the tracked point of each foot (sole origin or c)
    J_leg: np.ndarray  # (2, 3, 6) m/rad, ∂ r_sole_in_base / ∂ q_leg
    R_base_sole: np.ndarray | None = None  # (2, 3, 3), with contact points only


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
        self.sole_box = _sole_box(robot)  # (2, 2, 2): [side][min, max][x, y] in the sole frame, m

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

    def contact_points(self, q_joints: np.ndarray, c_in_sole: np.ndarray) -> LegGeometry:
        """Points c_in_sole (2, 3) [m, sole frame] of both feet, their base-frame positions and
        translational Jacobians (module docstring)."""
        self._q[7:] = q_joints
        pin.computeJointJacobians(self.model, self.data, self._q)
        r, J, R = np.empty((2, 3)), np.empty((2, 3, 6)), np.empty((2, 3, 3))
        for i, side in enumerate(SIDES):
            fid = self.sole_frame[side]
            X = pin.updateFramePlacement(self.model, self.data, fid)
            J6 = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)[:, self.leg_v_index[side]]
            R[i] = X.rotation
            o = R[i] @ c_in_sole[i]
            r[i] = X.translation + o
            Jw = J6[3:]  # J_c = J_v − [o]× J_ω, row by row
            J[i] = J6[:3] - np.array([o[1] * Jw[2] - o[2] * Jw[1], o[2] * Jw[0] - o[0] * Jw[2],
                                      o[0] * Jw[1] - o[1] * Jw[0]])
        return LegGeometry(r, J, R)

    def sole_position(self, q_joints: np.ndarray, side: str) -> np.ndarray:
        """r_sole_in_base by forward kinematics only (used by tests and initialisation)."""
        self._q[7:] = q_joints
        pin.framesForwardKinematics(self.model, self.data, self._q)
        return self.data.oMf[self.sole_frame[side]].translation.copy()


def cop_in_sole(fz: float, tau_xy: np.ndarray, box: np.ndarray, min_force: float,
                previous: np.ndarray) -> np.ndarray:
    """The centre of pressure in the sole frame, c = (−τ_y / f_z, τ_x / f_z, 0) [m], clamped to
    the sole's box (min, max rows); `previous` while f_z < min_force (no reliable CoP)."""
    if fz < min_force:
        return previous
    x = min(max(-float(tau_xy[1]) / fz, box[0, 0]), box[1, 0])
    y = min(max(float(tau_xy[0]) / fz, box[0, 1]), box[1, 1])
    return np.array([x, y, 0.0])


def _sole_box(robot: RobotModel) -> np.ndarray:
    """Per foot, [min, max] of the sole corners' x, y in the sole frame [m]."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    boxes = []
    for side in SIDES:
        X_sole = data.oMf[robot.sole_frame[side]]
        xy = np.array([(X_sole.inverse() * data.oMf[fid]).translation[:2] for fid in robot.corner_frames[side]])
        boxes.append([xy.min(axis=0), xy.max(axis=0)])
    return np.array(boxes)


def _imu_placement(robot: RobotModel) -> pin.SE3:
    """X_base_imu; the IMU must be rigidly attached to the base body (joint 1, the free joint)."""
    frame = robot.model.frames[robot.imu_frame]
    base = robot.model.frames[robot.base_frame]
    if frame.parentJoint != 1 or base.parentJoint != 1:
        raise ValueError(f"{robot.files.model_path}: the IMU site must be on the base body")
    return base.placement.inverse() * frame.placement
