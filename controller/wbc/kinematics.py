"""Per-tick rigid-body terms from Pinocchio, computed once and shared by every task.

After `update(q, v)`: mass matrix M and bias h (M q̈ + h = Sᵀτ + Σ Jcᵀ f), CoM c, its velocity,
Jacobian and drift (J̇_c v), centroidal momentum matrix A_g with momentum h_g and drift
Ȧ_g v (about the CoM, world-aligned), and frame Jacobians/drifts on demand. Jacobians are
LOCAL_WORLD_ALIGNED: rows map v to [linear; angular] velocity in world axes. "Drift" is the
classical acceleration at q̈ = 0 (includes ω × v for points), so a = J q̈ + J̇v.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from quickster_hil.model import RobotModel

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class FrameMotion:
    """One frame's pose, twist, Jacobian and drift, all in world axes."""

    p_in_world: np.ndarray  # m
    R_world_frame: np.ndarray
    twist_in_world: np.ndarray  # [v (m/s), ω (rad/s)]
    J: np.ndarray  # 6 x nv
    Jdot_v: np.ndarray  # [m/s², rad/s²], classical


class RigidBodyTerms:
    """Pinocchio model + data, refreshed once per tick."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.nv = robot.nv
        self.mass = robot.total_mass
        self._a0 = np.zeros(self.nv)
        self._cache: dict[int, FrameMotion] = {}
        self.q = np.zeros(robot.nq)
        self.v = np.zeros(robot.nv)

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        model, data = self.model, self.data
        self.q, self.v = q, v
        pin.computeAllTerms(model, data, q, v)  # FK, M, nle, J, com, Jcom, Ag, hg
        pin.forwardKinematics(model, data, q, v, self._a0)  # data.a = drift accelerations
        pin.computeCentroidalMomentumTimeVariation(model, data)  # data.dhg = Ȧ_g v
        pin.updateFramePlacements(model, data)
        M = data.M
        self.M = np.triu(M) + np.triu(M, 1).T
        self.h = data.nle.copy()
        self.com = data.com[0].copy()
        self.Jcom = data.Jcom.copy()
        self.v_com = data.vcom[0].copy()
        self.Ag = data.Ag.copy()  # 6 x nv, rows [linear; angular]
        self.hg = np.array(data.hg)  # [m v_c; k_c] about the CoM
        self.dAg_v = np.array(data.dhg)
        self.com_drift = self.dAg_v[:3] / self.mass  # J̇_c v
        self._cache.clear()

    def frame(self, frame_id: int) -> FrameMotion:
        """Pose, twist, Jacobian and drift of a frame (cached for this tick)."""
        cached = self._cache.get(frame_id)
        if cached is not None:
            return cached
        model, data = self.model, self.data
        oMf = data.oMf[frame_id]
        J = pin.getFrameJacobian(model, data, frame_id, LWA)
        twist = pin.getFrameVelocity(model, data, frame_id, LWA)
        acc = pin.getFrameClassicalAcceleration(model, data, frame_id, LWA)
        motion = FrameMotion(oMf.translation.copy(), oMf.rotation.copy(),
                             np.concatenate([twist.linear, twist.angular]), J,
                             np.concatenate([acc.linear, acc.angular]))
        self._cache[frame_id] = motion
        return motion

    def point(self, frame_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, J, J̇v) of a frame origin as a point: linear rows only."""
        f = self.frame(frame_id)
        return f.p_in_world, f.twist_in_world[:3], f.J[:3], f.Jdot_v[:3]
