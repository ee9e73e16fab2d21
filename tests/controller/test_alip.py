"""ALIP step placement math (paper Eqs. alip_step_to_step … desired_step)."""

import math

import numpy as np
import pytest

from controller import alip

M, DZ, T = 86.2, 0.95, 0.5775


@pytest.mark.parametrize("lam", [0.0, 0.2, 0.5, 0.9])
@pytest.mark.parametrize("T_step,dz", [(0.5775, 0.95), (0.4, 0.9), (0.7, 1.05)])
def test_closed_loop_eigenvalues_are_zero_and_lambda(lam, T_step, dz):
    """Characteristic polynomial z² − λ z: eigenvalues {0, λ} to 1e-9.

    (With λ = 0 the root is double and defective, so eigvals() itself is only √eps-accurate;
    the polynomial coefficients are exact to rounding.) L is scaled by mΔz to make A O(1).
    """
    omega = alip.omega_of(dz)
    k_p = alip.touchdown_gain(omega, T_step, lam)
    A = alip.closed_loop_matrix(omega, M, dz, T_step, k_p)
    D = np.diag([1.0, 1.0 / (M * dz)])
    A_scaled = D @ A @ np.linalg.inv(D)
    np.testing.assert_allclose(np.poly(A_scaled), [1.0, -lam, 0.0], atol=1e-9)
    if lam > 0:
        eig = np.sort(np.linalg.eigvals(A_scaled).real)
        np.testing.assert_allclose(eig, [0.0, lam], atol=1e-9)


def test_touchdown_gain_default_value():
    omega = alip.omega_of(0.95)
    assert alip.touchdown_gain(omega, 0.5775, 0.0) == pytest.approx(0.3268, abs=5e-5)


def test_step_to_step_matrix_solves_the_alip_dynamics():
    """A(ΔT) = expm([[0, 1/(mΔz)], [m g, 0]] ΔT)."""
    from scipy.linalg import expm

    omega = alip.omega_of(DZ)
    F = np.array([[0.0, 1.0 / (M * DZ)], [M * alip.GRAVITY, 0.0]])
    np.testing.assert_allclose(alip.step_to_step_matrix(omega, M, DZ, 0.3), expm(F * 0.3), rtol=1e-12)


def test_desired_step_equals_prediction_law_at_step_start():
    omega = alip.omega_of(DZ)
    k_p = alip.touchdown_gain(omega, T, 0.3)
    x, y, L_x, L_y = -0.1, 0.12, -15.0, 30.0
    _, L_y_T = alip.predict(x, L_y, omega, M, DZ, T)
    _, neg_L_x_T = alip.predict(y, -L_x, omega, M, DZ, T)  # lateral: (y, −L_x) obeys the same map
    expected = alip.next_state_from_prediction(-neg_L_x_T, L_y_T, M, DZ, k_p, 0.01, -0.02, 0.03)
    got = alip.desired_step(x, y, L_x, L_y, M, DZ, omega, T, k_p, 0.01, -0.02, 0.03)
    np.testing.assert_allclose(got, expected, atol=1e-12)


def iterate_gait(v_x, v_y, mu, lam, offsets, steps=60):
    """Walk the step-to-step map; return mean velocity and step width of the last steps."""
    omega = alip.omega_of(DZ)
    k_p = alip.touchdown_gain(omega, T, lam)
    sp, sw = (alip.speed_offset_exact, alip.step_width_offset_exact) if offsets == "exact" else (
        lambda v, o, t, l: alip.speed_offset_paper(v, o, t), lambda m_, o, t, l: alip.step_width_offset_paper(m_, o, t))
    x, L_y, y, L_x = -0.05, 0.0, -0.05, 0.0
    foot = np.zeros(2)
    feet, swing_right = [foot.copy()], True  # first stance: left
    for _ in range(steps):
        x_T, L_y_T = alip.predict(x, L_y, omega, M, DZ, T)
        y_T, neg_L_x_T = alip.predict(y, -L_x, omega, M, DZ, T)
        width = sw(mu, omega, T, lam) * (-1.0 if swing_right else 1.0)
        x_next, y_next = alip.next_state_from_prediction(-neg_L_x_T, L_y_T, M, DZ, k_p,
                                                        sp(v_x, omega, T, lam), sp(v_y, omega, T, lam), width)
        foot = foot + np.array([x_T - x_next, y_T - y_next])
        feet.append(foot.copy())
        x, L_y, y, L_x = x_next, L_y_T, y_next, -neg_L_x_T
        swing_right = not swing_right
    feet = np.array(feet)
    mean_v = (feet[-1] - feet[-21]) / (20 * T)
    width = np.abs(np.diff(feet[-21:, 1]) - v_y * T).mean()
    return mean_v, width


@pytest.mark.parametrize("lam", [0.0, 0.4])
@pytest.mark.parametrize("v_x,v_y", [(0.5, 0.0), (1.4, 0.0), (-0.4, 0.0), (0.0, 0.25), (0.3, -0.2)])
def test_exact_offsets_converge_to_commanded_velocity_and_width(v_x, v_y, lam):
    mean_v, width = iterate_gait(v_x, v_y, 0.275, lam, "exact")
    np.testing.assert_allclose(mean_v, [v_x, v_y], atol=1e-6)
    assert width == pytest.approx(0.275, abs=1e-6)


def test_paper_offsets_undershoot_speed_and_widen_steps():
    """Documents the departure: the paper's capture-point offsets are approximate here."""
    omega = alip.omega_of(DZ)
    mean_v, width = iterate_gait(0.5, 0.0, 0.275, 0.0, "paper")
    ratio = 2 * (math.cosh(omega * T) - 1) / (math.exp(omega * T) - 1)
    assert mean_v[0] == pytest.approx(0.5 * ratio, rel=1e-6)
    assert width > 0.275 * 1.1


def test_alip_state_is_angular_momentum_about_the_base():
    r, L = alip.alip_state(np.array([0.1, 0.0, 0.95]), np.array([0.5, 0.0, 0.0]), np.zeros(3), np.zeros(3), M)
    assert L[1] == pytest.approx(M * 0.95 * 0.5)  # L_y = m Δz ẋ
    r, L = alip.alip_state(np.array([0.0, 0.1, 0.95]), np.array([0.0, 0.5, 0.0]), np.zeros(3), np.zeros(3), M)
    assert L[0] == pytest.approx(-M * 0.95 * 0.5)  # L_x = −m Δz ẏ
