"""The tracked contact point of each foot: the centre of pressure from the sole wrench, its
kinematics against finite differences, and a foot rolling about its toe edge under a still base
(the CoP point stays put; the sole origin it replaces does not)."""

import numpy as np
import pinocchio as pin

from estimator.kinematics import LegKinematics, cop_in_sole

SIDES = ("left", "right")
BOX = np.array([[-0.125, -0.06], [0.125, 0.06]])  # m, the model's sole (checked below)


def test_the_sole_box_is_the_models_corners(robot):
    np.testing.assert_allclose(LegKinematics(robot).sole_box, [BOX, BOX], atol=1e-9)


def test_cop_is_the_wrench_balance_point_clamped_to_the_sole():
    # τ about the sole origin of a force f_z at (x, y): τ_x = y f_z, τ_y = −x f_z
    np.testing.assert_allclose(cop_in_sole(500.0, np.array([10.0, -25.0]), BOX, 60.0, np.zeros(3)),
                               [0.05, 0.02, 0.0])
    np.testing.assert_allclose(cop_in_sole(500.0, np.array([-50.0, -400.0]), BOX, 60.0, np.zeros(3)),
                               [0.125, -0.06, 0.0])  # beyond the toe and the right edge: clamped
    held = np.array([0.1, 0.0, 0.0])
    assert cop_in_sole(30.0, np.array([1.0, 1.0]), BOX, 60.0, held) is held  # unloaded: kept


def test_contact_point_jacobian_matches_finite_differences(robot):
    kin, rng, h = LegKinematics(robot), np.random.default_rng(1), 1e-6
    lo, hi = robot.model.lowerPositionLimit[7:], robot.model.upperPositionLimit[7:]
    for _ in range(5):
        q = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo))
        c = np.c_[rng.uniform(BOX[0], BOX[1], (2, 2)), np.zeros(2)]
        legs = kin.contact_points(q, c)
        for i in range(2):
            J_fd = np.empty((3, 6))
            for col, row in enumerate(kin.leg_joint_rows[i]):
                dq = np.zeros_like(q)
                dq[row] = h
                J_fd[:, col] = (kin.contact_points(q + dq, c).r_sole_in_base[i]
                                - kin.contact_points(q - dq, c).r_sole_in_base[i]) / (2 * h)
            np.testing.assert_allclose(legs.J_leg[i], J_fd, atol=1e-8)
        zero = kin.contact_points(q, np.zeros((2, 3)))
        np.testing.assert_allclose(zero.r_sole_in_base, kin.legs(q).r_sole_in_base, atol=1e-12)
        np.testing.assert_allclose(zero.J_leg, kin.legs(q).J_leg, atol=1e-12)


def test_a_foot_rolling_about_its_toe_keeps_the_cop_point_still(robot):
    """Base held still; the left ankle pitch turns the sole about its toe edge (the knee and hip
    pitch solved so that the toe stays put). The toe point's velocity J_c q̇ is zero; the sole
    origin's, which the filter tracked before, is ~0.125 m × the roll rate."""
    kin = LegKinematics(robot)
    q0 = robot.nominal_joint_positions()
    toe = np.array([[0.125, 0.0, 0.0], [0.0, 0.0, 0.0]])
    legs = kin.contact_points(q0, toe)
    J_toe, J_sole = legs.J_leg[0], kin.legs(q0).J_leg[0]
    # joint rates that turn the sole (angular Jacobian) at 1 rad/s about y with the toe still
    fid = kin.sole_frame["left"]
    pin.computeJointJacobians(kin.model, kin.data, kin._q)
    J_w = pin.getFrameJacobian(kin.model, kin.data, fid, pin.LOCAL_WORLD_ALIGNED)[3:, kin.leg_v_index["left"]]
    A = np.vstack([J_toe, J_w])
    qd_leg = np.linalg.lstsq(A, np.r_[0.0, 0.0, 0.0, 0.0, 1.0, 0.0], rcond=None)[0]
    assert np.linalg.norm(A @ qd_leg - np.r_[0, 0, 0, 0, 1.0, 0]) < 1e-9
    assert np.linalg.norm(J_toe @ qd_leg) < 1e-9
    assert 0.1 < np.linalg.norm(J_sole @ qd_leg) < 0.15  # ≈ 0.125 m/s: the point it no longer tracks
