"""Stance leg length control (paper §Height Control, Fig. leg_length)."""

import numpy as np
import pinocchio as pin
import pytest

from controller.leg_length import LegGeometry, LegLengthConfig, LegLengthController, Phase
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
    cfg = LegLengthConfig()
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


@pytest.mark.parametrize("l0", [0.70, 0.80])
def test_constant_accelerations(robot, l0):
    """l̈_str is constant within the stance; with reach_l_max it is chosen at STRAIGHTEN entry
    as max(l̈_min, 2 (l_max − l)/τ²) (capped), τ the time left before COLLAPSE."""
    cfg = LegLengthConfig()
    ctl = LegLengthController(cfg, LegGeometry(robot).full_length)
    rows = simulate(ctl, lambda t: 0.0, l0=l0)  # straighten from the start
    tau = cfg.beta * T_STANCE
    expected = np.clip(2 * (ctl.l_max - l0) / tau ** 2, cfg.straighten_accel, cfg.max_straighten_accel)
    straight = [r[2] for r in rows if r[1] is Phase.STRAIGHTEN][:100]
    np.testing.assert_allclose(straight, expected)
    collapse = [r[2] for r in rows if r[1] is Phase.COLLAPSE][:30]
    np.testing.assert_allclose(collapse, -cfg.collapse_accel)


def test_straightening_stops_at_l_max(robot):
    ctl = LegLengthController(LegLengthConfig(beta=1.0), LegGeometry(robot).full_length)
    rows = simulate(ctl, lambda t: 0.0, l0=0.80, T=1.5)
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
