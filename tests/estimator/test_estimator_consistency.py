"""Filter consistency on the synthetic walk: NIS and Monte-Carlo NEES against χ² bounds.

The filter is run with its noise model matched to the generator: the sim's sensor noise,
no biases (the filter has no bias states: bias estimation off), no unmodelled terms. Then
  - a consistent filter's innovations are white with covariance S, so the time average of
    NIS = yᵀ S⁻¹ y over N samples (m dof each) lies in χ²_{mN}(0.005, 0.995) / N;
  - over M runs × K well-separated instants, the mean NEES = eᵀ P⁻¹ e (m dof) lies in
    χ²_{mMK}(0.005, 0.995) / (MK).
Known approximations (quantified here, documented in estimator/kalman.py): the AHRS jitter
enters the process (tilted gravity) and the kinematics (rotated leg vector) in the same tick,
a correlation the filter does not model; it leaves the velocity up to ~25 % overconfident.
"""

import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from estimator.config import load_config
from estimator.core import Estimator
from estimator_synthetic import Noise, sensor_messages

MATCHED = {"bias.init_time": 0.0, "noise.accel_process_density": 0.0, "noise.kinematics_model_std": 0.0,
           "noise.zero_velocity_std": 0.0, "noise.foot_stance_density": 0.0}
NO_BIAS = dataclasses.replace(Noise(), gyro_bias=(0.0, 0.0, 0.0), accel_bias=(0.0, 0.0, 0.0))
SEEDS = range(3)
DURATION = 6500  # ticks of the 8 s walk used (1 s standing, 1 s ramp, 4.5 s at 0.5 m/s)
INSTANTS = range(1000, DURATION, 200)  # ticks, 0.2 s apart (longer than the error correlation)


def chi2_bounds(n: int, dof: int) -> tuple[float, float]:
    lo, hi = chi2.ppf([0.005, 0.995], dof * n)
    return lo / n, hi / n


def imu_point_truth(robot, truth):
    """Exact position and velocity of the IMU point (what x[0:6] estimates)."""
    ell = truth.R_world_base @ robot.model.frames[robot.imu_frame].placement.translation
    omega_in_world = np.einsum("nij,nj->ni", truth.R_world_base, truth.omega_base_in_base)
    return truth.p_base + ell, truth.v_base + np.cross(omega_in_world, ell)


def collect(robot, truth, noise, overrides):
    """NIS of settled, ungated feet every tick; NEES at INSTANTS; over SEEDS."""
    p_imu, v_imu = imu_point_truth(robot, truth)
    out = {"nis_vel": [], "nis_kin": [], "nees_vel": [], "nees_rel": []}
    for seed in SEEDS:
        est = Estimator(load_config(None, overrides), robot)
        for i, msg in enumerate(sensor_messages(truth, noise, seed)[:DURATION]):
            est.update(msg)
            if i < 500:
                continue
            kf = est.filter.kf
            settled = [side for side in ("left", "right") if est._contacts[side].state.settled]
            for k, side in enumerate(("left", "right")):
                if side in settled and not est._rejected[side]:
                    out["nis_vel"].append(est.nis[side])
                    y, S = kf.y[3 * k:3 * k + 3], kf.S[3 * k:3 * k + 3, 3 * k:3 * k + 3]
                    out["nis_kin"].append(y @ np.linalg.solve(S, y))
            if i in INSTANTS:
                x, P = kf.x, kf.P
                e = x[3:6] - v_imu[i]
                out["nees_vel"].append(e @ np.linalg.solve(P[3:6, 3:6], e))
                for k, side in enumerate(("left", "right")):
                    if side in settled:
                        f = slice(6 + 3 * k, 9 + 3 * k)
                        e = (x[f] - x[0:3]) - (truth.p_sole[i, k] - p_imu[i])
                        P_rel = P[f, f] + P[0:3, 0:3] - P[f, 0:3] - P[0:3, f]
                        out["nees_rel"].append(e @ np.linalg.solve(P_rel, e))
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="module")
def matched_stats(robot, walk_truth):
    return collect(robot, walk_truth, NO_BIAS, MATCHED)


@pytest.fixture(scope="module")
def no_ahrs_jitter_stats(robot, walk_truth):
    noise = dataclasses.replace(NO_BIAS, ahrs_std=0.0)
    return collect(robot, walk_truth, noise, {**MATCHED, "noise.ahrs_std": 1e-9})


def report(name, values, dof):
    lo, hi = chi2_bounds(len(values), dof)
    print(f"\n{name}: mean {values.mean():.3f} over {len(values)} samples, "
          f"99% chi-square bounds [{lo:.3f}, {hi:.3f}] ({dof} dof)")
    return lo, hi


def test_zero_velocity_nis_is_chi_square_over_a_long_walk(matched_stats):
    nis = matched_stats["nis_vel"]
    lo, hi = report("zero-velocity NIS", nis, 3)
    assert len(nis) > 15000
    assert lo <= nis.mean() <= hi


def test_kinematics_nis_is_close_to_chi_square(matched_stats):
    """Within 7 % of its dof (the 99 % χ² band is ±1.3 % here; measured ≈ 2.87: slightly
    conservative, like the white-noise model of the trapezoidal acceleration input)."""
    nis = matched_stats["nis_kin"]
    report("kinematics NIS", nis, 3)
    assert abs(nis.mean() / 3.0 - 1.0) < 0.07


def test_monte_carlo_nees_within_chi_square_bounds_without_ahrs_jitter(no_ahrs_jitter_stats):
    for key in ("nees_vel", "nees_rel"):
        nees = no_ahrs_jitter_stats[key]
        lo, hi = report(f"{key} (no AHRS jitter)", nees, 3)
        assert len(nees) >= 75
        assert lo <= nees.mean() <= hi
    nis = no_ahrs_jitter_stats["nis_vel"]
    lo, hi = report("zero-velocity NIS (no AHRS jitter)", nis, 3)
    assert lo <= nis.mean() <= hi


def test_monte_carlo_nees_with_ahrs_jitter_is_bounded(matched_stats):
    """The documented approximation: at most 35 % overconfident (measured 3.4–3.7 for 3 dof
    depending on the window); relative foot positions stay within the χ² bounds."""
    nees_vel, nees_rel = matched_stats["nees_vel"], matched_stats["nees_rel"]
    report("velocity NEES (with AHRS jitter)", nees_vel, 3)
    lo, hi = report("relative foot position NEES (with AHRS jitter)", nees_rel, 3)
    assert chi2_bounds(len(nees_vel), 3)[0] <= nees_vel.mean() < 1.35 * 3
    assert lo <= nees_rel.mean() <= hi
