"""The one small interface shared by the MuJoCo sim and a real robot driver.

The robot-side node (sim_server/node.py) talks LCM and drives a Backend; it cannot tell which
one it has. A hardware driver is a new Backend, not a new node.

    read_sensors()   -> RobotState at the current time (what ROBOT_STATE carries)
    write_command(c) -> apply c until the next write (torque or damping, clamped to limits)
    advance()        -> sim: integrate one control period; hardware: wait for the next sample
    reset()          -> back to the initial state (sim) / re-initialise the driver (hardware)
    close()
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class JointCommandArrays:
    """A validated joint command as arrays in the model's joint order.

    tau = tau_ff + kp (q_des - q) + kd (qd_des - qd) in torque mode; in damping mode the
    backend applies tau = -kd_damping qd with its own safe gains and ignores the rest.
    """

    damping: bool
    tau_ff: np.ndarray  # N m
    q_des: np.ndarray  # rad
    qd_des: np.ndarray  # rad/s
    kp: np.ndarray  # N m / rad
    kd: np.ndarray  # N m s / rad

    @classmethod
    def damping_only(cls, num_joints: int) -> "JointCommandArrays":
        z = np.zeros(num_joints)
        return cls(True, z, z.copy(), z.copy(), z.copy(), z.copy())


class Backend(Protocol):
    joint_names: tuple[str, ...]
    control_period: float  # s

    def read_sensors(self):  # -> lcmtypes.robot_state_t
        ...

    def write_command(self, command: JointCommandArrays) -> None:
        ...

    def advance(self) -> None:
        ...

    def reset(self) -> None:
        ...

    def close(self) -> None:
        ...
