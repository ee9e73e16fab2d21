"""Whole-body QP solutions on the canonical scenarios: physics of the solution, and fallbacks.

Each scenario's QP is solved as the controller solves it; the solution must satisfy the
floating-base dynamics, the friction pyramids, unilateral and bounded normal forces and the
torque limits to proxsuite's tolerance, and the recovered torques must equal inverse dynamics
(pinocchio's rnea) minus the contact forces mapped through corner Jacobians that pinocchio
computes on its own.
"""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest

from controller.core import Quickster, WalkingRequest
from controller.state import RobotState
from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.references import FrameReference
from controller.wbc.solver import QPFailed, QPStatus, WarmStartedQP
from controller.wbc.whole_body import WholeBodyController
from quickster_hil.model import load_model, neutral_standing
from quickster_hil.robot import SIDES
from scenarios import NAMES, scenario

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def robot():
    return load_model()


class Solved:
    """One scenario solved by a fresh controller: its terms, problem and output."""

    def __init__(self, robot, name: str):
        self.scenario = scenario(robot, name)
        self.terms = RigidBodyTerms(robot)
        self.terms.update(self.scenario.q, self.scenario.v)
        self.wbc = WholeBodyController(robot)
        self.problem = self.wbc.build(self.terms, self.scenario.refs)
        self.out = self.wbc.solve(self.terms, self.problem)
        self.eps = self.wbc.config.solver.eps_abs


@pytest.fixture(scope="module")
def solved(robot):
    return {name: Solved(robot, name) for name in NAMES}


def pinocchio_corner_jacobians(robot, q: np.ndarray) -> np.ndarray:
    """Jc (3k x nv) straight from pinocchio's corner frames (not the controller's derivation)."""
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    return np.vstack([pin.getFrameJacobian(robot.model, data, fid, LWA)[:3]
                      for s in SIDES for fid in robot.corner_frames[s]])


@pytest.mark.parametrize("name", NAMES)
def test_scenarios_are_the_states_they_name(robot, solved, name):
    """Feet in contact lie flat and still on the floor, a swing foot is off it, the push moves
    the base sideways at 0.6 m/s."""
    s = solved[name]
    for side in SIDES:
        foot = s.terms.frame(robot.sole_frame[side])
        if s.scenario.contacts[side]:
            assert abs(foot.p_in_world[2]) < 1e-6 and foot.R_world_frame[2, 2] > 1 - 1e-9
            assert np.abs(foot.twist_in_world).max() < 1e-9
        else:
            assert foot.p_in_world[2] > 0.05
    v_base_in_world = s.terms.frame(robot.base_frame).twist_in_world[:3]
    if name == "after_push":
        np.testing.assert_allclose(v_base_in_world, [0.0, 0.6, 0.0], atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_every_scenario_solves_within_the_iteration_cap(solved, name):
    """Solved from a cold start (the hardest case), in fewer iterations than the cap."""
    s = solved[name]
    assert s.out.solution.status == QPStatus.SOLVED
    assert s.out.solution.iterations <= s.wbc.config.solver.max_iter
    assert np.all(np.isfinite(s.out.tau))


@pytest.mark.parametrize("name", NAMES)
def test_floating_base_dynamics_hold(robot, solved, name):
    """rnea(q, v, q̈) = Σ Jcᵀ f on the 6 unactuated rows (M q̈ + h from rnea, Jc from pinocchio)."""
    s = solved[name]
    q, v = s.scenario.q, s.scenario.v
    Jc = pinocchio_corner_jacobians(robot, q)
    residual = pin.rnea(robot.model, robot.model.createData(), q, v, s.out.qdd) - Jc.T @ s.out.forces.ravel()
    assert np.abs(residual[:6]).max() <= s.eps
    assert np.abs(s.problem.A @ s.out.solution.x - s.problem.b).max() <= s.eps


@pytest.mark.parametrize("name", NAMES)
def test_forces_are_unilateral_bounded_and_inside_the_friction_pyramid(solved, name):
    s = solved[name]
    mu, f = s.wbc.config.friction_mu, s.out.forces
    fz_max = np.repeat([s.scenario.refs.load_fraction[side] * s.wbc.config.fz_max_per_corner for side in SIDES],
                       s.wbc.layout.corners_per_foot)
    assert np.all(f[:, 2] >= -s.eps)
    assert np.all(f[:, 2] <= fz_max + s.eps)
    assert np.all(np.abs(f[:, :2]) <= mu * f[:, 2:3] + s.eps)
    for i, side in enumerate(SIDES):  # a swinging foot carries no force at all
        if s.scenario.refs.load_fraction[side] == 0.0:
            assert np.abs(f[4 * i:4 * i + 4]).max() <= 2 * s.eps
    weight = s.terms.mass * 9.81
    assert f[:, 2].sum() > 0.3 * weight  # the QP does hold the robot up


@pytest.mark.parametrize("name", NAMES)
def test_torques_equal_inverse_dynamics_minus_contact_forces(robot, solved, name):
    """τ = [rnea(q, v, q̈) − Σ Jcᵀ f]_actuated + D q̇ (clipped to the limits) to 1e-6 N m."""
    s = solved[name]
    q, v = s.scenario.q, s.scenario.v
    Jc = pinocchio_corner_jacobians(robot, q)
    tau = (pin.rnea(robot.model, robot.model.createData(), q, v, s.out.qdd) - Jc.T @ s.out.forces.ravel())[6:]
    expected = np.clip(tau + s.wbc.damping * v[6:], -s.wbc.tau_max, s.wbc.tau_max)
    np.testing.assert_allclose(s.out.tau, expected, rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", NAMES)
def test_torques_are_within_limits_before_clipping(robot, solved, name):
    """The QP's own torque rows respect τ_max: the final clip is a no-op up to the tolerance."""
    s = solved[name]
    Jc = pinocchio_corner_jacobians(robot, s.scenario.q)
    tau = (pin.rnea(robot.model, robot.model.createData(), s.scenario.q, s.scenario.v, s.out.qdd)
           - Jc.T @ s.out.forces.ravel())[6:]
    assert np.all(np.abs(tau) <= s.wbc.tau_max + s.eps)
    assert np.all(np.abs(s.out.tau) <= s.wbc.tau_max)


@pytest.mark.parametrize("name", ["standing", "single_support_left", "mid_swing_fast"])
def test_loaded_feet_follow_their_drift_feedback(robot, solved, name):
    """A loaded foot held Δp and δ (rotation vector) away from where it is accelerates with the
    stance rows' a_des = −K_d twist + K_p [Δp; δ]."""
    s = solved[name]
    g = s.wbc.config.gains
    dp, delta = np.array([0.01, -0.005, 0.002]), np.array([0.0, 0.01, -0.02])
    refs = copy.deepcopy(s.scenario.refs)
    loaded = [side for side in SIDES if refs.load_fraction[side] > 0]
    for side in loaded:
        foot = s.terms.frame(robot.sole_frame[side])
        refs.stance_hold[side] = FrameReference(foot.p_in_world + dp, pin.exp3(delta) @ foot.R_world_frame)
    wbc = WholeBodyController(robot)
    out = wbc.solve(s.terms, wbc.build(s.terms, refs))
    for side in loaded:
        foot = s.terms.frame(robot.sole_frame[side])
        a_des = -g.stance_kd * foot.twist_in_world + g.stance_kp * np.r_[dp, delta]
        np.testing.assert_allclose(foot.J @ out.qdd + foot.Jdot_v, a_des, atol=10 * s.eps)


def test_the_same_inputs_give_the_same_problem_and_every_build_is_a_fresh_value(robot, solved):
    """build(terms, refs) depends on those and on the last forces (force-rate term) only."""
    s = solved["single_support_left"]
    wbc = WholeBodyController(robot)
    again = wbc.build(s.terms, s.scenario.refs)
    for a, b in zip(s.problem[:7], again[:7]):
        np.testing.assert_array_equal(a, b)
        assert not np.shares_memory(a, b)
    np.testing.assert_allclose(s.problem.H, s.problem.H.T, rtol=0, atol=1e-9 * np.abs(s.problem.H).max())
    assert np.linalg.eigvalsh(s.problem.H).min() > 0  # H ≻ 0: the solution is unique


def test_poisoned_warm_start_is_retried_cold(robot):
    """A warm start that fails (here: NaN) is retried cold: the answer is a fresh cold solve's."""
    s = Solved(robot, "standing")
    results = s.wbc.qps[SIDES].qp.results
    results.x[:], results.y[:], results.z[:] = np.nan, np.nan, np.nan
    problem = s.wbc.build(s.terms, s.scenario.refs)
    retry = s.wbc.solve(s.terms, problem)
    assert retry.solution.status == QPStatus.SOLVED_COLD
    cold = WarmStartedQP(s.wbc.layout.n, len(problem.b), len(problem.l), s.wbc.config.solver).solve(problem)
    np.testing.assert_allclose(retry.solution.x, cold.x, rtol=1e-12, atol=1e-9)  # rounding only
    assert s.wbc.solve(s.terms, s.wbc.build(s.terms, s.scenario.refs)).solution.status == QPStatus.SOLVED


def test_an_infeasible_problem_raises_and_the_next_one_solves_cold(robot):
    s = Solved(robot, "standing")
    lb = s.problem.lb.copy()
    lb[robot.nv + 2::3] = 1e4  # every corner's f_z ≥ 10 kN while f_z ≤ 2 kN: no solution
    with pytest.raises(QPFailed):
        s.wbc.solve(s.terms, s.problem._replace(lb=lb))
    assert not s.wbc.qps[SIDES].initialised
    assert s.wbc.solve(s.terms, s.problem).solution.status == QPStatus.SOLVED


def test_a_nan_reference_raises_instead_of_returning_nan_torques(robot):
    s = Solved(robot, "standing")
    refs = copy.deepcopy(s.scenario.refs)
    refs.com.p = np.array([np.nan, 0.0, 0.0])
    with pytest.raises(QPFailed):
        s.wbc.solve(s.terms, s.wbc.build(s.terms, refs))


def test_core_turns_a_nan_state_into_damping(robot):
    core = Quickster(robot)
    q, v = neutral_standing(robot)
    contacts = {side: True for side in SIDES}
    assert not core.step(RobotState(1000, q, v, contacts), WalkingRequest()).damping
    for bad_q, bad_v in ((np.full_like(q, np.nan), v), (q, np.r_[v[:-1], np.nan])):
        out = core.step(RobotState(2000, bad_q, bad_v, contacts), WalkingRequest())
        assert out.damping and out.status.safety_state == "damping"
        assert np.all(np.isfinite(out.tau)) and np.all(np.isfinite(out.kd))


def test_core_holds_then_damps_when_the_qp_fails(robot, monkeypatch):
    core = Quickster(robot)
    q, v = neutral_standing(robot)
    contacts = {side: True for side in SIDES}
    good = core.step(RobotState(1000, q, v, contacts), WalkingRequest())

    def fail(terms, problem):
        raise QPFailed("forced")

    monkeypatch.setattr(core.wbc, "solve", fail)
    held = core.step(RobotState(2000, q, v, contacts), WalkingRequest())
    damped = core.step(RobotState(3000, q, v, contacts), WalkingRequest())
    assert held.status.qp_status == QPStatus.FAILED_HOLD and not held.damping
    np.testing.assert_array_equal(held.tau, good.tau)
    assert damped.status.qp_status == QPStatus.FAILED_DAMPING and damped.damping
    assert np.all(np.isfinite(damped.tau))


def test_a_failed_qp_tick_still_reports_where_the_gait_is(robot, monkeypatch):
    """A tick whose QP fails reports the gait's state (fsm, step, times, command), not a
    default "stand" at step 0, so a recording shows where the failure happened."""
    core = Quickster(robot)
    q, v = neutral_standing(robot)
    contacts = {side: True for side in SIDES}
    request = WalkingRequest(walk=True, v=np.array([0.3, 0.0, 0.0]))
    for k in range(300):
        good = core.step(RobotState(1000 * (k + 1), q, v, contacts), request)
    assert good.status.fsm_state != "stand" and good.status.qp_status == QPStatus.SOLVED

    def fail(terms, problem):
        raise QPFailed("forced")

    monkeypatch.setattr(core.wbc, "solve", fail)
    failed = core.step(RobotState(301_000, q, v, contacts), request).status
    assert failed.qp_status == QPStatus.FAILED_HOLD
    assert (failed.fsm_state, failed.step_count) == (good.status.fsm_state, good.status.step_count)
    assert failed.time_in_state == pytest.approx(good.status.time_in_state + 1e-3)
    np.testing.assert_allclose(failed.com, good.status.com)
    np.testing.assert_array_equal(failed.velocity_command, good.status.velocity_command)


@pytest.mark.parametrize("name", NAMES)
def test_only_loaded_feet_have_force_variables(robot, solved, name):
    """x = [q̈, f of the loaded feet]: a swinging foot adds no variables and no rows (6
    floating-base and 6 stance equality rows per loaded foot; 4 friction rows per corner and a
    torque row per joint; joint limits and normal forces as bounds on x)."""
    s = solved[name]
    loaded = [side for side in SIDES if s.scenario.refs.load_fraction[side] > 0]
    k, nj = s.wbc.layout.corners_per_foot, robot.num_joints
    n = robot.nv + 3 * k * len(loaded)
    assert s.problem.H.shape == (n, n)
    assert s.problem.A.shape == (6 + 6 * len(loaded), n)
    assert s.problem.C.shape == (4 * k * len(loaded) + nj, n)
    assert s.problem.lb.shape == s.problem.ub.shape == (n,)
    assert s.out.forces.shape == (k * len(SIDES), 3)


@pytest.mark.parametrize("name", NAMES)
def test_the_solution_keeps_the_joint_limit_bounds_and_the_stance_equalities(solved, name):
    """lb ≤ x ≤ ub (joint-limit accelerations, 0 ≤ f_z ≤ f_z,max) and A x = b to tolerance."""
    s = solved[name]
    x, p = s.out.solution.x, s.problem
    assert np.all(x >= p.lb - s.eps) and np.all(x <= p.ub + s.eps)
    assert np.all(p.lb[s.wbc.joints] > -1e3) and np.all(p.ub[s.wbc.joints] < 1e3)  # every joint is bounded
    assert np.abs(p.A @ x - p.b).max() <= s.eps


def test_no_loaded_foot_is_a_qp_failure_not_a_crash(robot):
    s = Solved(robot, "standing")
    refs = copy.deepcopy(s.scenario.refs)
    refs.load_fraction = {side: 0.0 for side in SIDES}
    with pytest.raises(QPFailed, match="no foot is loaded"):
        s.wbc.build(s.terms, refs)
