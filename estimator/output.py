"""Filter state -> lcmtypes.state_estimate_t (the STATE_ESTIMATE contract, DESIGN §3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import lcmtypes
from estimator.contact import FootContact
from estimator.inputs import Sample
from estimator.kalman import MEASUREMENT_NAMES, STATE_NAMES
from quickster_hil.robot import SIDES
from quickster_hil.rotations import quat_multiply_wxyz

_STATE_NAMES = list(STATE_NAMES)


@dataclass(frozen=True)
class Snapshot:
    """Everything one estimate reports (base origin already offset from the IMU point)."""

    sample: Sample
    p_base_in_world: np.ndarray  # m
    v_base_in_world: np.ndarray  # m/s
    omega_base_in_base: np.ndarray  # rad/s, bias-corrected gyro rotated into the base frame
    qd: np.ndarray  # rad/s, joint velocities as used by the filter (low-passed if enabled)
    p_sole_in_world: np.ndarray  # (2, 3) m, [left, right]
    covariance_diagonal: np.ndarray  # (12,) in STATE_NAMES order
    innovation: np.ndarray  # (12,) in MEASUREMENT_NAMES order
    contacts: dict[str, FootContact]
    slipping: dict[str, bool]
    nis: dict[str, float]  # zero-velocity NIS per foot
    bias_open: bool  # still averaging the standstill biases


def base_quat_wxyz(quat_world_imu_wxyz, quat_imu_base_wxyz) -> list[float]:
    """q_world_base = q_world_imu ⊗ q_imu_base, unit norm, w >= 0."""
    q = quat_multiply_wxyz(quat_world_imu_wxyz, quat_imu_base_wxyz)
    q = q / np.linalg.norm(q)
    return (q if q[0] >= 0.0 else -q).tolist()


def status_text(snap: Snapshot, note: str) -> str:
    """ "ok", then '; '-separated flags: bias_init, slip:<side> nis=<NIS>, or a reset note."""
    parts = [note] if note else ["ok"]
    if snap.bias_open:
        parts.append("bias_init")
    parts += [f"slip:{side} nis={snap.nis[side]:.0f}" for side in SIDES if snap.slipping[side]]
    return "; ".join(parts)


def build_estimate(snap: Snapshot, joint_names: list[str], quat_imu_base_wxyz,
                   note: str = "") -> lcmtypes.state_estimate_t:
    """The message for one tick. tick_time_ms is left 0: the node measures and fills it."""
    msg = lcmtypes.state_estimate_t()
    msg.utime = snap.sample.utime
    msg.valid = True  # the stale-sensor watchdog (node) is the place that clears this
    msg.status = status_text(snap, note)
    msg.base_position_in_world = snap.p_base_in_world.tolist()
    msg.base_quat_wxyz = base_quat_wxyz(snap.sample.quat_wxyz, quat_imu_base_wxyz)
    msg.base_velocity_in_world = snap.v_base_in_world.tolist()
    msg.base_angular_velocity_in_base = snap.omega_base_in_base.tolist()
    msg.num_joints = len(joint_names)
    msg.joint_name = joint_names
    msg.q = snap.sample.q.tolist()
    msg.qd = snap.qd.tolist()
    msg.foot_contact = [snap.contacts[s].in_contact for s in SIDES]
    msg.contact_probability = [snap.contacts[s].probability for s in SIDES]
    msg.foot_position_in_world = snap.p_sole_in_world.tolist()
    msg.num_states = len(_STATE_NAMES)
    msg.state_name = _STATE_NAMES
    msg.covariance_diagonal = snap.covariance_diagonal.tolist()
    msg.tick_time_ms = 0.0
    msg.num_innovations = len(MEASUREMENT_NAMES)
    msg.innovation = np.asarray(snap.innovation, dtype=float).ravel().tolist()
    return msg
