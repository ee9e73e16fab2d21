"""Validators for every incoming message: sizes, joint names vs the model, finiteness, ranges.

Each `make_*` returns a function that raises `MessageRejected` with a short reason; pass it
to `Bus.subscribe(..., validate=...)` so bad messages are counted and dropped, never applied.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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
MAX_UTIME = 10 * 365 * 86400 * 10**6  # us: ten years of robot clock; beyond is garbage
# Plausibility against the robot's own limits. MuJoCo's joint limits are soft and an impact can
# spike a joint's velocity, so the gates only catch what no real sample can be.
POSITION_MARGIN = 0.2  # rad beyond a joint's range
VELOCITY_FACTOR = 3.0  # times a joint's velocity limit
JUMP_MARGIN = 0.05  # rad on top of VELOCITY_FACTOR · v_max · Δt between two states


@dataclass(frozen=True)
class JointLimits:
    """Per actuated joint, in the message's joint order: range [rad] and velocity limit [rad/s]."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray

    def __post_init__(self) -> None:  # the bounds the checks compare with, once
        object.__setattr__(self, "_lo", self.lower - POSITION_MARGIN)
        object.__setattr__(self, "_hi", self.upper + POSITION_MARGIN)
        object.__setattr__(self, "_v", VELOCITY_FACTOR * self.velocity)

    @classmethod
    def of(cls, robot) -> "JointLimits":
        """From a quickster_hil.model.RobotModel (Pinocchio's ranges, the robot config's velocities)."""
        cfg = robot.files.config
        return cls(np.array(robot.model.lowerPositionLimit[7:], dtype=float),
                   np.array(robot.model.upperPositionLimit[7:], dtype=float),
                   np.array([cfg.velocity_limits[n] for n in robot.joint_names], dtype=float))

    def check(self, q, qd, what: str) -> None:
        """q within the range (± POSITION_MARGIN), |qd| within VELOCITY_FACTOR × the limit."""
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        outside = (q < self._lo) | (q > self._hi)
        if outside.any():
            i = int(np.argmax(outside))
            raise MessageRejected(f"{what} q[{i}] = {q[i]:.3f} rad beyond its range "
                                  f"[{self.lower[i]:.3f}, {self.upper[i]:.3f}]")
        fast = np.abs(qd) > self._v
        if fast.any():
            i = int(np.argmax(fast))
            raise MessageRejected(f"{what} qd[{i}] = {qd[i]:.1f} rad/s beyond {VELOCITY_FACTOR:g} x its "
                                  f"limit {self.velocity[i]:g}")

    def jump(self, previous, msg) -> str:
        """Why `msg` cannot follow `previous` (two states of one stream), '' if it can: a joint
        moved farther than VELOCITY_FACTOR · v_max · Δt + JUMP_MARGIN."""
        dt = max(0, msg.utime - previous.utime) * 1e-6
        step = np.abs(np.subtract(msg.q, previous.q))
        too_far = step > self._v * dt + JUMP_MARGIN
        if not too_far.any():
            return ""
        i = int(np.argmax(too_far))
        return f"q[{i}] jumped {step[i]:.3f} rad in {dt * 1e3:.1f} ms"


def utime(msg) -> None:
    if not 0 <= msg.utime <= MAX_UTIME:
        raise MessageRejected(f"utime = {msg.utime} outside [0, {MAX_UTIME}] us")


def finite(values: Iterable[float], what: str, limit: float) -> None:
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise MessageRejected(f"{what} is not finite")
    if a.size and np.max(np.abs(a)) > limit:
        raise MessageRejected(f"{what} = {a[np.argmax(np.abs(a))]:g} out of range (|x| <= {limit:g})")


def flat(rows) -> list[float]:
    return [x for row in rows for x in row]


class NumericFields:
    """Finiteness and |x| <= limit for several numeric fields, with the builtins sum, min and max.

    Fields named in `nested` are 2-D arrays (flattened). A finite sum means that no value is NaN
    or ±inf, so min and max then bound them all. A field that fails this quick test (or whose sum
    overflows) goes to `finite`, which decides exactly and raises a MessageRejected naming it; the
    fields are checked in order, so the reason names the first bad one.
    """

    def __init__(self, fields: Sequence[tuple[str, float]], nested: Sequence[str] = ()):
        self.fields, self.nested = tuple(fields), frozenset(nested)

    def check(self, msg) -> None:
        for name, limit in self.fields:
            values = getattr(msg, name)
            if name in self.nested:
                values = flat(values)
            if len(values) and not (math.isfinite(sum(values)) and -limit <= min(values) and max(values) <= limit):
                finite(values, name, limit)


def joint_arrays(msg, names: tuple[str, ...], fields: Sequence[str]) -> None:
    """Joint count, joint names (in model order) and per-joint array sizes."""
    n = len(names)
    if msg.num_joints != n:
        raise MessageRejected(f"num_joints = {msg.num_joints}, model has {n}")
    if tuple(msg.joint_name) != names:
        bad = next((a, b) for a, b in zip(msg.joint_name, names) if a != b)
        raise MessageRejected(f"joint names differ from the model: {bad[0]!r} where {bad[1]!r} expected")
    for field in fields:
        if len(getattr(msg, field)) != n:
            raise MessageRejected(f"{field} has {len(getattr(msg, field))} entries, expected {n}")


def unit_quaternion(quat_wxyz, what: str) -> None:
    norm = math.sqrt(sum([x * x for x in quat_wxyz])) if len(quat_wxyz) == 4 else math.nan
    if abs(norm - 1.0) <= 1e-2:  # false for a NaN or infinite norm
        return
    if len(quat_wxyz) != 4 or not all(math.isfinite(x) for x in quat_wxyz):
        raise MessageRejected(f"{what} is not 4 finite numbers")
    raise MessageRejected(f"{what} has norm {norm:.4f}, not a unit quaternion")


def make_robot_state(names: Sequence[str], limits: JointLimits | None = None) -> Validator:
    names = tuple(names)
    numbers = NumericFields([("q", MAX_ABS_JOINT_ANGLE), ("qd", MAX_ABS_JOINT_VELOCITY),
                             ("tau_measured", MAX_ABS_TORQUE), ("imu_gyro", MAX_ABS_RATE),
                             ("imu_accel", MAX_ABS_ACCEL), ("wrench_left_in_sole", MAX_ABS_FORCE),
                             ("wrench_right_in_sole", MAX_ABS_FORCE)])

    def validate(msg) -> None:
        utime(msg)
        joint_arrays(msg, names, ("q", "qd", "tau_measured"))
        numbers.check(msg)
        unit_quaternion(msg.imu_quat_wxyz, "imu_quat_wxyz")
        if limits is not None:
            limits.check(msg.q, msg.qd, "joint")
    return validate


def make_joint_command(names: Sequence[str]) -> Validator:
    names = tuple(names)
    numbers = NumericFields([("tau_ff", MAX_ABS_TORQUE), ("q_des", MAX_ABS_JOINT_ANGLE),
                             ("qd_des", MAX_ABS_JOINT_VELOCITY), ("kp", MAX_ABS_GAIN), ("kd", MAX_ABS_GAIN)])

    def validate(msg) -> None:
        if msg.mode not in (msg.MODE_TORQUE, msg.MODE_DAMPING):
            raise MessageRejected(f"mode = {msg.mode} is not MODE_TORQUE or MODE_DAMPING")
        joint_arrays(msg, names, ("tau_ff", "q_des", "qd_des", "kp", "kd"))
        numbers.check(msg)
        if min(msg.kp) < 0 or min(msg.kd) < 0:
            raise MessageRejected("negative PD gain")
    return validate


FLOATING_BASE = [("q", MAX_ABS_JOINT_ANGLE), ("qd", MAX_ABS_JOINT_VELOCITY),
                 ("base_position_in_world", MAX_ABS_POSITION), ("base_velocity_in_world", MAX_ABS_VELOCITY),
                 ("base_angular_velocity_in_base", MAX_ABS_RATE), ("foot_position_in_world", MAX_ABS_POSITION)]


def make_state_estimate(names: Sequence[str], limits: JointLimits | None = None) -> Validator:
    names = tuple(names)
    numbers = NumericFields(FLOATING_BASE + [("contact_probability", 1.0), ("covariance_diagonal", 1e12)],
                            nested=("foot_position_in_world",))

    def validate(msg) -> None:
        utime(msg)
        joint_arrays(msg, names, ("q", "qd"))
        if len(msg.covariance_diagonal) != msg.num_states or len(msg.state_name) != msg.num_states:
            raise MessageRejected("covariance_diagonal/state_name sizes differ from num_states")
        if len(msg.innovation) != msg.num_innovations:
            raise MessageRejected("innovation size differs from num_innovations")
        numbers.check(msg)
        unit_quaternion(msg.base_quat_wxyz, "base_quat_wxyz")
        if limits is not None:
            limits.check(msg.q, msg.qd, "joint")
    return validate


def make_sim_truth(names: Sequence[str], limits: JointLimits | None = None) -> Validator:
    names = tuple(names)
    numbers = NumericFields(FLOATING_BASE + [("com_position_in_world", MAX_ABS_POSITION),
                                             ("com_velocity_in_world", MAX_ABS_VELOCITY)],
                            nested=("foot_position_in_world",))

    def validate(msg) -> None:
        utime(msg)
        joint_arrays(msg, names, ("q", "qd"))
        numbers.check(msg)
        unit_quaternion(msg.base_quat_wxyz, "base_quat_wxyz")
        if limits is not None:
            limits.check(msg.q, msg.qd, "joint")
    return validate


def heartbeat(msg) -> None:
    if not msg.process or msg.pid <= 0 or msg.num_channels < 0 or msg.num_rejections < 0:
        raise MessageRejected("heartbeat without a process name, pid or channel count")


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
