"""The controller's view of the robot, from STATE_ESTIMATE (default) or SIM_TRUTH ("truth").

Both messages carry the same floating-base layout; this turns either into Pinocchio q, v plus
the contact flags, so nothing downstream knows which source it came from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quickster_hil.model import configuration, velocity
from quickster_hil.robot import SIDES


@dataclass
class RobotState:
    utime: int  # us
    q: np.ndarray  # Pinocchio configuration
    v: np.ndarray  # Pinocchio velocity (base linear velocity in the base frame)
    foot_contact: dict[str, bool]
    valid: bool = True
    source: str = "estimate"

    @property
    def t(self) -> float:
        return self.utime * 1e-6


def from_message(msg, source: str) -> RobotState:
    """RobotState from a state_estimate_t or a sim_truth_t (same field names)."""
    q = configuration(msg.base_position_in_world, msg.base_quat_wxyz, msg.q)
    v = velocity(msg.base_quat_wxyz, msg.base_velocity_in_world, msg.base_angular_velocity_in_base, msg.qd)
    valid = bool(getattr(msg, "valid", True))
    contact = {s: bool(msg.foot_contact[i]) for i, s in enumerate(SIDES)}
    return RobotState(int(msg.utime), q, v, contact, valid, source)


def from_arrays(utime: int, p_base_in_world, quat_wxyz, v_base_in_world, omega_base_in_base,
                q_joints, qd_joints, foot_contact: dict[str, bool]) -> RobotState:
    """RobotState from plain arrays (tests, benchmarks, the in-process dev loop)."""
    q = configuration(p_base_in_world, quat_wxyz, q_joints)
    v = velocity(quat_wxyz, v_base_in_world, omega_base_in_base, qd_joints)
    return RobotState(int(utime), q, v, dict(foot_contact))


def is_finite(state: RobotState) -> bool:
    return bool(np.isfinite(state.q).all() and np.isfinite(state.v).all())
