"""Rolling contact (paper Eq. rolling_contact and rolling_contact_dynamics)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from controller.rolling_contact import (RollingContactConfig, cop_in_world, effective_omega,
                                        nominal_cop_in_sole, predict_rolling)
from quickster_hil.rotations import rotation_z

L, W = 0.25, 0.12
ON = RollingContactConfig()


def test_cop_is_alpha_times_com_offset_inside_the_sole():
    """Eq. (rolling_contact) in x-y: r_cop = α x while α x is inside the sole."""
    r = nominal_cop_in_sole(np.array([0.1, 0.03, 0.9]), ON, L, W)
    np.testing.assert_allclose(r, [0.6 * 0.1, 0.6 * 0.03])


@pytest.mark.parametrize("y", [-0.1, 0.1])
def test_lateral_cop_stops_at_the_side_edge_and_can_be_switched_off(y):
    """The CoM 10 cm to one side clamps the CoP to that side's edge (less the margin); with
    `lateral` off the CoP stays on the sole's centre line, still rolling heel to toe."""
    r_cop = nominal_cop_in_sole(np.array([0.0, y, 0.9]), ON, L, W)
    assert r_cop[1] == pytest.approx(np.sign(y) * (W / 2 - 0.02))
    sagittal = RollingContactConfig(lateral=False)
    r_cop = nominal_cop_in_sole(np.array([0.1, y, 0.9]), sagittal, L, W)
    np.testing.assert_allclose(r_cop, [0.06, 0.0])


@pytest.mark.parametrize("x,expected", [(-0.5, -(L / 2 - 0.02)), (0.5, L / 2 - 0.02)])
def test_heel_at_heel_strike_toe_until_toe_off(x, expected):
    """CoM far behind the foot (heel strike) clamps to the heel; far ahead (toe-off) to the toe."""
    assert nominal_cop_in_sole(np.array([x, 0.0, 0.9]), ON, L, W)[0] == pytest.approx(expected)


def test_cop_rolls_monotonically_from_heel_to_toe():
    xs = np.linspace(-0.3, 0.3, 61)
    r = [nominal_cop_in_sole(np.array([x, 0.0, 0.9]), ON, L, W)[0] for x in xs]
    assert np.all(np.diff(r) >= 0) and r[0] < 0 < r[-1]


def test_switched_off_the_cop_stays_at_the_sole_centre():
    off = RollingContactConfig(enabled=False)
    np.testing.assert_allclose(nominal_cop_in_sole(np.array([0.2, 0.1, 0.9]), off, L, W), [0, 0])
    assert effective_omega(3.2, off) == 3.2


def test_effective_omega_is_a_longer_pendulum():
    """ẍ = ω²(1 − α) x behaves like a pendulum of height Δz/(1 − α)."""
    omega = np.sqrt(9.81 / 0.95)
    assert effective_omega(omega, ON) == pytest.approx(np.sqrt(9.81 / (0.95 / (1 - 0.6))))


def test_cop_in_world_follows_the_sole_pose():
    p = cop_in_world(np.array([1.0, 2.0, 0.0]), rotation_z(np.pi / 2), np.array([0.1, 0.0]))
    np.testing.assert_allclose(p, [1.0, 2.1, 0.0], atol=1e-12)


def test_piecewise_prediction_matches_numerical_integration():
    omega, alpha, r_lo, r_hi = 3.213, 0.6, -0.105, 0.105

    def rhs(_t, s):
        x, v = s
        return [v, omega ** 2 * (x - np.clip(alpha * x, r_lo, r_hi))]

    rng = np.random.default_rng(0)
    for _ in range(100):
        x0, v0, T = rng.uniform(-0.4, 0.4), rng.uniform(-1.5, 1.5), rng.uniform(0.01, 0.7)
        ref = solve_ivp(rhs, (0, T), [x0, v0], rtol=1e-11, atol=1e-12, max_step=0.002).y[:, -1]
        np.testing.assert_allclose(predict_rolling(x0, v0, omega, T, alpha, r_lo, r_hi), ref, atol=1e-7)
