"""Toe-off: a stance foot rolling about its toe line (the heel lifting) in the whole-body QP.

A flat stance foot is held by six rows J q̈ + J̇v = a_des on its sole frame. On its toes the
foot may pitch about the toe line, so the rows hold instead
  the toe-line centre t (3 rows):   J_t q̈ + J̇_t v = −K_d ṫ + K_p (t_hold − t)      [m/s²]
  roll and yaw (2 rows):            e_iᵀ (J_ω q̈ + J̇_ω v) = −K_d e_iᵀ ω,  i ∈ {x, z} of the sole
  pitch (1 row):                    e_yᵀ (J_ω q̈ + J̇_ω v) = θ̈_des  (the heel's lift), or, with
                                    θ̈_des = None, free: a zero row (0 = 0) keeps the QP's six
                                    rows per loaded foot (warm start)
with J_t = J_v − [r]× J_ω, J̇_t v = J̇_v v + J̇_ω v × r + ω × (ω × r), r the toe-line centre
relative to the sole frame in world axes (the point's classical acceleration at q̈ = 0), and
d/dt(e_iᵀ ω) = e_iᵀ ω̇ because ė_i = ω × e_i is orthogonal to ω. The heel corners carry no
normal force (their f_z bounds are 0), so the CoP sits on the toe line.
"""

from __future__ import annotations

import numpy as np

from controller.wbc.kinematics import FrameMotion, corner_offsets
from quickster_hil.model import RobotModel
from quickster_hil.rotations import skew


def toe_line(corner_offsets_in_sole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(toe-line centre in the sole frame (3,) [m], mask of the heel corners (k,)): the toe
    corners are the ones ahead of the sole origin (x > 0), the heel corners the rest."""
    toe = corner_offsets_in_sole[:, 0] > 0.0
    if toe.sum() < 2 or (~toe).sum() < 1:
        raise ValueError("toe-off needs at least two sole corners ahead of the sole origin and one behind")
    return corner_offsets_in_sole[toe].mean(axis=0), ~toe


class ToeLines:
    """toe_line of each of a robot's feet, computed on first use (a sole without two corners
    ahead of its origin fails only if it is asked to go on its toes)."""

    def __init__(self, robot: RobotModel):
        self.robot, self._lines = robot, {}

    def __call__(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        if side not in self._lines:
            self._lines[side] = toe_line(corner_offsets(self.robot, side))
        return self._lines[side]


def toe_rows(foot: FrameMotion, r_toe_in_sole: np.ndarray, p_toe_hold: np.ndarray | None,
             kp: float, kd: float, pitch_accel: float | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(J (6 x nv), J̇v (6,), a_des (6,)) of a foot on its toes (module docstring).
    p_toe_hold: where the toe-line centre is held [m, world]; None: velocity damping only.
    pitch_accel: θ̈_des about the sole's y axis [rad/s²] (> 0 lifts the heel); None: free."""
    R = foot.R_world_frame
    r = R @ r_toe_in_sole
    v_o, omega = foot.twist_in_world[:3], foot.twist_in_world[3:]
    J_v, J_w = foot.J[:3], foot.J[3:]
    axes = R[:, [0, 2]].T  # the sole's x and z axes, in world
    J = np.zeros((6, foot.J.shape[1]))
    J[:3] = J_v - skew(r) @ J_w
    J[3:5] = axes @ J_w
    drift = np.zeros(6)
    drift[:3] = foot.Jdot_v[:3] + np.cross(foot.Jdot_v[3:], r) + np.cross(omega, np.cross(omega, r))
    drift[3:5] = axes @ foot.Jdot_v[3:]
    a_des = np.zeros(6)
    a_des[:3] = -kd * (v_o + np.cross(omega, r))
    if p_toe_hold is not None:
        a_des[:3] += kp * (p_toe_hold - (foot.p_in_world + r))
    a_des[3:5] = -kd * (axes @ omega)
    if pitch_accel is not None:
        J[5] = R[:, 1] @ J_w
        drift[5] = R[:, 1] @ foot.Jdot_v[3:]
        a_des[5] = pitch_accel
    return J, drift, a_des


def sole_pitch(R_world_sole: np.ndarray) -> float:
    """θ = atan2(−R₂₀, √(R₀₀² + R₁₀²)) [rad] of R = R_z(ψ) R_y(θ) R_x(φ): > 0 with the heel up."""
    return float(np.arctan2(-R_world_sole[2, 0], np.hypot(R_world_sole[0, 0], R_world_sole[1, 0])))
