"""Validators for every incoming message: sizes, joint names vs the model, finiteness, ranges.

Each `make_*` returns a function that raises `MessageRejected` with a short reason; pass it
to `Bus.subscribe(..., validate=...)` so bad messages are counted and dropped, never applied.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable, Sequence

import numpy as np

from quickster_hil.bus import MessageRejected

Validator = Callable[[object], None]

MAX_ABS_JOINT_ANGLE = 4 * math.pi  # rad
MAX_ABS_JOINT_VELOCITY = 100.0  # rad/s
MAX_ABS_TORQUE = 5000.0  # N m, far beyond any actuator: anything bigger is garbage
MAX_ABS_GAIN = 1e5
MAX_ABS_FORCE = 1e5  # N
MAX_ABS_POSITION = 1e4  # m
MAX_ABS_VELOCITY = 50.0  # m/s
MAX_ABS_RATE = 100.0  # rad/s
MAX_ABS_ACCEL = 2000.0  # m/s^2


def finite(values: Iterable[float], what: str, limit: float) -> None:
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise MessageRejected(f"{what} is not finite")
    if a.size and np.max(np.abs(a)) > limit:
        raise MessageRejected(f"{what} = {a[np.argmax(np.abs(a))]:g} out of range (|x| <= {limit:g})")


def flat(rows) -> list[float]:
    return [x for row in rows for x in row]


def joint_arrays(msg, names: Sequence[str], arrays: Sequence[tuple[str, float]]) -> None:
    n = len(names)
    if msg.num_joints != n:
        raise MessageRejected(f"num_joints = {msg.num_joints}, model has {n}")
    if tuple(msg.joint_name) != tuple(names):
        bad = next((a, b) for a, b in zip(msg.joint_name, names) if a != b)
        raise MessageRejected(f"joint names differ from the model: {bad[0]!r} where {bad[1]!r} expected")
    for field, limit in arrays:
        values = getattr(msg, field)
        if len(values) != n:
            raise MessageRejected(f"{field} has {len(values)} entries, expected {n}")
        finite(values, field, limit)


def unit_quaternion(quat_wxyz, what: str) -> None:
    finite(quat_wxyz, what, 2.0)
    norm = math.sqrt(sum(x * x for x in quat_wxyz))
    if abs(norm - 1.0) > 1e-2:
        raise MessageRejected(f"{what} has norm {norm:.4f}, not a unit quaternion")


def make_robot_state(names: Sequence[str]) -> Validator:
    def validate(msg) -> None:
        joint_arrays(msg, names, [("q", MAX_ABS_JOINT_ANGLE), ("qd", MAX_ABS_JOINT_VELOCITY),
                                  ("tau_measured", MAX_ABS_TORQUE)])
        unit_quaternion(msg.imu_quat_wxyz, "imu_quat_wxyz")
        finite(msg.imu_gyro, "imu_gyro", MAX_ABS_RATE)
        finite(msg.imu_accel, "imu_accel", MAX_ABS_ACCEL)
        finite(msg.wrench_left_in_sole, "wrench_left_in_sole", MAX_ABS_FORCE)
        finite(msg.wrench_right_in_sole, "wrench_right_in_sole", MAX_ABS_FORCE)
    return validate


def make_joint_command(names: Sequence[str]) -> Validator:
    names = tuple(names)

    def validate(msg) -> None:
        if msg.mode not in (msg.MODE_TORQUE, msg.MODE_DAMPING):
            raise MessageRejected(f"mode = {msg.mode} is not MODE_TORQUE or MODE_DAMPING")
        joint_arrays(msg, names, [("tau_ff", MAX_ABS_TORQUE), ("q_des", MAX_ABS_JOINT_ANGLE),
                                  ("qd_des", MAX_ABS_JOINT_VELOCITY), ("kp", MAX_ABS_GAIN),
                                  ("kd", MAX_ABS_GAIN)])
        if min(msg.kp) < 0 or min(msg.kd) < 0:
            raise MessageRejected("negative PD gain")
    return validate


def _floating_base(msg, base_quat_field: str) -> None:
    finite(msg.base_position_in_world, "base_position_in_world", MAX_ABS_POSITION)
    unit_quaternion(getattr(msg, base_quat_field), base_quat_field)
    finite(msg.base_velocity_in_world, "base_velocity_in_world", MAX_ABS_VELOCITY)
    finite(msg.base_angular_velocity_in_base, "base_angular_velocity_in_base", MAX_ABS_RATE)
    finite(flat(msg.foot_position_in_world), "foot_position_in_world", MAX_ABS_POSITION)


def make_state_estimate(names: Sequence[str]) -> Validator:
    def validate(msg) -> None:
        joint_arrays(msg, names, [("q", MAX_ABS_JOINT_ANGLE), ("qd", MAX_ABS_JOINT_VELOCITY)])
        _floating_base(msg, "base_quat_wxyz")
        finite(msg.contact_probability, "contact_probability", 1.0)
        if len(msg.covariance_diagonal) != msg.num_states or len(msg.state_name) != msg.num_states:
            raise MessageRejected("covariance_diagonal/state_name sizes differ from num_states")
        finite(msg.covariance_diagonal, "covariance_diagonal", 1e12)
        if len(msg.innovation) != msg.num_innovations:
            raise MessageRejected("innovation size differs from num_innovations")
    return validate


def make_sim_truth(names: Sequence[str]) -> Validator:
    def validate(msg) -> None:
        joint_arrays(msg, names, [("q", MAX_ABS_JOINT_ANGLE), ("qd", MAX_ABS_JOINT_VELOCITY)])
        _floating_base(msg, "base_quat_wxyz")
        finite(msg.com_position_in_world, "com_position_in_world", MAX_ABS_POSITION)
        finite(msg.com_velocity_in_world, "com_velocity_in_world", MAX_ABS_VELOCITY)
    return validate


def walking_command(msg) -> None:
    finite([msg.vx, msg.vy], "velocity", 5.0)
    finite([msg.yaw_rate], "yaw_rate", 5.0)
    finite([msg.step_width], "step_width", 1.0)
    finite([msg.com_offset_x, msg.com_offset_y, msg.pelvis_height_offset], "posture offsets", 0.5)


def sim_disturbance(msg) -> None:
    if msg.kind not in (msg.KIND_WRENCH, msg.KIND_TERRAIN):
        raise MessageRejected(f"kind = {msg.kind} unknown")
    finite(msg.force_in_world, "force_in_world", 1e4)
    finite(msg.torque_in_world, "torque_in_world", 1e4)
    finite([msg.duration], "duration", 60.0)
    if msg.duration < 0:
        raise MessageRejected("negative duration")
    finite([msg.terrain_height], "terrain_height", 2.0)
