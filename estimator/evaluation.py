"""Estimator error against simulator truth (SIM_TRUTH), matched by utime.

`Track` collects the needed fields from a stream of STATE_ESTIMATE or SIM_TRUTH messages
(replay, tests) and `evaluate_tracks` matches and scores two of them with
quickster_hil.state_error.error_vs_truth (its definitions are there; the launcher's
summary.json `estimator_error` uses the same function).
"""

from __future__ import annotations

import numpy as np

from quickster_hil.state_error import error_vs_truth

__all__ = ["Track", "count_touchdowns", "error_vs_truth", "evaluate_tracks"]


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
