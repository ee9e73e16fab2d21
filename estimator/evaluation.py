"""Estimator error against simulator truth (SIM_TRUTH), matched by utime.

    error_vs_truth(p_true=..., p_est=..., v_true=..., v_est=..., quat_true_wxyz=..., quat_est_wxyz=...)
        -> {position_rms_m, velocity_rms_mps, orientation_rms_rad, horizontal_drift_m, ...}

is what the launcher's summary.json `estimator_error` uses (quickster_hil/summary.py), on rows
already matched by utime. `Track` collects the needed fields from a stream of STATE_ESTIMATE or
SIM_TRUTH messages (replay, tests) and `evaluate_tracks` matches and scores two of them.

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


class Track:
    """utime, base position, quaternion, velocity (and foot contact) from a message stream.

    Works for STATE_ESTIMATE (only `valid` estimates are kept) and SIM_TRUTH alike; a repeated
    utime keeps the last message."""

    def __init__(self):
        self._rows: dict[int, tuple] = {}

    def add(self, msg) -> None:
        if not getattr(msg, "valid", True):
            return
        self._rows[int(msg.utime)] = (tuple(msg.base_position_in_world), tuple(msg.base_quat_wxyz),
                                      tuple(msg.base_velocity_in_world), tuple(msg.foot_contact))

    def __len__(self) -> int:
        return len(self._rows)

    def arrays(self, utimes=None) -> dict[str, np.ndarray]:
        keys = sorted(self._rows) if utimes is None else list(utimes)
        rows = [self._rows[k] for k in keys]
        return {"utime": np.array(keys, dtype=np.int64),
                "p": np.array([r[0] for r in rows]).reshape(-1, 3),
                "quat_wxyz": np.array([r[1] for r in rows]).reshape(-1, 4),
                "v": np.array([r[2] for r in rows]).reshape(-1, 3),
                "contact": np.array([r[3] for r in rows], dtype=bool).reshape(-1, 2)}

    def utimes(self) -> set[int]:
        return set(self._rows)


def count_touchdowns(contact: np.ndarray) -> int:
    """Rising edges of either foot's contact flag ((N, 2) bools): the number of steps taken."""
    contact = np.asarray(contact, dtype=bool)
    return int(np.sum(contact[1:] & ~contact[:-1])) if len(contact) > 1 else 0


def evaluate_tracks(estimates: Track, truth: Track) -> dict | None:
    """error_vs_truth over the utimes both tracks have, plus steps and drift per 10 steps.
    None when nothing matches."""
    common = sorted(estimates.utimes() & truth.utimes())
    if not common:
        return None
    e, t = estimates.arrays(common), truth.arrays(common)
    result = error_vs_truth(p_true=t["p"], p_est=e["p"], v_true=t["v"], v_est=e["v"],
                            quat_true_wxyz=t["quat_wxyz"], quat_est_wxyz=e["quat_wxyz"])
    steps = count_touchdowns(t["contact"])
    result["steps"] = steps
    result["horizontal_drift_per_10_steps_m"] = (10.0 * result["horizontal_drift_m"] / steps
                                                 if steps else None)
    return result
