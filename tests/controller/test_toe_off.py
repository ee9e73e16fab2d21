"""Toe-off: the toe-line rows against finite differences, the QP on the toes (heel unloaded, toe
line held, pitch free), and when the gait layer puts a foot on its toes."""

from __future__ import annotations

import numpy as np
import pytest
from test_wbc_tasks import angular_rate_and_drift, rate_and_drift

from controller.gait import GaitPhase, Mode
from controller.leg_length import LegGeometry
from controller.toe_off import ToeOff, ToeOffConfig
from controller.walking import Walker, WalkingConfig
from controller.wbc import toe_off
from controller.wbc.kinematics import RigidBodyTerms, corner_offsets
from controller.wbc.whole_body import WholeBodyController
from quickster_hil.config import ConfigError
from quickster_hil.model import load_model
from quickster_hil.rotations import rotation_z
from scenarios import scenario


@pytest.fixture(scope="module")
def robot():
    return load_model()


def test_the_toe_line_is_the_centre_of_the_two_front_corners(robot):
    for side in ("left", "right"):
        offsets = corner_offsets(robot, side)
        centre, heel = toe_off.toe_line(offsets)
        np.testing.assert_allclose(centre, offsets[offsets[:, 0] > 0].mean(axis=0))
        np.testing.assert_allclose(centre, [0.125, 0.0, 0.0], atol=1e-9)  # nadia_like: toe 0.17, sole 0.045
        assert heel.sum() == 2 and np.all(offsets[heel, 0] < 0)
    with pytest.raises(ValueError, match="two sole corners ahead"):
        toe_off.toe_line(np.array([[0.1, 0.0, 0.0], [-0.1, 0.05, 0.0], [-0.1, -0.05, 0.0]]))


@pytest.mark.parametrize("name", ["mid_swing_fast", "single_support_right"])
def test_toe_rows_match_finite_differences(robot, name):
    """Rows 1-3: the toe-line centre's velocity J_t w and classical acceleration J̇_t w; rows 4-5:
    e_iᵀ ω and d/dt (e_iᵀ ω) = e_iᵀ ω̇ for the sole's x and z axes; row 6 zero with the pitch
    free, e_yᵀ ω and its rate with a pitch acceleration asked. Along q ⊕ t w."""
    q = scenario(robot, name).q
    w = np.random.default_rng(3).normal(scale=0.5, size=robot.nv)
    terms = RigidBodyTerms(robot)
    terms.update(q, w)
    for side in ("left", "right"):
        fid = robot.sole_frame[side]
        r_toe = toe_off.toe_line(corner_offsets(robot, side))[0]
        J, drift, _ = toe_off.toe_rows(terms.frame(fid), r_toe, None, 0.0, 0.0)
        J_p, drift_p, a_p = toe_off.toe_rows(terms.frame(fid), r_toe, None, 0.0, 0.0, pitch_accel=2.5)
        np.testing.assert_array_equal(J_p[:5], J[:5])
        assert a_p[5] == 2.5

        def toe(t, fid=fid, r_toe=r_toe):
            return t.frame(fid).p_in_world + t.frame(fid).R_world_frame @ r_toe

        v, a = rate_and_drift(robot, q, w, toe)
        np.testing.assert_allclose(J[:3] @ w, v, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(drift[:3], a, rtol=1e-6, atol=1e-6)
        for row, axis, (J_a, drift_a) in ((3, 0, (J, drift)), (4, 2, (J, drift)), (5, 1, (J_p, drift_p))):
            def along_axis(t, fid=fid, axis=axis):
                return t.frame(fid).R_world_frame[:, axis] @ (t.frame(fid).J[3:] @ w)

            rate, _ = rate_and_drift(robot, q, w, along_axis)
            np.testing.assert_allclose(J_a[row] @ w, along_axis(terms), rtol=1e-12)
            np.testing.assert_allclose(drift_a[row], rate, rtol=1e-5, atol=1e-6)
        omega, _ = angular_rate_and_drift(robot, q, w, lambda t, fid=fid: t.frame(fid).R_world_frame)
        np.testing.assert_allclose(terms.frame(fid).J[3:] @ w, omega, rtol=1e-6, atol=1e-7)
        assert not J[5].any() and drift[5] == 0.0


def test_on_its_toes_the_stance_foot_loads_only_the_toe_corners_and_holds_the_toe_line(robot):
    """single_support_left on its toes: heel f_z = 0, the CoP on the toe line, the toe-line
    centre's acceleration and the roll/yaw rows as asked, the dynamics satisfied; the flat
    foot's pitch row is no longer imposed."""
    s = scenario(robot, "single_support_left")
    terms = RigidBodyTerms(robot)
    terms.update(s.q, s.v)
    wbc = WholeBodyController(robot)
    s.refs.toe_off = {"left": None}
    problem = wbc.build(terms, s.refs)
    out = wbc.solve(terms, problem)
    eps = wbc.config.solver.eps_abs
    centre, heel = wbc.toe("left")
    forces = out.forces[:4]  # the left foot's corners, world axes
    np.testing.assert_allclose(forces[heel, 2], 0.0, atol=10 * eps)
    assert forces[~heel, 2].sum() > 0.5 * robot.total_mass * 9.81
    foot = terms.frame(robot.sole_frame["left"])
    cop = (forces[:, 2] @ terms.corners("left").p_in_world) / forces[:, 2].sum()
    np.testing.assert_allclose((foot.R_world_frame.T @ (cop - foot.p_in_world))[0], centre[0], atol=1e-6)
    hold = s.refs.stance_hold["left"]
    g = wbc.config.gains
    J, drift, a_des = toe_off.toe_rows(foot, centre, hold.p + hold.R @ centre, g.stance_kp, g.stance_kd)
    np.testing.assert_allclose(J[:5] @ out.qdd + drift[:5], a_des[:5], atol=1e-5)
    x = out.solution.x
    np.testing.assert_allclose(problem.A @ x, problem.b, atol=1e-5)


def test_a_foot_goes_onto_its_toes_late_in_swing_with_the_com_ahead_and_leaves_at_a_switch():
    c = ToeOffConfig(enabled=True, lead_time=0.15, min_com_ahead=0.05, height_damping=10.0)
    toes = ToeOff(c)
    toes.single_support("left", time_left=0.2, x_com_ahead=0.1)  # too early
    toes.single_support("left", time_left=0.1, x_com_ahead=0.02)  # CoM not far enough ahead
    assert toes.sides == set() and toes.com_z_accel("left", 0.3) is None
    toes.single_support("left", time_left=0.1, x_com_ahead=0.06)
    assert toes.sides == {"left"}
    assert toes.com_z_accel("left", -0.2) == pytest.approx(2.0)  # z̈ = −K_z ż
    assert toes.com_z_accel("right", -0.2) is None
    toes.single_support("left", time_left=0.3, x_com_ahead=0.0)  # stays on its toes until it lifts
    assert toes.sides == {"left"}
    toes.leave("left")
    assert toes.sides == set()
    off = ToeOff(ToeOffConfig())
    off.single_support("left", time_left=0.0, x_com_ahead=1.0)
    assert off.sides == set()
    with pytest.raises(ConfigError, match="lead_time"):
        ToeOffConfig(lead_time=-0.1)


def test_the_heel_lifts_at_constant_acceleration_then_at_the_rate_limit_then_holds_its_angle():
    """θ̈_des = min(a_θ, K_d (θ̇_max − θ̇), K_p (θ_max − θ) − K_d θ̇); "free" asks nothing."""
    c = ToeOffConfig(enabled=True, pitch_accel=5.0, pitch_rate_max=1.5, pitch_max=0.35, pitch_kp=100.0,
                     pitch_kd=20.0)
    toes = ToeOff(c)
    assert toes.pitch_accel(0.0, 0.0) == pytest.approx(5.0)  # lifting: a_θ
    assert toes.pitch_accel(0.0, 1.45) == pytest.approx(20.0 * 0.05)  # near θ̇_max: the rate limit
    assert toes.pitch_accel(0.34, 0.5) == pytest.approx(100.0 * 0.01 - 20.0 * 0.5)  # near θ_max: PD
    assert toes.pitch_accel(0.4, 0.0) == pytest.approx(-5.0)  # past θ_max: pushed back
    theta, theta_dot, dt = 0.0, 0.0, 1e-3  # integrated, the angle settles at θ_max, never past 1.5 rad/s
    for _ in range(2000):
        theta_dot += toes.pitch_accel(theta, theta_dot) * dt
        theta += theta_dot * dt
        assert theta_dot <= 1.5 + 1e-9
    assert theta == pytest.approx(0.35, abs=1e-3)
    assert ToeOff(ToeOffConfig(pitch="free")).pitch_accel(0.0, 0.0) is None
    with pytest.raises(ConfigError, match="pitch"):
        ToeOffConfig(pitch="flat")


def test_sole_pitch_reads_the_heel_up_angle_of_a_yawed_sole():
    for yaw in (0.0, 1.2, -2.8):
        for pitch in (-0.3, 0.0, 0.2):
            c, s = np.cos(pitch), np.sin(pitch)
            R = rotation_z(yaw) @ np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
            assert toe_off.sole_pitch(R) == pytest.approx(pitch, abs=1e-12)


def test_late_in_swing_the_walker_puts_the_stance_foot_on_its_toes_and_the_qp_unloads_its_heel(robot):
    """Walker.references with toe-off on, 0.1 s before the nominal touchdown: the stance foot is
    on its toes (θ̈_des = a_θ from rest), the swing foot is not; the QP's heel forces are 0;
    with toe-off off (the default) the same tick asks nothing of the toes."""
    s = scenario(robot, "single_support_left")
    terms = RigidBodyTerms(robot)
    terms.update(s.q, s.v)
    for enabled in (True, False):
        config = WalkingConfig(toe_off=ToeOffConfig(enabled=enabled, lead_time=0.15, min_com_ahead=-1.0))
        walker = Walker(robot, config, LegGeometry(robot))
        walker.latch_feet(terms)
        T_swing = config.gait.swing_duration_for(0.4)
        t_swing = T_swing - 0.1
        phase = GaitPhase(Mode.WALK, "left", False, config.gait.T_ds + t_swing, t_swing, step_count=3,
                          swing_duration=T_swing, T_ds=config.gait.T_ds)
        refs = walker.references(terms, phase, np.array([0.4, 0.0, 0.0]), config.gait.stance_width,
                                 robot.nominal_joint_positions())
        if not enabled:
            assert refs.toe_off == {} and refs.com_z_accel is None
            continue
        assert list(refs.toe_off) == ["left"]
        assert refs.toe_off["left"] == pytest.approx(config.toe_off.pitch_accel, abs=0.5)  # foot ~at rest
        wbc = WholeBodyController(robot)
        out = wbc.solve(terms, wbc.build(terms, refs))
        np.testing.assert_allclose(out.forces[:4][wbc.toe("left")[1], 2], 0.0, atol=1e-4)
