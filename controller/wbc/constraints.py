"""Constraints of the whole-body QP over x = [q̈, f], each on the block of x it involves.

Floating-base dynamics (equality):  M_u q̈ + h_u = Σ J_{c,u}ᵀ f       (the 6 unactuated rows)
Torques (inequality):             τ = M_a q̈ + h_a − J_{c,a}ᵀ f,  −τ_max ≤ τ ≤ τ_max
Friction pyramid:                 |f_x| ≤ μ f_z,  |f_y| ≤ μ f_z   (flat ground, world axes)
Normal force bounds:              0 ≤ f_z ≤ f_z,max  (ramps at switches; a swinging foot has no f)
Stance foot (loaded feet):        J q̈ + J̇v = a_des, a_des = −K_p e − K_d ė (drift feedback)
Joint limits:                     q + q̇ h + ½ q̈ h² inside the range over a short horizon h
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from controller.wbc.layout import Layout
from controller.wbc.qp_types import INF, Equality, Inequality


def dynamics(layout: Layout, M: np.ndarray, h: np.ndarray, Jc: np.ndarray) -> Equality:
    """Newton–Euler rows of the floating base; Jc stacks the corner point Jacobians (3k x nv)."""
    return Equality(np.concatenate((M[:6], -Jc[:, :6].T), axis=1), -h[:6])


def joint_torques(layout: Layout, M: np.ndarray, h: np.ndarray, Jc: np.ndarray,
                  x: np.ndarray) -> np.ndarray:
    """τ = M_a q̈ + h_a − J_{c,a}ᵀ f  [N m], the actuated rows of the dynamics."""
    qdd, f = x[layout.qdd], x[layout.forces]
    return M[6:] @ qdd + h[6:] - Jc[:, 6:].T @ f


def torque_limits(layout: Layout, M: np.ndarray, h: np.ndarray, Jc: np.ndarray,
                  tau_max: np.ndarray) -> Inequality:
    """−τ_max − h_a ≤ M_a q̈ − J_{c,a}ᵀ f ≤ τ_max − h_a."""
    C = np.concatenate((M[6:], -Jc[:, 6:].T), axis=1)
    return Inequality(C, -tau_max - h[6:], tau_max - h[6:])


def friction_pyramid(layout: Layout, mu: float) -> Inequality:
    """Four rows per corner: ±f_x − μ f_z ≤ 0, ±f_y − μ f_z ≤ 0 (constant, on the forces)."""
    k = layout.num_corners
    C = np.zeros((4 * k, 3 * k))
    for i in range(k):
        for row, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
            C[4 * i + row, 3 * i + axis] = sign
            C[4 * i + row, 3 * i + 2] = -mu
    return Inequality(C, np.full(4 * k, -INF), np.zeros(4 * k), layout.forces)


def normal_force_bounds(layout: Layout, fz_max: np.ndarray) -> Inequality:
    """0 ≤ f_z,i ≤ f_z,max,i for every corner (f_z,max ramps a foot's load at contact switches)."""
    return Inequality(_normal_force_rows(layout), np.zeros(layout.num_corners), np.asarray(fz_max, dtype=float),
                      layout.forces)


@lru_cache(maxsize=None)
def _normal_force_rows(layout: Layout) -> np.ndarray:
    """The rows picking each corner's f_z out of the forces (constant per layout, read-only)."""
    k = layout.num_corners
    C = np.zeros((k, 3 * k))
    C[np.arange(k), 3 * np.arange(k) + 2] = 1.0
    C.flags.writeable = False
    return C


def stance_foot(layout: Layout, J: np.ndarray, Jdot_v: np.ndarray, a_desired: np.ndarray) -> Inequality:
    """Six rows J q̈ = a_des − J̇v on q̈ (l = u: enforced; only loaded feet have them)."""
    rhs = a_desired - Jdot_v
    return Inequality(J, rhs, rhs.copy(), layout.qdd)


def joint_limits(layout: Layout, q: np.ndarray, qd: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                 horizon: float, qdd_max: float) -> Inequality:
    """Joint accelerations that keep every joint inside [q_min, q_max] over `horizon` [s]:
    q + q̇ h + ½ q̈ h² ∈ [q_min, q_max]  ⇒  2 (q_min − q − q̇ h)/h² ≤ q̈ ≤ 2 (q_max − q − q̇ h)/h²,
    relaxed to ±qdd_max so a joint already past a limit is pushed back, never infeasible."""
    n = len(q)
    h2 = horizon * horizon
    step = qd * horizon
    lower = 2.0 * (q_min - q - step) / h2
    upper = 2.0 * (q_max - q - step) / h2
    lower = np.minimum(np.minimum(np.maximum(lower, -qdd_max), qdd_max), upper - 1e-6)
    upper = np.maximum(np.minimum(np.maximum(upper, -qdd_max), qdd_max), lower + 1e-6)
    return Inequality(np.eye(n), lower, upper, slice(6, 6 + n))
