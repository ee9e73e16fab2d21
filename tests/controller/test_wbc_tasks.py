"""Task math of the whole-body QP: Jacobians and drifts against finite differences, each motion
task reproduces its desired acceleration, the CoP task places the CoP (the assembler:
test_qp_assemble.py).

Finite differences run along q(t) = q ⊕ t w (pin.integrate) for a random w. Along that curve
the generalised velocity is constant, q̈ = 0, so a task quantity x(t) has ẋ(0) = J w and
ẍ(0) = J̇w — the drift the controller computes with v = w. Rotations are differentiated with
ω ≈ log(R(t+ε) R(t−ε)ᵀ) / 2ε (world axes).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.status import forces_cop
from controller.wbc import tasks as T
from controller.wbc.constraints import normal_force_bounds
from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.qp_types import Equality, assemble, sum_costs
from controller.wbc.references import ComReference, FrameReference
from controller.wbc.solver import SolverSettings, WarmStartedQP
from controller.wbc.whole_body import WbcConfig, WbcWeights, WholeBodyController
from quickster_hil.model import load_model
from scenarios import scenario

EPS = 1e-4  # finite-difference step [s]


@pytest.fixture(scope="module")
def robot():
    return load_model()


@pytest.fixture(scope="module", params=["mid_swing_fast", "single_support_right"])
def state(robot, request):
    """(q, w, terms at (q, w)) for a canonical posture and a random velocity w."""
    q = scenario(robot, request.param).q
    w = np.random.default_rng(7).normal(scale=0.5, size=robot.nv)
    terms = RigidBodyTerms(robot)
    terms.update(q, w)
    return q, w, terms


def along(robot, q, w, quantity, steps=(-1, 0, 1), scale=EPS):
    """quantity(terms at q ⊕ t w) for t = step · scale."""
    out = []
    for k in steps:
        terms = RigidBodyTerms(robot)
        terms.update(pin.integrate(robot.model, q, k * scale * w), w)
        out.append(np.asarray(quantity(terms), dtype=float))
    return out


def rate_and_drift(robot, q, w, quantity):
    """(ẋ, ẍ) at t = 0 by central differences."""
    before, now, after = along(robot, q, w, quantity)
    return (after - before) / (2 * EPS), (after - 2 * now + before) / EPS**2


def angular_rate_and_drift(robot, q, w, rotation):
    """(ω, ω̇) of a rotation R(t) by central differences of log(R(t+ε) R(t−ε)ᵀ)."""
    R = along(robot, q, w, rotation, steps=(-2, -1, 0, 1, 2))
    omega = [pin.log3(R[i + 1] @ R[i - 1].T) / (2 * EPS) for i in (1, 2, 3)]
    return omega[1], (omega[2] - omega[0]) / (2 * EPS)


def frames(robot):
    return {"left sole": robot.sole_frame["left"], "right sole": robot.sole_frame["right"],
            "pelvis": robot.base_frame, "chest": robot.chest_frame}


def test_frame_jacobians_and_drifts_match_finite_differences(robot, state):
    q, w, terms = state
    for name, fid in frames(robot).items():
        f = terms.frame(fid)
        v, a = rate_and_drift(robot, q, w, lambda t: t.frame(fid).p_in_world)
        np.testing.assert_allclose(f.J[:3] @ w, v, rtol=1e-6, atol=1e-7, err_msg=name)
        np.testing.assert_allclose(f.twist_in_world[:3], v, rtol=1e-6, atol=1e-7, err_msg=name)
        np.testing.assert_allclose(f.Jdot_v[:3], a, rtol=1e-6, atol=1e-6, err_msg=name)
        omega, alpha = angular_rate_and_drift(robot, q, w, lambda t: t.frame(fid).R_world_frame)
        np.testing.assert_allclose(f.J[3:] @ w, omega, rtol=1e-6, atol=1e-7, err_msg=name)
        np.testing.assert_allclose(f.Jdot_v[3:], alpha, rtol=1e-6, atol=1e-6, err_msg=name)


def test_corner_jacobians_match_finite_differences_and_pinocchio(robot, state):
    q, w, terms = state
    for side in ("left", "right"):
        corners = terms.corners(side)
        v, _ = rate_and_drift(robot, q, w, lambda t: t.corners(side).p_in_world)
        np.testing.assert_allclose((corners.J @ w).reshape(-1, 3), v, rtol=1e-6, atol=1e-7)
        for i, fid in enumerate(robot.corner_frames[side]):
            p, _, J, _ = terms.point(fid)
            np.testing.assert_allclose(corners.p_in_world[i], p, atol=1e-12)
            np.testing.assert_allclose(corners.J[3 * i:3 * i + 3], J, atol=1e-12)


def test_com_jacobian_and_drift_match_finite_differences(robot, state):
    q, w, terms = state
    v, a = rate_and_drift(robot, q, w, lambda t: t.com)
    np.testing.assert_allclose(terms.Jcom @ w, v, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(terms.v_com, v, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(terms.com_drift, a, rtol=1e-6, atol=1e-6)


def test_centroidal_momentum_and_its_drift_match_finite_differences(robot, state):
    """h_g = A_g v; d/dt h_g = Ȧ_g v along q̈ = 0; linear part = m ċ."""
    q, w, terms = state
    np.testing.assert_allclose(terms.Ag @ w, terms.hg, rtol=1e-12, atol=1e-10)
    v_com, _ = rate_and_drift(robot, q, w, lambda t: t.com)
    np.testing.assert_allclose(terms.hg[:3], terms.mass * v_com, rtol=1e-6, atol=1e-6)
    dh, _ = rate_and_drift(robot, q, w, lambda t: t.hg)
    np.testing.assert_allclose(terms.dAg_v, dh, rtol=1e-6, atol=1e-5)


def test_leg_length_row_matches_finite_differences(robot, state):
    q, w, terms = state
    wbc = WholeBodyController(robot)
    for side in ("left", "right"):
        J, Jdot_v = wbc.leg_length_row(terms, side)
        v, a = rate_and_drift(robot, q, w, lambda t: wbc.legs.kinematics(t, side).l)
        np.testing.assert_allclose(J @ w, [v], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(Jdot_v, [a], rtol=1e-6, atol=1e-6)


def targets_at_current_state(wbc: WholeBodyController, terms: RigidBodyTerms, side: str):
    """References at the current state (pose and velocity) plus a feed-forward where the task
    has one, so every feedback term vanishes."""
    robot = wbc.robot
    sole, pelvis, chest = (terms.frame(robot.sole_frame[side]), terms.frame(robot.base_frame),
                           terms.frame(robot.chest_frame))
    swing = FrameReference(sole.p_in_world, sole.R_world_frame, sole.twist_in_world[:3], A_FF[:3],
                           sole.twist_in_world[3:], A_FF[3:])
    refs = scenario(robot, "standing").refs
    refs.pelvis = FrameReference(pelvis.p_in_world, pelvis.R_world_frame, omega=pelvis.twist_in_world[3:],
                                 alpha=A_FF[3:])
    refs.chest_R = chest.R_world_frame
    refs.com = ComReference(terms.com, terms.v_com, A_FF[:3])
    refs.pelvis_height = float(pelvis.p_in_world[2])
    refs.leg_length_accel = {side: 0.7}
    refs.q_posture = terms.q[7:].copy()
    return swing, refs


A_FF = np.array([0.3, -0.2, 0.5, 0.4, -0.1, 0.2])  # feed-forward [m/s², rad/s²]


def motion_tasks(wbc: WholeBodyController, terms: RigidBodyTerms, side: str):
    """(name, Residual, its drift J̇v, the a_des expected at the target) of every motion task."""
    g, robot = wbc.config.gains, wbc.robot
    sole, pelvis, chest = (terms.frame(robot.sole_frame[side]), terms.frame(robot.base_frame),
                           terms.frame(robot.chest_frame))
    swing, refs = targets_at_current_state(wbc, terms, side)
    pelvis_task, chest_task = wbc.orientation_objectives(terms, refs)
    com, height, momentum, leg = wbc.balance_objectives(terms, refs)
    return [("swing foot", wbc.swing_objective(terms, swing, side), sole.Jdot_v, A_FF),
            ("pelvis orientation", pelvis_task, pelvis.Jdot_v[3:], A_FF[3:]),
            ("chest orientation", chest_task, chest.Jdot_v[3:], -g.orientation_kd * chest.twist_in_world[3:]),
            ("CoM", com, terms.com_drift, A_FF[:3]),
            ("pelvis height", height, pelvis.Jdot_v[2:3], [-g.height_kd * pelvis.twist_in_world[2]]),
            ("angular momentum", momentum, terms.dAg_v[3:], -g.angular_momentum_kd * terms.hg[3:]),
            ("leg length", leg, wbc.leg_length_row(terms, side)[1], [0.7])]


@pytest.mark.parametrize("side", ["left", "right"])
def test_each_motion_task_is_zero_at_its_target_and_reproduced_by_the_qp(robot, state, side):
    """At the target a_des = r + J̇v is the feed-forward (feedback terms vanish); a QP of that
    task and a tiny regularisation then gives J q̈ + J̇v = a_des (the task has full row rank)."""
    _, _, terms = state
    wbc = WholeBodyController(robot, WbcConfig(weights=WbcWeights(angular_momentum=0.05)))  # every task on
    L = wbc.layout
    for name, task, drift, a_expected in motion_tasks(wbc, terms, side):
        assert task.at == L.qdd, name
        np.testing.assert_allclose(task.r + drift, a_expected, rtol=1e-12, atol=1e-9, err_msg=name)
        H, g = sum_costs(L.n, [task, T.regularization(L, 1e-9, 1e-9)])
        qdd = np.linalg.solve(H, -g)[L.qdd]
        np.testing.assert_allclose(task.J @ qdd + drift, a_expected, rtol=1e-6, atol=1e-6, err_msg=name)


def test_a_zero_momentum_weight_leaves_the_momentum_task_out(robot, state):
    """The default weight 0 builds no angular-momentum row; a positive weight builds its 3 rows."""
    _, _, terms = state
    for weight, rows in ((0.0, [3, 1, 1]), (0.05, [3, 1, 3, 1])):  # CoM, height, (momentum,) leg
        wbc = WholeBodyController(robot, WbcConfig(weights=WbcWeights(angular_momentum=weight)))
        _, refs = targets_at_current_state(wbc, terms, "left")
        assert [len(o.r) for o in wbc.balance_objectives(terms, refs)] == rows, weight


def test_a_swinging_legs_joints_get_the_swing_leg_posture_weight(robot, state):
    """With the right foot swinging, its six leg joints are weighted `swing_leg_posture` (0 by
    default), the left leg's `posture`; in double support both legs get `posture`."""
    _, _, terms = state
    wbc = WholeBodyController(robot)
    w = wbc.config.weights
    swing, refs = targets_at_current_state(wbc, terms, "right")
    refs.swing = {"left": None, "right": swing}
    right, left = (wbc.leg_joints[s] for s in ("right", "left"))
    (task,) = wbc.posture_objectives(terms, refs)
    assert len(right) == 6 and np.all(task.H[right] == w.swing_leg_posture) and w.swing_leg_posture == 0.0
    assert np.all(task.H[left] == w.posture)
    refs.swing = {"left": None, "right": None}
    (task,) = wbc.posture_objectives(terms, refs)
    assert np.all(task.H[right] == w.posture) and np.all(task.H[left] == w.posture)


def test_posture_task_is_zero_at_its_target_and_reproduced_by_the_qp(robot, state):
    """q_des = q: q̈_des = −K_d q̇ on every joint, the base left free."""
    _, _, terms = state
    wbc = WholeBodyController(robot)
    L = wbc.layout
    _, refs = targets_at_current_state(wbc, terms, "left")
    H, g = sum_costs(L.n, [*wbc.posture_objectives(terms, refs), T.regularization(L, 1e-9, 1e-9)])
    qdd = np.linalg.solve(H, -g)[L.qdd]
    np.testing.assert_allclose(qdd[6:], -wbc.config.gains.posture_kd * terms.v[6:], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(qdd[:6], 0.0, atol=1e-12)


def test_motion_tasks_pull_toward_displaced_targets(robot):
    """At rest, targets Δp and δ (rotation vector) away give a_des = K_p [Δp; δ] (sign check)."""
    s = scenario(robot, "standing")
    terms = RigidBodyTerms(robot)
    terms.update(s.q, s.v)
    wbc = WholeBodyController(robot)
    g = wbc.config.gains
    dp, delta = np.array([0.02, -0.01, 0.03]), np.array([0.01, -0.02, 0.015])
    sole, pelvis, chest = (terms.frame(robot.sole_frame["left"]), terms.frame(robot.base_frame),
                           terms.frame(robot.chest_frame))
    swing = wbc.swing_objective(terms, FrameReference(sole.p_in_world + dp, pin.exp3(delta) @ sole.R_world_frame),
                                "left")
    np.testing.assert_allclose(swing.r + sole.Jdot_v, g.swing_kp * np.r_[dp, delta], rtol=1e-9)
    refs = s.refs
    refs.pelvis = FrameReference(pelvis.p_in_world, pin.exp3(delta) @ pelvis.R_world_frame)
    refs.chest_R = pin.exp3(-delta) @ chest.R_world_frame
    refs.com = ComReference(terms.com + dp)
    refs.pelvis_height = float(pelvis.p_in_world[2] + dp[2])
    pelvis_task, chest_task = wbc.orientation_objectives(terms, refs)
    np.testing.assert_allclose(pelvis_task.r + pelvis.Jdot_v[3:], g.orientation_kp * delta, rtol=1e-9)
    np.testing.assert_allclose(chest_task.r + chest.Jdot_v[3:], -g.orientation_kp * delta, rtol=1e-9)
    com, height, *_ = wbc.balance_objectives(terms, refs)
    np.testing.assert_allclose(com.r + terms.com_drift, g.com_kp * dp, rtol=1e-9)
    np.testing.assert_allclose(height.r + pelvis.Jdot_v[2:3], [g.height_kp * dp[2]], rtol=1e-9)


def cop_problem(robot, sides, r_des):
    """min ‖D f‖² (CoP of `sides` at r_des) with the weight carried by `sides`: Σ f_z = m g,
    0 ≤ f_z on their corners, f_z = 0 on the others. Returns (corner positions, forces)."""
    s = scenario(robot, "standing")
    terms = RigidBodyTerms(robot)
    terms.update(s.q, s.v)
    wbc = WholeBodyController(robot)
    L, k = wbc.layout, wbc.layout.corners_per_foot
    p_corners, _ = wbc.corner_jacobians(terms)
    ours = np.concatenate([p_corners[k * ("left", "right").index(side):][:k] for side in sides])
    loaded = np.repeat([side in sides for side in ("left", "right")], k)
    E = np.zeros((1, 3 * L.num_corners))
    E[0, 2::3] = loaded
    problem = assemble(L.n, [T.cop_task(L, sides, ours, r_des, 1.0), T.regularization(L, 1e-9, 1e-9)],
                       [Equality(E, np.array([terms.mass * 9.81]), L.forces)],
                       [], [normal_force_bounds(L, 2000.0 * loaded)])
    x = WarmStartedQP(L.n, 1, 0, SolverSettings(eps_abs=1e-9)).solve(problem).x
    return ours, x[L.forces].reshape(-1, 3), loaded


@pytest.mark.parametrize("sides,offset", [(("left",), (0.05, 0.02)), (("right",), (-0.07, -0.03)),
                                          (("left", "right"), (0.04, 0.06))])
def test_cop_task_puts_the_cop_where_asked(robot, sides, offset):
    corners, forces, loaded = cop_problem(robot, sides, np.zeros(2))
    r_des = corners[:, :2].mean(axis=0) + np.array(offset)
    corners, forces, loaded = cop_problem(robot, sides, r_des)
    np.testing.assert_allclose(forces_cop(corners, forces[loaded])[:2], r_des, atol=1e-6)
    assert np.all(forces[~loaded, 2] <= 1e-8) and forces[:, 2].sum() == pytest.approx(9.81 * robot.total_mass)


def test_cop_asked_outside_the_sole_stops_at_its_edge_with_unilateral_forces(robot):
    """Past the toe the CoP can only reach the toe edge: f_z ≥ 0 (no pulling on the floor)."""
    corners, forces, loaded = cop_problem(robot, ("left",), np.zeros(2))
    toe_x = corners[:, 0].max()
    corners, forces, loaded = cop_problem(robot, ("left",), np.array([toe_x + 0.1, corners[:, 1].mean()]))
    assert np.all(forces[:, 2] >= -1e-8)
    assert forces_cop(corners, forces[loaded])[0] == pytest.approx(toe_x, abs=1e-6)
