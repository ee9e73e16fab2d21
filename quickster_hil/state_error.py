"""Estimator error against simulator truth, on rows already matched by utime (the launcher's
summary.json `estimator_error`, the estimator's replay and tests).

Definitions (N matched samples, e = estimate − truth):
    position_rms_m      = √(mean |e_p|²)                      base origin, 3-D, world
    velocity_rms_mps    = √(mean |e_v|²)                      base origin, 3-D, world
    orientation_rms_rad = √(mean |log(R_trueᵀ R_est)|²)       rotation angle of the error
    horizontal_drift_m  = |e_p,xy(last) − e_p,xy(first)|      odometry drift over the run
    distance_m          = horizontal path length of the true base
"""

from __future__ import annotations

import numpy as np


def _rotation_angles(quat_true_wxyz: np.ndarray, quat_est_wxyz: np.ndarray) -> np.ndarray:
    """Angle of R_trueᵀ R_est per row: 2 acos(|⟨q_true, q_est⟩|) for unit quaternions [rad]."""
    qt = quat_true_wxyz / np.linalg.norm(quat_true_wxyz, axis=1, keepdims=True)
    qe = quat_est_wxyz / np.linalg.norm(quat_est_wxyz, axis=1, keepdims=True)
    dot = np.clip(np.abs(np.sum(qt * qe, axis=1)), 0.0, 1.0)
    return 2.0 * np.arccos(dot)


def error_vs_truth(*, p_true, p_est, v_true, v_est, quat_true_wxyz, quat_est_wxyz) -> dict:
    """Errors of matched rows ((N, 3) positions/velocities, (N, 4) quaternions). N ≥ 1."""
    p_true, p_est = np.asarray(p_true, float), np.asarray(p_est, float)
    e_p = p_est - p_true
    e_v = np.asarray(v_est, float) - np.asarray(v_true, float)
    angles = _rotation_angles(np.asarray(quat_true_wxyz, float), np.asarray(quat_est_wxyz, float))
    distance = float(np.sum(np.linalg.norm(np.diff(p_true[:, :2], axis=0), axis=1)))
    drift = float(np.linalg.norm(e_p[-1, :2] - e_p[0, :2]))
    return {
        "samples": int(len(e_p)),
        "position_rms_m": float(np.sqrt(np.mean(np.sum(e_p ** 2, axis=1)))),
        "velocity_rms_mps": float(np.sqrt(np.mean(np.sum(e_v ** 2, axis=1)))),
        "orientation_rms_rad": float(np.sqrt(np.mean(angles ** 2))),
        "position_max_m": float(np.max(np.linalg.norm(e_p, axis=1))),
        "vertical_rms_m": float(np.sqrt(np.mean(e_p[:, 2] ** 2))),
        "horizontal_drift_m": drift,
        "distance_m": distance,
        "drift_fraction_of_distance": drift / distance if distance > 0.1 else None,
    }
