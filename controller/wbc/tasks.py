"""Weighted tasks of the whole-body QP, each a cost on its own block of x = [q̈, f].

Motion tasks:  min ‖J q̈ + J̇v − a_des‖²_W   (a_des from a PD law on the task error), on q̈
Force tasks:   min ‖D f − r‖²_W            (CoP placement), on f
Regularisation and joint-space posture are diagonal `Objective`s.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.wbc.layout import Layout
from controller.wbc.qp_types import Objective, Residual


def pd_acceleration(error: np.ndarray, error_rate: np.ndarray, a_ff: float | np.ndarray,
                    kp: float | np.ndarray, kd: float | np.ndarray) -> np.ndarray:
    """a_des = a_ff + Kp e + Kd ė  (e = desired − actual)."""
    return a_ff + kp * error + kd * error_rate


def orientation_error(R_desired: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector (world axes) taking R to R_desired: log(R_des Rᵀ) [rad].

    pin.log3 is the same map as quickster_hil.rotations.log_so3 (to ~1e-17) at 1/30 of its cost.
    """
    return pin.log3(R_desired @ R.T)


def motion_task(layout: Layout, J: np.ndarray, Jdot_v: np.ndarray, a_desired: np.ndarray,
                weight: float | np.ndarray) -> Residual:
    """min ½ ‖J q̈ + J̇v − a_des‖²_W: the residual J q̈ − (a_des − J̇v) on the q̈ block."""
    r = a_desired - Jdot_v
    w = weight if isinstance(weight, np.ndarray) else np.full(len(r), weight)
    return Residual(J, r, w, layout.qdd)


def joint_acceleration_task(joints: slice, qdd_desired: np.ndarray, weight: np.ndarray) -> Objective:
    """min ½ ‖q̈[joints] − q̈_des‖²_W: a diagonal task on a block of joints (H = W, c = −W q̈_des)."""
    return Objective(weight, -weight * qdd_desired, joints)


def cop_task(layout: Layout, sides: tuple[str, ...], p_corners_in_world: np.ndarray,
             r_cop_desired: np.ndarray, weight: float) -> Residual:
    """Centre of pressure of the forces on `sides` at r_des (world x-y).

    CoP = Σ pᵢ fz,ᵢ / Σ fz,ᵢ, so CoP = r_des ⇔ Σ (pᵢ,xy − r_des) fz,ᵢ = 0: two rows D f = 0
    linear in the corner normal forces, minimised in least squares [N m]. One side: that
    foot's CoP; both sides: the net CoP (double support). p_corners_in_world lists the
    corners of `sides`.
    """
    k = layout.corners_per_foot
    D = np.zeros((2, 3 * layout.num_corners))
    for i, side in enumerate(sides):
        foot = layout.foot_forces(side)
        fz = slice(foot.start - layout.nv + 2, foot.stop - layout.nv, 3)
        D[:, fz] = (p_corners_in_world[i * k:(i + 1) * k, :2] - r_cop_desired[None, :2]).T
    return Residual(D, np.zeros(2), np.full(2, weight), layout.forces)


def regularization(layout: Layout, qdd_weight: float, force_weight: float,
                   f_previous: np.ndarray | None = None, force_rate_weight: float = 0.0) -> Objective:
    """½ w_q ‖q̈‖² + ½ w_f ‖f‖² + ½ w_df ‖f − f_prev‖²: keeps H positive definite and spreads
    load over the corners (centring the CoP unless a CoP task says otherwise)."""
    diag = np.empty(layout.n)
    diag[layout.qdd] = qdd_weight
    diag[layout.forces] = force_weight + force_rate_weight
    c = np.zeros(layout.n)
    if f_previous is not None and force_rate_weight > 0:
        c[layout.forces] = -force_rate_weight * f_previous
    return Objective(diag, c)


def frame_orientation_acceleration(R_desired: np.ndarray, R: np.ndarray, omega: np.ndarray,
                                   omega_desired: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """Desired angular acceleration [rad/s²] of a frame tracking R_des (world axes):
    α_des = Kp log(R_des Rᵀ) + Kd (ω_des − ω)."""
    return kp * orientation_error(R_desired, R) + kd * (omega_desired - omega)
