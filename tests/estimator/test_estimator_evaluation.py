"""estimator/evaluation.py: errors vs truth on constructed cases with known answers."""

import numpy as np
import pytest

import lcmtypes
from estimator.evaluation import Track, count_touchdowns, error_vs_truth, evaluate_tracks
from quickster_hil.rotations import matrix_to_quat_wxyz, rotation_z


def straight_walk(n=201):
    t = np.linspace(0.0, 2.0, n)
    p = np.stack([0.5 * t, 0.0 * t, np.full(n, 0.95)], axis=1)
    v = np.tile([0.5, 0.0, 0.0], (n, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return p, v, quat


def test_constant_offsets():
    p, v, quat = straight_walk()
    err = error_vs_truth(p_true=p, p_est=p + [0.03, -0.04, 0.0], v_true=v, v_est=v + [0.0, 0.0, 0.02],
                         quat_true_wxyz=quat, quat_est_wxyz=np.tile(matrix_to_quat_wxyz(rotation_z(0.1)), (len(p), 1)))
    assert err["position_rms_m"] == pytest.approx(0.05)
    assert err["velocity_rms_mps"] == pytest.approx(0.02)
    assert err["orientation_rms_rad"] == pytest.approx(0.1)
    assert err["horizontal_drift_m"] == pytest.approx(0.0, abs=1e-12)  # constant offset: no drift
    assert err["distance_m"] == pytest.approx(1.0)
    assert err["samples"] == len(p)


def test_drift_and_sign_insensitive_quaternions():
    p, v, quat = straight_walk()
    ramp = np.linspace(0.0, 1.0, len(p))[:, None] * [0.06, 0.08, 0.0]
    err = error_vs_truth(p_true=p, p_est=p + ramp, v_true=v, v_est=v, quat_true_wxyz=quat, quat_est_wxyz=-quat)
    assert err["horizontal_drift_m"] == pytest.approx(0.1)
    assert err["drift_fraction_of_distance"] == pytest.approx(0.1)
    assert err["orientation_rms_rad"] == pytest.approx(0.0, abs=1e-6)  # −q is the same rotation
    assert err["position_rms_m"] == pytest.approx(0.1 * np.sqrt(np.mean(np.linspace(0, 1, len(p)) ** 2)))


def estimate(utime, x, valid=True):
    m = lcmtypes.state_estimate_t()
    m.utime, m.valid = utime, valid
    m.base_position_in_world, m.base_quat_wxyz = [x, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]
    m.base_velocity_in_world, m.foot_contact = [0.5, 0.0, 0.0], [True, True]
    return m


def truth(utime, x, contact):
    m = lcmtypes.sim_truth_t()
    m.utime = utime
    m.base_position_in_world, m.base_quat_wxyz = [x, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]
    m.base_velocity_in_world, m.foot_contact = [0.5, 0.0, 0.0], contact
    return m


def test_tracks_match_by_utime_and_skip_invalid_estimates():
    est, tru = Track(), Track()
    contacts = [[True, True], [True, False], [True, False], [True, True], [False, True], [True, True]]
    for k, c in enumerate(contacts):
        tru.add(truth(1000 * k, 0.1 * k, c))
        if k != 2:
            est.add(estimate(1000 * k, 0.1 * k + 0.01, valid=k != 4))
    est.add(estimate(99_000, 5.0))  # no truth at this utime: ignored
    result = evaluate_tracks(est, tru)
    assert result["samples"] == 4  # utimes 0, 1000, 3000, 5000
    assert result["position_rms_m"] == pytest.approx(0.01)
    assert result["steps"] == 1  # right foot touches down at 3000 (4000 has no estimate)
    assert evaluate_tracks(Track(), tru) is None


def test_count_touchdowns():
    c = np.array([[1, 1], [1, 0], [1, 0], [1, 1], [0, 1], [1, 1], [1, 0]], dtype=bool)
    assert count_touchdowns(c) == 2
    assert count_touchdowns(c[:1]) == 0
