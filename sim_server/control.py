"""Joint torque from a command, as a robot's joint drives compute it: pure numpy, no MuJoCo.

    torque mode:  τ = τ_ff + k_p (q_des − q) + k_d (q̇_des − q̇)
    damping mode: τ = −k_d,damping q̇
    both:         τ clamped to [τ_min, τ_max] per joint (actuator ctrlrange)   [N m]

The backend evaluates this every physics substep, as a drive's inner PD loop would run
faster than the command rate.
"""

from __future__ import annotations

import numpy as np

import lcmtypes
from quickster_hil.backend import JointCommandArrays


class CommandRejected(ValueError):
    """A command array is not finite or has the wrong size; it is never applied."""


def check_command(command: JointCommandArrays, num_joints: int) -> None:
    """Raise CommandRejected unless every array has num_joints finite entries."""
    names = ("tau_ff", "q_des", "qd_des", "kp", "kd")
    arrays = [np.asarray(getattr(command, name), dtype=float) for name in names]
    for name, values in zip(names, arrays):
        if values.shape != (num_joints,):
            raise CommandRejected(f"{name} has shape {values.shape}, expected ({num_joints},)")
    if not np.isfinite(np.concatenate(arrays)).all():
        bad = next(name for name, values in zip(names, arrays) if not np.isfinite(values).all())
        raise CommandRejected(f"{bad} is not finite")


def damping_gains(torque_limit: np.ndarray, kd_per_torque_limit: float) -> np.ndarray:
    """k_d,damping,i = kd_per_torque_limit · τ_max,i  [N m s/rad]."""
    return kd_per_torque_limit * np.asarray(torque_limit, dtype=float)


def joint_torque(command: JointCommandArrays, q: np.ndarray, qd: np.ndarray,
                 kd_damping: np.ndarray, tau_min: np.ndarray, tau_max: np.ndarray) -> np.ndarray:
    """Joint torque [N m] for positions q [rad] and velocities qd [rad/s], clamped to
    [tau_min, tau_max] (the actuators' ctrlrange)."""
    if command.damping:
        tau = -kd_damping * qd
    else:
        tau = (command.tau_ff + command.kp * (command.q_des - q)
               + command.kd * (command.qd_des - qd))
    return np.clip(tau, tau_min, tau_max)


def from_message(msg: lcmtypes.joint_command_t) -> JointCommandArrays:
    """Arrays of a JOINT_COMMAND already checked by validate.make_joint_command."""
    return JointCommandArrays(
        damping=msg.mode == msg.MODE_DAMPING,
        tau_ff=np.array(msg.tau_ff, dtype=float),
        q_des=np.array(msg.q_des, dtype=float),
        qd_des=np.array(msg.qd_des, dtype=float),
        kp=np.array(msg.kp, dtype=float),
        kd=np.array(msg.kd, dtype=float),
    )
