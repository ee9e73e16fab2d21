"""The same MJCF file in MuJoCo and Pinocchio describes the same rigid-body system (DESIGN §4).

MuJoCo's free joint velocity is [v_world, omega_body], Pinocchio's [v_body, omega_body]:
v_mj = T v_pin with T = blkdiag(R_world_base, I3, I_n). Hence M_pin = Tᵀ M_mj T,
τ_pin = Tᵀ τ_mj, J_pin = J_mj T, and for the bias (q̈ = 0 in Pinocchio's coordinates means
q̈_mj = Ṫ v_pin): rnea_pin(q, v, 0) = Tᵀ (M_mj Ṫ v_pin + qfrc_bias).
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from quickster_hil.model import load_model
from quickster_hil.rotations import quat_wxyz_to_matrix, skew

TOL = 1e-9


@pytest.fixture(scope="module")
def models():
    robot = load_model()
    mj_model = mujoco.MjModel.from_xml_path(str(robot.files.model_path))
    return robot, mj_model


def random_state(robot, rng):
    """A random configuration within joint ranges and a random velocity (pin and mj layouts)."""
    lo = robot.model.lowerPositionLimit[7:]
    hi = robot.model.upperPositionLimit[7:]
    q_joints = rng.uniform(lo, hi)
    quat_wxyz = rng.normal(size=4)
    quat_wxyz /= np.linalg.norm(quat_wxyz)
    p = rng.normal(size=3)
    v_pin = rng.normal(size=robot.nv)
    R = quat_wxyz_to_matrix(quat_wxyz)
    q_pin = np.concatenate([p, quat_wxyz[[1, 2, 3, 0]], q_joints])
    qpos = np.concatenate([p, quat_wxyz, q_joints])
    T = np.eye(robot.nv)
    T[:3, :3] = R
    Tdot = np.zeros((robot.nv, robot.nv))
    Tdot[:3, :3] = R @ skew(v_pin[3:6])
    return q_pin, v_pin, qpos, T @ v_pin, T, Tdot


@pytest.mark.parametrize("seed", range(5))
def test_dynamics_agree(models, seed):
    robot, m = models
    rng = np.random.default_rng(seed)
    q, v, qpos, qvel, T, Tdot = random_state(robot, rng)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = qpos, qvel
    mujoco.mj_forward(m, d)
    data = robot.model.createData()

    assert abs(robot.total_mass - m.body_subtreemass[1]) < TOL
    np.testing.assert_allclose(pin.centerOfMass(robot.model, data, q), d.subtree_com[1], atol=TOL)

    M_mj = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M_mj)
    M_pin = pin.crba(robot.model, data, q)
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    np.testing.assert_allclose(M_pin, T.T @ M_mj @ T, atol=TOL)

    g_pin = pin.computeGeneralizedGravity(robot.model, data, q)
    d0 = mujoco.MjData(m)
    d0.qpos[:] = qpos
    mujoco.mj_forward(m, d0)
    np.testing.assert_allclose(g_pin, T.T @ d0.qfrc_bias, atol=TOL)

    bias_pin = pin.rnea(robot.model, data, q, v, np.zeros(robot.nv))
    np.testing.assert_allclose(bias_pin, T.T @ (M_mj @ Tdot @ v + d.qfrc_bias), atol=TOL)


@pytest.mark.parametrize("seed", range(5))
def test_sole_corner_jacobians_agree(models, seed):
    robot, m = models
    q, v, qpos, qvel, T, _ = random_state(robot, np.random.default_rng(100 + seed))
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    for side in ("left", "right"):
        for fid in (robot.sole_frame[side],) + robot.corner_frames[side]:
            name = robot.model.frames[fid].name
            np.testing.assert_allclose(data.oMf[fid].translation, d.site(name).xpos, atol=TOL)
            J_pin = pin.getFrameJacobian(robot.model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            jacp = np.zeros((3, m.nv))
            jacr = np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jacp, jacr, d.site(name).id)
            np.testing.assert_allclose(J_pin[:3], jacp @ T, atol=TOL)
            np.testing.assert_allclose(J_pin[3:], jacr @ T, atol=TOL)


def test_forward_dynamics_agree(models):
    """aba in Pinocchio and mj_forward's qacc agree for a random torque (no contact, no damping)."""
    robot, m = models
    q, v, qpos, qvel, T, Tdot = random_state(robot, np.random.default_rng(7))
    m2 = mujoco.MjModel.from_xml_path(str(robot.files.model_path))
    m2.dof_damping[:] = 0.0
    m2.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT | mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m2)
    d.qpos[:], d.qvel[:] = qpos, qvel
    tau = np.random.default_rng(8).uniform(-0.9, 0.9, size=robot.num_joints) * robot.torque_limits()
    d.ctrl[:] = tau
    mujoco.mj_forward(m2, d)
    a_pin = pin.aba(robot.model, robot.model.createData(), q, v, np.concatenate([np.zeros(6), tau]))
    # q̈_mj = T q̈_pin + Ṫ v
    np.testing.assert_allclose(T @ a_pin + Tdot @ v, d.qacc, atol=1e-8)
