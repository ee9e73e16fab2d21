"""Joint torque law, clamping, bad commands, pushes and terrain in the MuJoCo backend."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import lcmtypes
from helpers.pd_responder import make_command
from helpers.procs import fresh_url
from quickster_hil import channels
from quickster_hil.backend import JointCommandArrays
from quickster_hil.robot import load_robot
from sim_server import control
from quickster_hil.bus import Bus
from sim_server.config import NoiseConfig, SimConfig
from sim_server.disturbance import Wrench
from sim_server.mujoco_backend import MujocoBackend
from sim_server.node import RunOptions, SimNode


@pytest.fixture
def backend():
    return MujocoBackend(load_robot(), SimConfig(noise=NoiseConfig(enabled=False)))


def command(n: int, **arrays) -> JointCommandArrays:
    values = {k: np.zeros(n) for k in ("tau_ff", "q_des", "qd_des", "kp", "kd")}
    values.update({k: np.asarray(v, dtype=float) for k, v in arrays.items()})
    return JointCommandArrays(damping=False, **values)


def test_pd_law_and_clamp():
    cmd = command(3, tau_ff=[1.0, 0.0, 0.0], q_des=[0.5, 0.0, 1.0], qd_des=[0.0, 2.0, 0.0],
                  kp=[100.0, 0.0, 1000.0], kd=[10.0, 5.0, 0.0])
    q, qd = np.array([0.4, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    tau = control.joint_torque(cmd, q, qd, np.zeros(3), np.full(3, -150.0), np.array([150.0, 150.0, 80.0]))
    # 1 + 100·0.1 − 10·1 = 1;  5·(2 − 0) = 10;  1000·1 = 1000 → clamped to 80
    np.testing.assert_allclose(tau, [1.0, 10.0, 80.0])
    damping = JointCommandArrays.damping_only(3)
    tau = control.joint_torque(damping, q, np.array([1.0, -2.0, 50.0]), np.array([30.0, 30.0, 2.0]),
                               np.full(3, -60.0), np.full(3, 60.0))
    np.testing.assert_allclose(tau, [-30.0, 60.0, -60.0])


def test_damping_gains_scale_with_the_torque_limit():
    np.testing.assert_allclose(control.damping_gains([350.0, 20.0], 0.1), [35.0, 2.0])


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_command_never_reaches_ctrl(backend, bad):
    n = len(backend.joint_names)
    good = command(n, tau_ff=np.full(n, 1.0))
    backend.write_command(good)
    backend.advance()
    before = backend.data.ctrl.copy()
    tau_ff = np.full(n, 1.0)
    tau_ff[3] = bad
    with pytest.raises(control.CommandRejected, match="tau_ff is not finite"):
        backend.write_command(command(n, tau_ff=tau_ff))
    with pytest.raises(control.CommandRejected, match="shape"):
        backend.write_command(command(n - 1))
    backend.advance()
    assert np.all(np.isfinite(backend.data.ctrl))
    np.testing.assert_array_equal(backend.data.ctrl, before)  # still the good command


def test_a_nan_joint_command_on_the_bus_is_counted_and_dropped(backend):
    """Through real LCM: the validator drops it before the node sees it; the node steps on
    in its safe state and ctrl stays finite."""
    url = fresh_url()
    bus = Bus(url)
    node = SimNode(backend, bus, SimConfig(), RunOptions(), "pelvis")
    robot = load_robot().config
    msg = make_command(robot.joint_names, robot.nominal_posture, 300.0, 10.0)
    msg.tau_ff[0] = math.nan
    bus.publish(channels.JOINT_COMMAND, msg)
    bus.handle_until(lambda: bus.stats[channels.JOINT_COMMAND].decode_errors == 1, 5.0, "the NaN command")
    assert node.tracker.latest is None and bus.stats[channels.JOINT_COMMAND].received == 0
    node.step()
    assert np.all(np.isfinite(backend.data.ctrl))


def test_applied_torque_is_clamped_to_ctrlrange_and_measured(backend):
    n = len(backend.joint_names)
    backend.write_command(command(n, tau_ff=np.full(n, 4000.0)))
    backend.advance()
    ix = backend.index
    np.testing.assert_allclose(backend.data.ctrl[ix.actuator_id], ix.tau_max)
    np.testing.assert_allclose(backend.exact_reading().tau, ix.tau_max)
    assert ix.tau_max[backend.joint_names.index("left_knee")] == 350.0


def test_a_push_acts_at_the_body_origin(backend):
    """The generalized force of what the backend puts in xfrc_applied (a wrench at the body
    CoM: J_comᵀ f + J_rotᵀ t) equals mj_applyFT of the requested wrench at the body origin."""
    m, d = backend.model, backend.data
    force, torque = np.array([30.0, -200.0, 15.0]), np.array([1.0, 2.0, -3.0])
    for body in ("pelvis", "left_thigh"):
        backend.set_disturbances([Wrench(body, force, torque, 0, 10_000)], 0.0)
        backend.exact_reading()  # runs the stages that apply the push
        b = backend.index.body_id[body]
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacBodyCom(m, d, jacp, jacr, b)
        from_xfrc = jacp.T @ d.xfrc_applied[b, :3] + jacr.T @ d.xfrc_applied[b, 3:]
        at_origin = np.zeros(m.nv)
        mujoco.mj_applyFT(m, d, force, torque, d.xpos[b].copy(), b, at_origin)
        np.testing.assert_allclose(from_xfrc, at_origin, atol=1e-9)
        truth = backend.read_truth()
        assert truth.disturbance_body == body and list(truth.disturbance_force_in_world) == force.tolist()


def test_lowering_the_terrain_drops_the_robot_onto_it(backend):
    backend.set_disturbances([], -0.05)
    backend.write_command(JointCommandArrays.damping_only(len(backend.joint_names)))
    first = backend.truth()
    assert first.foot_contact == (False, False) and first.terrain_height == -0.05
    for _ in range(150):
        backend.advance()
    truth = backend.truth()
    assert truth.foot_contact == (True, True)
    np.testing.assert_allclose([p[2] for p in truth.p_sole_in_world], -0.05, atol=0.005)
    assert lcmtypes.sim_truth_t.decode(backend.read_truth().encode()).terrain_height_offset == -0.05
