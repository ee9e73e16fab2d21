"""Stance leg length control (paper §Height Control, Fig. leg_length)."""

import numpy as np
import pinocchio as pin
import pytest

from controller.leg_length import (LegGeometry, LegLengthConfig, LegLengthController, Phase, com_along_travel,
                                   knee_chain)
from controller.wbc.kinematics import RigidBodyTerms
from quickster_hil.model import load_model, neutral_standing

T_STANCE = 0.5775


@pytest.fixture(scope="module")
def robot():
    return load_model()


def simulate(controller, x_of_t, l0, dt=0.001, T=T_STANCE):
    """Integrate l̈_des exactly (a perfect QP) through one stance; return (t, phase, l̈, l)."""
    controller.touchdown(l0)
    l, l_dot, rows = l0, 0.0, []
    for k in range(int(T / dt)):
        t = k * dt
        a = controller.update(t, T, x_of_t(t), l, l_dot)
        rows.append((t, controller.phase, a, l))
        l, l_dot = l + l_dot * dt + 0.5 * a * dt * dt, l_dot + a * dt
    return rows


def test_hold_then_straighten_then_collapse(robot):
    legs = LegGeometry(robot)
    cfg = LegLengthConfig(beta=0.8)
    ctl = LegLengthController(cfg, legs.full_length)
    rows = simulate(ctl, lambda t: -0.15 + 0.5 * t, l0=0.78)
    phases = [r[1] for r in rows]
    first = {p: next(i for i, q in enumerate(phases) if q is p) for p in Phase}
    assert first[Phase.HOLD] < first[Phase.STRAIGHTEN] < first[Phase.COLLAPSE]
    # straightening starts once the CoM reaches the foot (x >= -straighten_distance) ...
    assert rows[first[Phase.STRAIGHTEN]][0] == pytest.approx(0.3, abs=0.002)
    # ... and the collapse after the fraction β of stance time
    assert rows[first[Phase.COLLAPSE]][0] == pytest.approx(cfg.beta * T_STANCE, abs=0.002)
    hold = [r for r in rows if r[1] is Phase.HOLD]
    assert max(abs(r[3] - 0.78) for r in hold) < 1e-9  # HOLD keeps l₀


@pytest.mark.parametrize("heading_deg", [0.0, 180.0, 90.0, -90.0, 30.0])
def test_com_along_travel_is_negative_while_approaching_whatever_the_direction(heading_deg):
    """Along a straight CoM path at 0.5 m/s in any direction past a foot 0.1 m to its side,
    s = (c − p)·ċ/‖ċ‖ runs from −0.2 m (0.4 s before the closest approach) through 0 to +0.2 m."""
    u = np.array([np.cos(np.radians(heading_deg)), np.sin(np.radians(heading_deg)), 0.0])
    side = np.array([-u[1], u[0], 0.0])
    p_foot = np.array([1.0, 2.0, 0.0])
    for t, expected in ((-0.4, -0.2), (0.0, 0.0), (0.4, 0.2)):
        p_com = p_foot + 0.1 * side + 0.5 * t * u + np.array([0.0, 0.0, 0.9])
        v_com = 0.5 * u + np.array([0.0, 0.0, 0.3])  # vertical velocity plays no part
        assert com_along_travel(p_com, v_com, p_foot) == pytest.approx(expected, abs=1e-12)


def test_com_along_travel_below_v_min_scales_by_v_min():
    """Nearly standing (‖ċ‖ < v_min) the sign still says approach or not, scaled by 1/v_min."""
    s = com_along_travel(np.array([0.1, 0.0, 0.9]), np.array([-0.01, 0.0, 0.0]), np.zeros(3), v_min=0.05)
    assert s == pytest.approx(0.1 * -0.01 / 0.05)


@pytest.mark.parametrize("l0", [0.76, 0.80])
def test_constant_accelerations(robot, l0):
    """Tracked exactly, the re-aimed l̈_str = 2 (l_max − l − l̇ τ)/τ² stays at the one constant
    value of its first tick (here 2 (l_max − l₀)/(βT + δ)², under the cap), and COLLAPSE is −l̈_cl."""
    cfg = LegLengthConfig(beta=0.8, max_straighten_accel=10.0)
    ctl = LegLengthController(cfg, LegGeometry(robot).full_length)
    rows = simulate(ctl, lambda t: 0.0, l0=l0)  # straighten from the start
    tau = cfg.beta * T_STANCE + cfg.straighten_lead_s
    expected = 2 * (ctl.l_max - l0) / tau ** 2
    straight = [r[2] for r in rows if r[1] is Phase.STRAIGHTEN]
    assert len(straight) > 400
    np.testing.assert_allclose(straight, expected, rtol=1e-6)
    collapse = [r[2] for r in rows if r[1] is Phase.COLLAPSE][:30]
    np.testing.assert_allclose(collapse, -cfg.collapse_accel)


def test_straightening_arrives_at_l_max_the_lead_after_the_stance_end(robot):
    """With β = 1 the leg is still lengthening at the end of stance, δ short of l_max:
    l_max − l(T) = l̇(T) δ + l̈_str δ²/2 (the rest of its constant-acceleration arc)."""
    cfg = LegLengthConfig(beta=1.0)
    ctl = LegLengthController(cfg, LegGeometry(robot).full_length)
    rows = simulate(ctl, lambda t: 0.0, l0=0.80)
    (t1, _, a1, l1), (t2, _, a2, l2) = rows[-2], rows[-1]
    l_dot, delta = (l2 - l1) / (t2 - t1), cfg.straighten_lead_s + (T_STANCE - t2)
    assert max(r[3] for r in rows) < ctl.l_max
    assert l_dot > 0.05 and a2 == pytest.approx(a1)
    assert ctl.l_max - l2 == pytest.approx(l_dot * delta + 0.5 * a2 * delta ** 2, abs=1e-5)


def test_straightening_is_capped_and_reaims_after_a_disturbance(robot):
    """A leg far from l_max with little time is capped at +max_straighten_accel; a leg already
    rising too fast for the time left is decelerated (negative l̈_str) rather than stopped hard."""
    cfg = LegLengthConfig(beta=1.0)
    ctl = LegLengthController(cfg, LegGeometry(robot).full_length)
    ctl.touchdown(0.70)
    assert ctl.update(0.40, T_STANCE, 0.0, 0.70, 0.0) == pytest.approx(cfg.max_straighten_accel)
    tau = T_STANCE - 0.30 + cfg.straighten_lead_s
    l, l_dot = ctl.l_max - 0.02, 0.25
    assert ctl.update(0.30, T_STANCE, 0.0, l, l_dot) == pytest.approx(2 * (0.02 - l_dot * tau) / tau ** 2)


def test_straightening_keeps_to_the_speed_limit(robot):
    """From 0.70 m the arc to l_max would pass 0.4 m/s; l̇ stays at max_speed instead."""
    cfg = LegLengthConfig(beta=0.8)
    ctl = LegLengthController(cfg, LegGeometry(robot).full_length)
    rows = simulate(ctl, lambda t: 0.0, l0=0.70)
    l = np.array([r[3] for r in rows if r[1] is Phase.STRAIGHTEN])
    l_dot = np.diff(l) / 0.001
    assert l_dot.max() == pytest.approx(cfg.max_speed, abs=0.02)


def test_paper_constant_law_stops_at_l_max(robot):
    """reach_l_max = false: the paper's fixed l̈_str, braking to arrive at l_max at rest."""
    cfg = LegLengthConfig(beta=1.0, reach_l_max=False)
    ctl = LegLengthController(cfg, LegGeometry(robot).full_length)
    rows = simulate(ctl, lambda t: 0.0, l0=0.80, T=1.5)
    assert rows[0][2] == pytest.approx(cfg.straighten_accel)
    assert max(r[3] for r in rows) <= ctl.l_max + 1e-3
    assert rows[-1][3] == pytest.approx(ctl.l_max, abs=2e-3)


def test_leg_length_jacobian_is_the_knee_column_and_matches_finite_differences(robot):
    """For this leg J_l has only the knee entry: the paper's knee acceleration (DESIGN §5)."""
    legs = LegGeometry(robot)
    terms = RigidBodyTerms(robot)
    q, _ = neutral_standing(robot)
    rng = np.random.default_rng(1)
    v = rng.normal(size=robot.nv)
    terms.update(q, v)
    for side in ("left", "right"):
        lk = legs.kinematics(terms, side)
        knee = robot.joint_v_index(robot.files.config.legs[side].knee_joint)
        others = np.delete(lk.J, knee)
        assert np.max(np.abs(others)) < 1e-9 and abs(lk.J[knee]) > 0.05
        eps = 1e-6
        terms.update(pin.integrate(robot.model, q, v * eps), v)
        l_plus = legs.kinematics(terms, side).l
        terms.update(q, v)
        assert (l_plus - lk.l) / eps == pytest.approx(lk.J @ v, rel=1e-4, abs=1e-7)


def test_knee_closed_form_equals_the_two_point_form_at_random_states(robot):
    """l² = P + B sin θ + C cos θ of the knee gives the same l, l̇, J_l, J̇_l v as the distance
    of the hip-pitch and ankle-pitch centres from Pinocchio's frames, anywhere in the joint
    ranges and at large velocities."""
    legs = LegGeometry(robot)
    assert all(legs.knee_chains[s] is not None for s in ("left", "right"))
    terms = RigidBodyTerms(robot)
    rng = np.random.default_rng(7)
    lower, upper = robot.model.lowerPositionLimit[7:], robot.model.upperPositionLimit[7:]
    for _ in range(50):
        q, _ = neutral_standing(robot)
        q[7:] = rng.uniform(lower, upper)
        v = 3.0 * rng.normal(size=robot.nv)
        terms.update(q, v)
        for side in ("left", "right"):
            closed = legs.knee_chains[side].kinematics(q, v)
            frames = legs.kinematics_from_frames(terms, side)
            assert closed.l == pytest.approx(frames.l, abs=1e-12)
            assert closed.l_dot == pytest.approx(frames.l_dot, abs=1e-11)
            np.testing.assert_allclose(closed.J, frames.J, atol=1e-12)
            assert closed.Jdot_v == pytest.approx(frames.Jdot_v, abs=1e-9)
            assert legs.kinematics(terms, side).l == closed.l  # the closed form is what is used


def test_no_knee_chain_when_the_length_depends_on_other_joints(robot):
    """Hip pitch to sole: the ankle joints lie between, so the fit fails its check and the
    general form is used."""
    cfg = robot.files.config.legs["left"]
    hip, sole = robot.model.getFrameId(cfg.hip_pitch_joint), robot.sole_frame["left"]
    assert knee_chain(robot, cfg.knee_joint, (hip, sole), 1e-9) is None
    assert knee_chain(robot, cfg.knee_joint, LegGeometry(robot).frames["left"], 1e-9) is not None


def test_l_max_shortens_linearly_with_the_commanded_speed(robot):
    """l_max = l_max_fraction · L up to the first fast speed, fast_l_max_fraction · L from the
    second, linear in between (|vx|: backward walking alike), fixed at each touchdown."""
    legs = LegGeometry(robot)
    cfg = LegLengthConfig()
    ctl = LegLengthController(cfg, legs.full_length)
    (v_lo, v_hi), L = cfg.fast_l_max_speeds, legs.full_length
    for vx in (0.0, 0.5, v_lo, -v_lo):
        assert ctl.l_max_for(vx) == pytest.approx(cfg.l_max_fraction * L, abs=1e-12)
    for vx in (v_hi, 2.0, -v_hi):
        assert ctl.l_max_for(vx) == pytest.approx(cfg.fast_l_max_fraction * L, abs=1e-12)
    middle = 0.5 * (cfg.l_max_fraction + cfg.fast_l_max_fraction) * L
    assert ctl.l_max_for(0.5 * (v_lo + v_hi)) == pytest.approx(middle, abs=1e-12)
    ctl.touchdown(0.99 * L, vx=v_hi)  # a touchdown above this stance's l_max holds l_max
    assert ctl.l_max == pytest.approx(cfg.fast_l_max_fraction * L) and ctl.l0 == ctl.l_max
    slow = LegLengthController(LegLengthConfig(beta=1.0), L)
    slow.touchdown(0.8, vx=v_hi)
    rows = simulate(slow, lambda t: 0.0, l0=0.80, T=1.5)  # simulate's touchdown: vx = 0
    assert rows[-1][3] == pytest.approx(cfg.l_max_fraction * L, abs=2e-3)  # the full l_max again


def test_hold_gains_and_beta_stiffen_with_the_commanded_speed(robot):
    """A soft HOLD and no collapse when slow (configured: the default is the stiff hold); HOLD's
    gains reach kp, kd and β fast_beta over fast_l_max_speeds (like l_max), fixed at each
    touchdown."""
    cfg = LegLengthConfig(touchdown_kp=40.0, touchdown_kd=12.0, beta=1.0)
    ctl = LegLengthController(cfg, LegGeometry(robot).full_length)
    (v_lo, v_hi) = cfg.fast_l_max_speeds
    ctl.touchdown(0.78, vx=0.5 * v_lo)
    assert (ctl.kp, ctl.kd, ctl.beta) == (cfg.touchdown_kp, cfg.touchdown_kd, cfg.beta)
    ctl.touchdown(0.78, vx=-v_hi)
    assert (ctl.kp, ctl.kd, ctl.beta) == pytest.approx((cfg.kp, cfg.kd, cfg.fast_beta))
    ctl.touchdown(0.78, vx=0.5 * (v_lo + v_hi))
    assert ctl.kd == pytest.approx(0.5 * (cfg.touchdown_kd + cfg.kd))
    # the HOLD law uses this stance's gains: l̈ = kp (l₀ − l) − kd l̇
    assert ctl.update(0.0, 0.5, -0.2, 0.77, -0.1) == pytest.approx(ctl.kp * 0.01 + ctl.kd * 0.1)
    # fast: the collapse starts after β T
    T = 0.5
    ctl.touchdown(0.78, vx=v_hi)
    ctl.update(0.0, T, 0.0, 0.78, 0.0)
    assert ctl.update(0.81 * T, T, 0.1, 0.78, 0.0) == -cfg.collapse_accel and ctl.phase is Phase.COLLAPSE
