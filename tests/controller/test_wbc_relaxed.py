"""The QP's last resort before holding: joint-limit bounds that leave no solution are relaxed.

Past a joint limit, or racing toward it, a joint's acceleration bound asks for a push back of up
to qdd_max (500 rad/s²). Several such joints at once can ask for more than the torque limits
give, and the warm and the cold solve then both fail (seen in a fall: a 30 N·s side push while
walking on straighter legs). Here the stance leg's six joints are bounded to accelerate at
≥ 300 rad/s², as joint_limits bounds a joint at its lower limit moving toward it at 7.5 rad/s.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from controller.core import Quickster, WalkingRequest
from controller.state import RobotState
from controller.wbc import constraints as K
from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.solver import QPFailed, QPStatus
from controller.wbc.whole_body import WbcConfig, WholeBodyController
from quickster_hil.model import load_model, neutral_standing
from quickster_hil.robot import SIDES
from scenarios import leg_v_indices, scenario

PUSH_BACK = 300.0  # rad/s², = 2 (q_min − q − q̇ h)/h² at q = q_min, q̇ = −7.5 rad/s (h = 0.05 s)


@pytest.fixture(scope="module")
def robot():
    return load_model()


def stance_leg_pushed_back(robot, name: str = "single_support_left", stance: str = "left"):
    """(terms, problem) of a scenario with its stance leg's joints bounded to q̈ ≥ PUSH_BACK."""
    sc = scenario(robot, name)
    terms = RigidBodyTerms(robot)
    terms.update(sc.q, sc.v)
    problem = WholeBodyController(robot).build(terms, sc.refs)
    lb, ub = problem.lb.copy(), problem.ub.copy()
    leg = leg_v_indices(robot, stance)
    lb[leg] = PUSH_BACK
    ub[leg] = np.maximum(ub[leg], PUSH_BACK + 1e-6)
    return sc, terms, problem._replace(lb=lb, ub=ub), leg


def controller(robot, sc, terms, relax: bool) -> WholeBodyController:
    wbc = WholeBodyController(robot, dataclasses.replace(WbcConfig(), relax_joint_limits=relax))
    wbc.build(terms, sc.refs)  # sets the contact set and Jc that solve() uses
    return wbc


def test_relaxing_widens_only_the_joint_bounds_and_only_to_contain_zero(robot):
    _, _, problem, leg = stance_leg_pushed_back(robot)
    joints = slice(6, robot.nv)
    relaxed = K.relax_joint_limits(problem, joints)
    np.testing.assert_array_equal(relaxed.lb[joints], np.minimum(problem.lb[joints], 0.0))
    np.testing.assert_array_equal(relaxed.ub[joints], np.maximum(problem.ub[joints], 0.0))
    assert np.all(relaxed.lb[leg] == 0.0)
    outside = np.r_[0:6, robot.nv:len(problem.lb)]  # base accelerations and forces keep their bounds
    np.testing.assert_array_equal(relaxed.lb[outside], problem.lb[outside])
    np.testing.assert_array_equal(relaxed.ub[outside], problem.ub[outside])
    for field in ("H", "g", "A", "b", "C", "l", "u"):
        assert getattr(relaxed, field) is getattr(problem, field)
    assert problem.lb[leg].min() == PUSH_BACK  # the input is untouched


def test_bounds_past_what_the_torques_allow_are_solved_relaxed_not_held(robot):
    sc, terms, problem, leg = stance_leg_pushed_back(robot)
    with pytest.raises(QPFailed):  # no solution within the bounds: before, the controller held
        controller(robot, sc, terms, relax=False).solve(terms, problem)
    out = controller(robot, sc, terms, relax=True).solve(terms, problem)
    assert out.solution.status == QPStatus.SOLVED_RELAXED
    p, x, eps = out.problem, out.solution.x, WbcConfig().solver.eps_abs
    np.testing.assert_array_equal(p.lb[leg], 0.0)  # the output names the problem it solved
    assert np.all(x >= p.lb - eps) and np.all(x <= p.ub + eps)
    assert np.abs(p.A @ x - p.b).max() <= eps  # dynamics and stance foot still hold
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, sc.q)
    pin.updateFramePlacements(robot.model, data)
    Jc = np.vstack([pin.getFrameJacobian(robot.model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
                    for s in SIDES for fid in robot.corner_frames[s]])
    tau = (pin.rnea(robot.model, robot.model.createData(), sc.q, sc.v, out.qdd) - Jc.T @ out.forces.ravel())[6:]
    assert np.all(np.abs(tau) <= robot.torque_limits() + eps)  # the torque rows were kept
    assert np.all(np.isfinite(out.tau))


def test_the_core_reports_a_relaxed_tick_as_solved_and_the_next_one_warm(robot, monkeypatch):
    core = Quickster(robot)
    q, v = neutral_standing(robot)
    contacts = {side: True for side in SIDES}
    core.step(RobotState(1000, q, v, contacts), WalkingRequest())
    build = core.wbc.build

    def pushed_back(terms, refs):
        problem = build(terms, refs)
        lb = problem.lb.copy()
        lb[leg_v_indices(robot, "left")] = PUSH_BACK
        return problem._replace(lb=lb, ub=np.maximum(problem.ub, lb + 1e-6))

    monkeypatch.setattr(core.wbc, "build", pushed_back)
    relaxed = core.step(RobotState(2000, q, v, contacts), WalkingRequest())
    assert relaxed.status.qp_status == QPStatus.SOLVED_RELAXED and not relaxed.damping
    assert relaxed.status.safety_state != "damping"
    monkeypatch.setattr(core.wbc, "build", build)
    after = core.step(RobotState(3000, q, v, contacts), WalkingRequest())
    assert after.status.qp_status == QPStatus.SOLVED  # warm-started from the relaxed solution
