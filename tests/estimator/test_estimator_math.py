"""The filter's math: Jacobians vs finite differences, measurement and process covariances vs
Monte Carlo, the process model's matrices, the lever arm, and contact detection."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.stats import chi2

from estimator.config import ContactConfig, load_config
from estimator.contact import ContactDetector
from estimator.core import Estimator
from estimator.imu import base_from_imu_point
from estimator.kalman import acceleration_covariance, fill_process_noise, fill_transition, \
    measurement_matrix
from estimator.kinematics import LegKinematics
from estimator_synthetic import Gait, Noise, run_estimator, sensor_messages

SIDES = ("left", "right")


def random_leg_configurations(robot, rng, n):
    lo, hi = robot.model.lowerPositionLimit[7:], robot.model.upperPositionLimit[7:]
    return [rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo)) for _ in range(n)]


def test_leg_jacobian_matches_finite_differences(robot):
    kin = LegKinematics(robot)
    h = 1e-6
    for q in random_leg_configurations(robot, np.random.default_rng(0), 5):
        legs = kin.legs(q)
        for i, side in enumerate(SIDES):
            J_fd = np.empty((3, 6))
            for c, row in enumerate(kin.leg_joint_rows[i]):
                dq = np.zeros_like(q)
                dq[row] = h
                J_fd[:, c] = (kin.sole_position(q + dq, side) - kin.sole_position(q - dq, side)) / (2 * h)
            np.testing.assert_allclose(legs.J_leg[i], J_fd, atol=1e-8)
            np.testing.assert_allclose(legs.r_sole_in_base[i], kin.sole_position(q, side), atol=1e-12)


def exact_inputs(robot, truth, i):
    """Exact (q, q̇, ω_base_in_base, R_world_base) of tick i."""
    return truth.q[i], truth.qd[i], truth.omega_base_in_base[i], truth.R_world_base[i]


def test_measurements_equal_the_true_relative_positions_and_velocity(robot, walk_truth):
    """z_kin = p_sole − p_imu; z_vel = v_imu − v_sole (= v_imu for a foot at rest), i.e. the
    zero-velocity row is minus the time derivative of the kinematics row (J q̇ + ω × ρ vs a
    central difference of R ρ(q) along the true motion)."""
    est = Estimator(load_config(), robot)
    ell_b = robot.model.frames[robot.imu_frame].placement.translation
    dt = walk_truth.dt
    for i in range(2600, 5000, 373):
        q, qd, w, R = exact_inputs(robot, walk_truth, i)
        z = est.measurement_model(q, qd, w, R, dt)
        p_imu = walk_truth.p_base[i] + R @ ell_b
        v_imu = walk_truth.v_base[i] + np.cross(R @ w, R @ ell_b)
        for k, side in enumerate(SIDES):
            np.testing.assert_allclose(z[3 * k:3 * k + 3], walk_truth.p_sole[i, k] - p_imu, atol=1e-9)
            z_kin = [est.measurement_model(*exact_inputs(robot, walk_truth, j), dt)[3 * k:3 * k + 3]
                     for j in (i - 1, i + 1)]
            dz_kin_dt = (z_kin[1] - z_kin[0]) / (2 * dt)  # central difference, O(dt²)
            np.testing.assert_allclose(-z[6 + 3 * k:9 + 3 * k], dz_kin_dt, atol=1e-4)
            if walk_truth.load_share[i, k] > 0 and walk_truth.load_share[i + 1, k] > 0:
                np.testing.assert_allclose(z[6 + 3 * k:9 + 3 * k], v_imu, atol=1e-7)


def test_measurement_covariance_matches_monte_carlo(robot, walk_truth):
    """R (with its cross-foot correlations from the shared gyro and AHRS) is the covariance of
    z under the configured sensor noise."""
    cfg = load_config()
    est = Estimator(cfg, robot)
    n, rng, i = 4000, np.random.default_rng(1), 3100
    q, qd, w, R = exact_inputs(robot, walk_truth, i)
    z0 = est.measurement_model(q, qd, w, R, 1e-3)
    R_model = est.R_nominal.copy()
    s = cfg.noise
    zs = np.array([est.measurement_model(q + rng.normal(0, s.encoder_std, q.shape),
                                         qd + rng.normal(0, s.encoder_velocity_std, qd.shape),
                                         w + rng.normal(0, s.gyro_std, 3),
                                         R @ pin.exp3(rng.normal(0, s.ahrs_std, 3)), 1e-3) for _ in range(n)])
    C = np.cov((zs - z0).T)
    d = np.sqrt(np.diag(R_model) - s.kinematics_model_std ** 2 * np.r_[np.ones(6), np.zeros(6)]
                - s.zero_velocity_std ** 2 * np.r_[np.zeros(6), np.ones(6)])
    R_sensors = R_model - np.diag(np.diag(R_model) - d ** 2)  # without the unmodelled terms
    se = np.sqrt((np.outer(d, d) ** 2 + R_sensors ** 2) / n)  # std error of a sample covariance
    assert np.all(np.abs(C - R_sensors) < 5 * se + 1e-12)
    # the shared AHRS jitter makes both feet's kinematics rows strongly correlated
    assert abs(R_sensors[0, 3]) > 0.5 * np.sqrt(R_sensors[0, 0] * R_sensors[3, 3])


def test_acceleration_covariance_matches_monte_carlo():
    """Σ_a = σ_a² I + σ_θ² [f]× [f]×ᵀ: AHRS tilt only leaks gravity into the horizontal axes."""
    rng, n = np.random.default_rng(2), 20000
    f = np.array([0.3, -0.2, 9.9])
    sigma_a, sigma_theta = 0.02, 1e-3
    samples = np.array([pin.exp3(rng.normal(0, sigma_theta, 3)) @ f + rng.normal(0, sigma_a, 3) - f
                        for _ in range(n)])
    C = np.cov(samples.T)
    S = acceleration_covariance(f, sigma_a ** 2, sigma_theta ** 2, 0.0, 1e-3)
    np.testing.assert_allclose(C, S, atol=4 * S.max() / np.sqrt(n))
    assert S[2, 2] - sigma_a ** 2 < 0.01 * (S[0, 0] - sigma_a ** 2)


def test_process_model_is_exact_for_constant_acceleration():
    """F x + B a = [p + dt v + ½dt² a, v + dt a, feet] and Q = B Σ_a Bᵀ + feet random walk."""
    F, B, Q = np.eye(12), np.zeros((12, 3)), np.zeros((12, 12))
    dt = 2e-3
    fill_transition(F, B, dt)
    rng = np.random.default_rng(3)
    x, a = rng.normal(size=12), rng.normal(size=3)
    x_next = F @ x + B @ a
    np.testing.assert_allclose(x_next[0:3], x[0:3] + dt * x[3:6] + 0.5 * dt ** 2 * a)
    np.testing.assert_allclose(x_next[3:6], x[3:6] + dt * a)
    np.testing.assert_allclose(x_next[6:], x[6:])
    Sigma_a = np.cov(rng.normal(size=(3, 50)))
    fill_process_noise(Q, dt, Sigma_a, 0.3, 0.7)
    expected = B @ Sigma_a @ B.T + np.diag(np.r_[np.zeros(6), np.full(3, 0.3 * dt), np.full(3, 0.7 * dt)])
    np.testing.assert_allclose(Q, expected, atol=1e-18)
    H = measurement_matrix()
    np.testing.assert_allclose(H @ x, np.r_[x[6:9] - x[0:3], x[9:12] - x[0:3], x[3:6], x[3:6]])


def test_rocking_base_with_imu_offset_gives_the_base_velocity(robot, truth_for):
    """Feet planted, base origin fixed, base rocking ±0.1 rad at 1.5 Hz: the IMU point moves
    (ω × ℓ up to ~6 cm/s) but the estimated base velocity stays at zero. (The rocking fades
    in from t = 0, so there is no standstill to average biases over: none are simulated and
    bias estimation is off.)"""
    truth = truth_for(Gait(speed=0.0, rock_amplitude=0.1, rock_frequency=1.5), 2.0)
    assert np.abs(truth.v_base).max() < 1e-6
    ell = robot.model.frames[robot.imu_frame].placement.translation
    no_bias = Noise(gyro_bias=(0.0, 0.0, 0.0), accel_bias=(0.0, 0.0, 0.0))
    for noise, tol in ((Noise.exact(), 2e-4), (no_bias, 1e-2)):
        run = run_estimator(robot, truth, noise, seed=7, overrides={"bias.init_time": 0.0})
        x = run.estimator.filter.x
        v_imu_speed = np.abs(np.cross(truth.omega_base_in_base, ell)).max()
        ev = np.linalg.norm(run.velocity_error(truth)[500:], axis=1)
        ep = np.linalg.norm(run.position_error(truth), axis=1)
        print(f"\nrocking base ({'exact' if tol < 1e-3 else 'noisy'}): IMU point speed up to "
              f"{100 * v_imu_speed:.1f} cm/s, max base velocity error {1e3 * ev.max():.2f} mm/s, "
              f"max position error {1e3 * ep.max():.2f} mm")
        assert v_imu_speed > 0.04
        assert ev.max() < tol and ep.max() < 5 * tol
        assert np.isfinite(x).all()


def test_ignoring_the_imu_offset_would_be_wrong_on_the_rocking_base(robot, truth_for):
    """Control for the test above: the same filter told the IMU sits at the base origin."""
    truth = truth_for(Gait(speed=0.0, rock_amplitude=0.1, rock_frequency=1.5), 2.0)
    est = Estimator(load_config(overrides={"bias.init_time": 0.0}), robot)
    est.r_imu_in_base = np.zeros(3)
    v = np.array([est.update(m).base_velocity_in_world for m in sensor_messages(truth, Noise.exact())])
    assert np.linalg.norm(v - truth.v_base, axis=1).max() > 0.02


def test_base_from_imu_point_inverts_the_offset(robot):
    R = pin.exp3(np.array([0.2, -0.4, 1.0]))
    w = np.array([0.3, -1.2, 0.5])
    ell = robot.model.frames[robot.imu_frame].placement.translation
    p_base, v_base = np.array([1.0, 2.0, 0.9]), np.array([0.4, -0.1, 0.05])
    p_imu, v_imu = p_base + R @ ell, v_base + np.cross(w, R @ ell)
    p, v = base_from_imu_point(p_imu, v_imu, R @ ell, w)
    np.testing.assert_allclose(p, p_base, atol=1e-15)
    np.testing.assert_allclose(v, v_base, atol=1e-15)


def test_contact_hysteresis_probability_and_ramp():
    cfg = ContactConfig()
    det = ContactDetector(cfg)
    det.reset(0.0)
    dt, ramp_ticks = 1e-3, int(round(cfg.touchdown_ramp_time / 1e-3))
    assert not det.update(cfg.force_on - 1.0, dt).in_contact  # below on: still off
    assert det.state.probability == pytest.approx(1 / (1 + np.exp(-(cfg.force_on - 1.0 - 90.0) / 15.0)))
    state = det.update(cfg.force_on + 1.0, dt)
    assert state.in_contact and not state.settled and state.ramp == pytest.approx(1 / ramp_ticks)
    for _ in range(ramp_ticks - 1):
        state = det.update(400.0, dt)
    assert state.settled and state.weight == pytest.approx(1.0, abs=1e-5)
    assert det.update(cfg.force_off + 1.0, dt).in_contact  # between thresholds: stays on
    state = det.update(cfg.force_off - 1.0, dt)
    assert not state.in_contact and state.ramp == 0.0 and state.weight == 0.0
    mid = 0.5 * (cfg.force_on + cfg.force_off)
    assert det.update(mid, dt).probability == pytest.approx(0.5)
    assert det.update(-1e6, dt).probability == 0.0  # no overflow


def test_slip_threshold_is_the_chi_square_quantile(robot):
    est = Estimator(load_config(overrides={"slip.false_alarm_probability": 1e-3}), robot)
    assert est.slip_threshold == pytest.approx(chi2.ppf(0.999, 3))
    assert est.slip_threshold == pytest.approx(16.266, abs=1e-3)
