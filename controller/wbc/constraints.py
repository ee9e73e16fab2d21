"""Constraints of the whole-body QP over x = [q̈, f], each on the block of x it involves.

Floating-base dynamics (equality):  M_u q̈ + h_u = Σ J_{c,u}ᵀ f       (the 6 unactuated rows)
Torques (inequality):             τ = M_a q̈ + h_a − J_{c,a}ᵀ f,  −τ_max ≤ τ ≤ τ_max
Friction pyramid:                 |f_x| ≤ μ f_z,  |f_y| ≤ μ f_z   (flat ground, world axes)
Normal force bounds (bound):      0 ≤ f_z ≤ f_z,max  (ramps at switches; a swinging foot has no f)
Stance foot (equality):           J q̈ + J̇v = a_des, a_des = −K_p e − K_d ė (drift feedback)
Joint limits (bound):             q + q̇ h + ½ q̈ h² inside the range over a short horizon h
                                  (relaxed to contain q̈ = 0 when the QP has no solution with them)

Bounds on single variables are `Bound`s (proxsuite box constraints), not matrix rows: the dense
solver then factorises 45 inequality rows instead of 110 in double support.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from controller.wbc.layout import Layout
from controller.wbc.qp_types import INF, Bound, Equality, Inequality, QPProblem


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


def normal_force_bounds(layout: Layout, fz_max: np.ndarray) -> Bound:
    """0 ≤ f_z,i ≤ f_z,max,i for every corner (f_z,max ramps a foot's load at contact switches);
    f_x, f_y are left to the friction pyramid."""
    lower, upper = _force_bound_template(layout)
    lower, upper = lower.copy(), upper.copy()
    upper[2::3] = fz_max
    return Bound(lower, upper, layout.forces)


@lru_cache(maxsize=None)
def _force_bound_template(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """(l, u) over the forces with f_x, f_y free and 0 ≤ f_z ≤ 0 (read-only; copied per tick)."""
    lower = np.tile([-INF, -INF, 0.0], layout.num_corners)
    upper = np.tile([INF, INF, 0.0], layout.num_corners)
    lower.flags.writeable = upper.flags.writeable = False
    return lower, upper


def stance_foot(layout: Layout, J: np.ndarray, Jdot_v: np.ndarray, a_desired: np.ndarray) -> Equality:
    """Six rows J q̈ = a_des − J̇v on q̈ (only loaded feet have them)."""
    return Equality(J, a_desired - Jdot_v, layout.qdd)


def joint_limits(layout: Layout, q: np.ndarray, qd: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                 horizon: float, qdd_max: float) -> Bound:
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
    return Bound(lower, upper, slice(layout.nv - n, layout.nv))


def relax_joint_limits(problem: QPProblem, joints: slice) -> QPProblem:
    """The problem with every joint's acceleration bounds widened to contain q̈ = 0:
    min(l, 0) ≤ q̈ ≤ max(u, 0) on x[joints].

    The joint-limit bounds can ask for more acceleration than the torque limits allow: a joint
    moving fast toward its limit, or already past it, must be pushed back at up to qdd_max. With
    several such joints at once (seen: a 30 N·s side push while walking on straight legs, the
    stance knee at its minimum angle, the swing hip at 7–14 rad/s) the QP has no solution, and
    the controller would hold, then damp, and the robot falls. Relaxed, a joint that had to be
    pushed back may instead coast for the tick (q̈ = 0: a joint moving toward its limit keeps its
    speed); bounds that already contained 0 and everything else are unchanged.
    """
    lb, ub = problem.lb.copy(), problem.ub.copy()
    lb[joints] = np.minimum(lb[joints], 0.0)
    ub[joints] = np.maximum(ub[joints], 0.0)
    return problem._replace(lb=lb, ub=ub)
