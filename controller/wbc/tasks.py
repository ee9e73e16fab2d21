"""Weighted tasks of the whole-body QP, each an `Objective` over x = [q̈, f].

Motion tasks:  min ‖J q̈ + J̇v − a_des‖²_W   (a_des from a PD law on the task error)
Force tasks:   min ‖D f − r‖²_W            (CoP placement, force regularisation)
"""

from __future__ import annotations

import numpy as np

from controller.wbc.layout import Layout
from controller.wbc.qp_types import Objective, least_squares
from quickster_hil.rotations import log_so3


def pd_acceleration(error: np.ndarray, error_rate: np.ndarray, a_ff: np.ndarray,
                    kp: float | np.ndarray, kd: float | np.ndarray) -> np.ndarray:
    """a_des = a_ff + Kp e + Kd ė  (e = desired − actual)."""
    return a_ff + kp * error + kd * error_rate


def orientation_error(R_desired: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector (world axes) taking R to R_desired: log(R_des Rᵀ) [rad]."""
    return log_so3(R_desired @ R.T)


def motion_task(layout: Layout, J: np.ndarray, Jdot_v: np.ndarray, a_desired: np.ndarray,
                weight: float | np.ndarray) -> Objective:
    """min ‖J q̈ + J̇v − a_des‖²_W, J being rows over v (padded with zeros for the forces)."""
    H = np.zeros((layout.n, layout.n))
    c = np.zeros(layout.n)
    block = least_squares(J, a_desired - Jdot_v, weight)
    H[layout.qdd, layout.qdd] = block.H
    c[layout.qdd] = block.c
    return Objective(H, c)


def joint_acceleration_task(layout: Layout, v_indices: np.ndarray, qdd_desired: np.ndarray,
                            weight: float | np.ndarray) -> Objective:
    """min ‖q̈[idx] − q̈_des‖²_W: a diagonal task on selected joints."""
    H = np.zeros((layout.n, layout.n))
    c = np.zeros(layout.n)
    w = np.broadcast_to(np.asarray(weight, dtype=float), v_indices.shape)
    H[v_indices, v_indices] = w
    c[v_indices] = -w * qdd_desired
    return Objective(H, c)


def cop_task(layout: Layout, sides: tuple[str, ...], p_corners_in_world: np.ndarray,
             r_cop_desired: np.ndarray, weight: float) -> Objective:
    """Centre of pressure of the forces on `sides` at r_des (world x-y).

    CoP = Σ pᵢ fz,ᵢ / Σ fz,ᵢ, so CoP = r_des ⇔ Σ (pᵢ,xy − r_des) fz,ᵢ = 0: two rows linear in
    the corner normal forces, minimised in least squares [N m]. One side: that foot's CoP;
    both sides: the net CoP (double support). p_corners_in_world lists the corners of `sides`.
    """
    k = layout.corners_per_foot
    D = np.zeros((2, layout.n))
    for i, side in enumerate(sides):
        cols = np.arange(layout.foot_forces(side).start + 2, layout.foot_forces(side).stop, 3)
        D[:, cols] = (p_corners_in_world[i * k:(i + 1) * k, :2] - r_cop_desired[None, :2]).T
    return least_squares(D, np.zeros(2), weight)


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
    return Objective(np.diag(diag), c)


def frame_orientation_acceleration(R_desired: np.ndarray, R: np.ndarray, omega: np.ndarray,
                                   omega_desired: np.ndarray, kp: float, kd: float) -> np.ndarray:
    """Desired angular acceleration [rad/s²] of a frame tracking R_des (world axes)."""
    return pd_acceleration(orientation_error(R_desired, R), omega_desired - omega, np.zeros(3), kp, kd)
