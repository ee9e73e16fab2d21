"""Constraints of the whole-body QP over x = [q̈, f].

Floating-base dynamics (equality):  M_u q̈ + h_u = Σ J_{c,u}ᵀ f       (the 6 unactuated rows)
Torques (inequality):             τ = M_a q̈ + h_a − J_{c,a}ᵀ f,  −τ_max ≤ τ ≤ τ_max
Friction pyramid:                 |f_x| ≤ μ f_z,  |f_y| ≤ μ f_z   (flat ground, world axes)
Normal force bounds:              0 ≤ f_z ≤ f_z,max  (0 for a swinging foot; ramps at switches)
Stance foot (switchable rows):    J q̈ + J̇v = a_des, a_des = −K_p e − K_d ė (drift feedback)
Joint limits:                     q + q̇ h + ½ q̈ h² inside the range over a short horizon h
"""

from __future__ import annotations

import numpy as np

from controller.wbc.layout import Layout
from controller.wbc.qp_types import INF, Equality, Inequality


def dynamics(layout: Layout, M: np.ndarray, h: np.ndarray, Jc: np.ndarray) -> Equality:
    """Newton–Euler rows of the floating base; Jc stacks the corner point Jacobians (3k x nv)."""
    A = np.hstack([M[:6], -Jc[:, :6].T])
    return Equality(A, -h[:6])


def joint_torques(layout: Layout, M: np.ndarray, h: np.ndarray, Jc: np.ndarray,
                  x: np.ndarray) -> np.ndarray:
    """τ = M_a q̈ + h_a − J_{c,a}ᵀ f  [N m], the actuated rows of the dynamics."""
    qdd, f = x[layout.qdd], x[layout.forces]
    return M[6:] @ qdd + h[6:] - Jc[:, 6:].T @ f


def torque_limits(layout: Layout, M: np.ndarray, h: np.ndarray, Jc: np.ndarray,
                  tau_max: np.ndarray) -> Inequality:
    C = np.hstack([M[6:], -Jc[:, 6:].T])
    return Inequality(C, -tau_max - h[6:], tau_max - h[6:])


def friction_pyramid(layout: Layout, mu: float) -> Inequality:
    """Four rows per corner: ±f_x − μ f_z ≤ 0, ±f_y − μ f_z ≤ 0 (constant matrix)."""
    k = layout.num_corners
    C = np.zeros((4 * k, layout.n))
    for i in range(k):
        col = layout.nv + 3 * i
        for row, (axis, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
            C[4 * i + row, col + axis] = sign
            C[4 * i + row, col + 2] = -mu
    return Inequality(C, np.full(4 * k, -INF), np.zeros(4 * k))


def normal_force_bounds(layout: Layout, fz_max: np.ndarray) -> Inequality:
    """0 ≤ f_z,i ≤ f_z,max,i for every corner (f_z,max = 0 takes a corner out of contact)."""
    k = layout.num_corners
    C = np.zeros((k, layout.n))
    C[np.arange(k), layout.nv + 3 * np.arange(k) + 2] = 1.0
    return Inequality(C, np.zeros(k), np.asarray(fz_max, dtype=float))


def stance_foot(layout: Layout, J: np.ndarray, Jdot_v: np.ndarray, a_desired: np.ndarray,
                active: bool) -> Inequality:
    """Six rows J q̈ = a_des − J̇v, enforced (l = u) when `active`, else free (±INF)."""
    C = np.zeros((6, layout.n))
    C[:, layout.qdd] = J
    if active:
        rhs = a_desired - Jdot_v
        return Inequality(C, rhs, rhs.copy())
    return Inequality(C, np.full(6, -INF), np.full(6, INF))


def joint_limits(layout: Layout, q: np.ndarray, qd: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                 horizon: float, qdd_max: float) -> Inequality:
    """Joint accelerations that keep every joint inside [q_min, q_max] over `horizon` [s]:
    q + q̇ h + ½ q̈ h² ∈ [q_min, q_max]  ⇒  2 (q_min − q − q̇ h)/h² ≤ q̈ ≤ 2 (q_max − q − q̇ h)/h²,
    relaxed to ±qdd_max so a joint already past a limit is pushed back, never infeasible."""
    n = len(q)
    C = np.zeros((n, layout.n))
    C[np.arange(n), 6 + np.arange(n)] = 1.0
    h2 = horizon * horizon
    lower = 2.0 * (q_min - q - qd * horizon) / h2
    upper = 2.0 * (q_max - q - qd * horizon) / h2
    lower = np.minimum(np.clip(lower, -qdd_max, qdd_max), upper - 1e-6)
    upper = np.maximum(np.clip(upper, -qdd_max, qdd_max), lower + 1e-6)
    return Inequality(C, lower, upper)


def stack_corner_jacobians(jacobians: list[np.ndarray]) -> np.ndarray:
    """Jc (3k x nv) from the k corner point Jacobians, in Layout corner order."""
    return np.vstack(jacobians)
