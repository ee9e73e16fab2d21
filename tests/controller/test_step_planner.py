"""The step planner evaluates Eq. (desired_step) about the stance sole, in its heading frame."""

import math

import numpy as np
import pytest

from controller import alip
from controller.gait import GaitConfig
from controller.rolling_contact import RollingContactConfig
from controller.step_planner import AlipConfig, StepPlanner

M = 86.2


def planner(**alip_kw):
    return StepPlanner(AlipConfig(**alip_kw), GaitConfig(), RollingContactConfig(), M, (-0.105, 0.105))


def state(x, y, vx, vy, dz=0.95):
    """CoM relative to a stance sole at the origin, moving at (vx, vy), no centroidal momentum."""
    return np.array([x, y, dz]), np.array([vx, vy, 0.0]), np.zeros(3), np.zeros(3)


def test_at_step_start_the_target_is_eq_desired_step():
    p = planner(lam=0.2)
    T, w = p.T, p.omega[0]
    p_com, v_com, k, p_st = state(-0.12, -0.13, 0.45, 0.30)
    plan = p.plan(p_com, v_com, k, p_st, 0.0, T, np.array([0.5, 0.0, 0.0]), 0.275, "right")
    x, y, L_x, L_y = plan.alip_now
    sp_x, sp_y, sw = p.offsets(np.array([0.5, 0.0, 0.0]), 0.275, "right")
    x_next, y_next = alip.desired_step(x, y, L_x, L_y, M, 0.95, w, T, p.k_p[0], sp_x, sp_y, sw)
    x_T, y_T = plan.alip_predicted[:2]
    np.testing.assert_allclose(plan.touchdown_in_world[:2], [x_T - x_next, y_T - y_next], atol=1e-12)


def test_rotating_the_stance_rotates_the_plan():
    p = planner()
    args = (np.array([0.3, 0.0, 0.0]), 0.275, "left")
    base = p.plan(*state(-0.1, 0.1, 0.3, -0.2), 0.0, 0.3, *args)
    yaw = 1.1
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    p_com, v_com, k, p_st = state(-0.1, 0.1, 0.3, -0.2)
    turned = p.plan(R @ p_com, R @ v_com, k, p_st, yaw, 0.3, *args)
    np.testing.assert_allclose(turned.touchdown_in_world, R @ base.touchdown_in_world, atol=1e-12)
    np.testing.assert_allclose(turned.alip_now, base.alip_now, atol=1e-12)


def test_turning_places_the_foot_in_the_turned_frame():
    """A yaw rate rotates the next step frame by yaw_rate T: with no momentum the foot's offset
    from the predicted CoM is the width term alone, and it turns by exactly that angle."""
    p = planner()
    at_rest_over_foot = state(0.0, 0.0, 0.0, 0.0)  # L stays 0, so only Δξ_sw places the foot
    still = p.plan(*at_rest_over_foot, 0.0, 0.2, np.zeros(3), 2.0, "right")
    turning = p.plan(*at_rest_over_foot, 0.0, 0.2, np.array([0, 0, 0.5]), 2.0, "right")
    assert still.clamp_error == 0.0 and turning.clamp_error == 0.0
    assert turning.touchdown_yaw == pytest.approx(0.5 * p.T)
    com_T = still.alip_predicted[:2]
    r_still = still.touchdown_in_world[:2] - com_T
    r_turn = turning.touchdown_in_world[:2] - com_T
    assert np.linalg.norm(r_turn) == pytest.approx(np.linalg.norm(r_still), rel=1e-9)
    angle = math.atan2(r_turn[1], r_turn[0]) - math.atan2(r_still[1], r_still[0])
    assert angle == pytest.approx(0.5 * p.T, abs=1e-9)


def test_the_step_target_never_crosses_under_the_stance_foot_and_stays_within_reach():
    p = planner()
    g = GaitConfig()
    # moving hard toward the left while the left foot swings... and the right foot swinging
    plan = p.plan(*state(0.0, 0.05, 0.0, 1.0), 0.0, 0.3, np.zeros(3), 0.275, "right")
    assert plan.touchdown_in_world[1] <= -g.min_step_width + 1e-12
    assert plan.clamp_error > 0.0
    far = p.plan(*state(0.6, 0.0, 2.0, 0.0), 0.0, 0.3, np.zeros(3), 0.275, "left")
    assert abs(far.touchdown_in_world[0]) <= g.max_step_length + 1e-12
    wide = p.plan(*state(0.0, 0.3, 0.0, 3.0), 0.0, 0.3, np.zeros(3), 0.275, "left")
    assert wide.touchdown_in_world[1] == pytest.approx(g.max_step_width, abs=1e-12)
    assert wide.clamp_error > 0.0


@pytest.mark.parametrize("vx, lam", [(0.5, 0.0), (1.0, 0.0), (1.2, 0.3), (1.4, 0.6), (2.0, 0.6)])
def test_fast_walking_places_the_pole_at_the_scheduled_lambda(vx, lam):
    """k_p follows λ(|vx|): the closed-loop step-to-step map then has eigenvalue λ."""
    p = planner(lam=0.0, fast_lam=0.6, fast_lam_speeds=(1.0, 1.4))
    p.set_speed(vx)
    assert p.lam == pytest.approx(lam)
    np.testing.assert_allclose(p.k_p, [alip.touchdown_gain(w, p.T, lam) for w in p.omega], rtol=1e-12)
