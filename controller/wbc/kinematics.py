"""Per-tick rigid-body terms from Pinocchio, computed once and shared by every task.

After `update(q, v)` (one computeAllTerms pass): mass matrix M and bias h (M q̈ + h = Sᵀτ +
Σ Jcᵀ f), CoM c, its velocity, Jacobian and drift (J̇_c v), centroidal momentum matrix A_g with
momentum h_g and drift Ȧ_g v (about the CoM, world-aligned); frame Jacobians/drifts and the
sole corners on demand, cached for the tick. Jacobians are LOCAL_WORLD_ALIGNED: rows map v to
[linear; angular] velocity in world axes. "Drift" is the classical acceleration at q̈ = 0
(includes ω × v for points), so a = J q̈ + J̇v. The corner Jacobians come from the sole frame's
6D Jacobian in one product instead of one Pinocchio frame query per corner.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple, TypeVar

import numpy as np
import pinocchio as pin

from quickster_hil.model import RobotModel
from quickster_hil.robot import SIDES

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
T = TypeVar("T")


def _point_map_basis() -> tuple[np.ndarray, np.ndarray]:
    """(E₀, E_r) with vec(E(r)) = E₀ + E_r r (row-major) for E(r) = [I₃, −[r]×], the 3 x 6 map
    from a frame's twist [v; ω] to the velocity v + ω × r of the point at offset r."""
    E_r = np.zeros((18, 3))
    # −[r]× = [[0, z, −y], [−z, 0, x], [y, −x, 0]] in columns 3..5
    for row, col, axis, sign in ((0, 4, 2, 1.0), (0, 5, 1, -1.0), (1, 3, 2, -1.0),
                                 (1, 5, 0, 1.0), (2, 3, 1, 1.0), (2, 4, 0, -1.0)):
        E_r[6 * row + col, axis] = sign
    return np.hstack([np.eye(3), np.zeros((3, 3))]).reshape(-1), E_r


_E0, _E_R = _point_map_basis()


@dataclass
class FrameMotion:
    """One frame's pose, twist, Jacobian and drift, all in world axes."""

    p_in_world: np.ndarray  # m
    R_world_frame: np.ndarray
    twist_in_world: np.ndarray  # [v (m/s), ω (rad/s)]
    J: np.ndarray  # 6 x nv
    Jdot_v: np.ndarray  # [m/s², rad/s²], classical


class CornerPoints(NamedTuple):
    """The k sole corners of one foot: positions (k, 3) [m] and stacked point Jacobians (3k x nv)."""

    p_in_world: np.ndarray
    J: np.ndarray


class RigidBodyTerms:
    """Pinocchio model + data, refreshed once per tick."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.nv = robot.nv
        self.mass = robot.total_mass
        self._upper = np.triu(np.ones((self.nv, self.nv), dtype=bool))
        self._corner_offsets = {s: corner_offsets(robot, s) for s in SIDES}
        self._cache: dict[int, FrameMotion] = {}
        self._memo: dict[object, object] = {}
        self.q = np.zeros(robot.nq)
        self.v = np.zeros(robot.nv)

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        model, data = self.model, self.data
        self.q, self.v = q, v
        # FK with data.a = the drift accelerations (q̈ = 0), M, nle, J, com, Jcom, Ag, hg
        pin.computeAllTerms(model, data, q, v)
        pin.computeCentroidalMomentumTimeVariation(model, data)  # data.dhg = Ȧ_g v, from data.a
        pin.updateFramePlacements(model, data)
        M = data.M
        self.M = np.where(self._upper, M, M.T)  # Pinocchio documents only the upper triangle
        self.h = data.nle.copy()
        self.com = data.com[0].copy()
        self.Jcom = data.Jcom.copy()
        self.v_com = data.vcom[0].copy()
        self.Ag = data.Ag.copy()  # 6 x nv, rows [linear; angular]
        self.hg = data.hg.vector.copy()  # [m v_c; k_c] about the CoM
        self.dAg_v = data.dhg.vector.copy()
        self.com_drift = self.dAg_v[:3] / self.mass  # J̇_c v
        self._cache.clear()
        self._memo.clear()

    def frame(self, frame_id: int) -> FrameMotion:
        """Pose, twist, Jacobian and drift of a frame (cached for this tick)."""
        cached = self._cache.get(frame_id)
        if cached is not None:
            return cached
        model, data = self.model, self.data
        X = data.oMf[frame_id].homogeneous  # a fresh 4 x 4 array
        J = pin.getFrameJacobian(model, data, frame_id, LWA)
        motion = FrameMotion(X[:3, 3], X[:3, :3], J @ self.v, J,  # twist = J v (getFrameVelocity's)
                             pin.getFrameClassicalAcceleration(model, data, frame_id, LWA).vector.copy())
        self._cache[frame_id] = motion
        return motion

    def point(self, frame_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, v, J, J̇v) of a frame origin as a point: linear rows only."""
        f = self.frame(frame_id)
        return f.p_in_world, f.twist_in_world[:3], f.J[:3], f.Jdot_v[:3]

    def corners(self, side: str) -> CornerPoints:
        """The sole corners of one foot, from its sole frame in one pass (cached for this tick)."""
        return self.memo(("corners", side), lambda: points_on_frame(
            self.frame(self.robot.sole_frame[side]), self._corner_offsets[side]))

    def memo(self, key: object, compute: Callable[[], T]) -> T:
        """compute() once per tick: a cache for values derived from these terms."""
        if key not in self._memo:
            self._memo[key] = compute()
        return self._memo[key]


def points_on_frame(frame: FrameMotion, r_in_frame: np.ndarray) -> CornerPoints:
    """Points rigidly attached to a frame, at offsets r_in_frame (k, 3) in the frame's axes:
    r = R r_local,  p = p_frame + r,  J_p = [I₃, −[r]×] J  (v_p = v + ω × r), all k at once."""
    r = r_in_frame @ frame.R_world_frame.T
    E = (_E0 + r @ _E_R.T).reshape(3 * len(r), 6)
    return CornerPoints(frame.p_in_world + r, E @ frame.J)


def corner_offsets(robot: RobotModel, side: str) -> np.ndarray:
    """Sole-corner positions in the sole frame (k, 3) [m]; corners and sole share one body."""
    model = robot.model
    sole = model.frames[robot.sole_frame[side]]
    offsets = []
    for fid in robot.corner_frames[side]:
        corner = model.frames[fid]
        if corner.parentJoint != sole.parentJoint:
            raise ValueError(f"corner frame {corner.name!r} is not on the body of sole {sole.name!r}")
        offsets.append((sole.placement.inverse() * corner.placement).translation)
    return np.array(offsets)
