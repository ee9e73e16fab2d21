"""The synthetic truth itself is right: IK keeps stance feet fixed, q̇ is the derivative of q,
and the IMU readings follow rigid-body kinematics (checked here with the lever-arm formula
a_imu = a_base + α × ℓ + ω × (ω × ℓ), independent of how the generator computed them)."""

import numpy as np
import pytest

from estimator_synthetic import LegIK


def sole_in_world(robot, truth, i, ik):
    X_base_sole = ik.sole_in_base(truth.q[i])
    return {s: truth.p_base[i] + truth.R_world_base[i] @ X_base_sole[s].translation for s in ("left", "right")}


def test_ik_puts_soles_where_the_motion_does(robot, walk_truth):
    ik = LegIK(robot)
    for i in range(0, len(walk_truth), 97):
        soles = sole_in_world(robot, walk_truth, i, ik)
        for k, side in enumerate(("left", "right")):
            np.testing.assert_allclose(soles[side], walk_truth.p_sole[i, k], atol=1e-9)


def test_stance_feet_do_not_move_and_swing_feet_lift(walk_truth):
    share, p = walk_truth.load_share, walk_truth.p_sole
    for k in range(2):
        stance = share[1:, k] > 0.0
        stance &= share[:-1, k] > 0.0
        step = np.linalg.norm(np.diff(p[:, k], axis=0), axis=1)
        assert step[stance].max() < 1e-12
        assert p[share[:, k] == 0.0, k, 2].max() > 0.07  # lifted by ~swing height
    np.testing.assert_allclose(share.sum(axis=1), 1.0, atol=1e-12)


def central_difference_matches(x, xdot, dt, quantile=99.0):
    """(x[i+1] − x[i−1]) / 2dt = ẋ[i] + dt²/6 x⃛ + …; x⃛ estimated from ẋ. True if the residual is
    within 2× that truncation bound (+1e-8) for `quantile` % of the samples (kinks excepted)."""
    fd = (x[2:] - x[:-2]) / (2 * dt)
    third = (xdot[2:] - 2 * xdot[1:-1] + xdot[:-2]) / dt ** 2
    residual = np.abs(fd - xdot[1:-1]) - (2 * dt ** 2 / 6 * np.abs(third) + 1e-8)
    return np.percentile(residual.max(axis=1), quantile) <= 0.0


def test_joint_velocities_are_the_derivative_of_the_joint_angles(walk_truth):
    assert central_difference_matches(walk_truth.q, walk_truth.qd, walk_truth.dt)
    assert not central_difference_matches(walk_truth.q, 1.01 * walk_truth.qd, walk_truth.dt)


def test_imu_follows_rigid_body_kinematics_with_the_lever_arm(robot, walk_truth):
    t = walk_truth
    dt = t.dt
    ell_b = robot.model.frames[robot.imu_frame].placement.translation
    w = t.omega_base_in_base
    a_base = (t.v_base[2:] - t.v_base[:-2]) / (2 * dt)
    w_dot = (w[2:] - w[:-2]) / (2 * dt)
    wb, Rb = w[1:-1], t.R_world_base[1:-1]
    a_imu_in_base = np.einsum("nji,nj->ni", Rb, a_base) + np.cross(w_dot, ell_b) + np.cross(wb, np.cross(wb, ell_b))
    g_in_base = np.einsum("nji,j->ni", Rb, robot.model.gravity.linear)
    f_expected = a_imu_in_base - g_in_base  # IMU frame = base frame orientation in this model
    np.testing.assert_allclose(t.f_imu[1:-1], f_expected, atol=2e-3)
    np.testing.assert_allclose(t.omega_imu, w, atol=1e-12)
    assert central_difference_matches(t.p_base, t.v_base, dt, quantile=100.0)


def test_imu_frame_is_the_models_site(robot):
    placement = robot.model.frames[robot.imu_frame].placement
    assert placement.rotation == pytest.approx(np.eye(3))
    assert np.linalg.norm(placement.translation) > 0.05  # a real lever arm to handle
