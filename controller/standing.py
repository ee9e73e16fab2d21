"""Standing balance references: CoM over the feet, pelvis height, upright trunk.

The CoM task's PD on position and velocity gives the ankle strategy (the QP moves the CoP
inside the support polygon); a low-weight centroidal angular-momentum damping term lets the
trunk rotate a little under a push (hip strategy) and then brings it back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.references import ComReference, FrameReference, WbcReferences
from quickster_hil.config import check
from quickster_hil.robot import SIDES
from quickster_hil.rotations import rotation_z, yaw_of


@dataclass(frozen=True)
class StandingConfig:
    pelvis_height: float = 0.0  # m; 0 means the robot config's standing_base_height
    max_com_offset: float = 0.08  # m, commanded CoM shifts are clamped to this
    max_height_offset: float = 0.12  # m, commanded pelvis height change limit
    com_offset_rate: float = 0.2  # m/s, commanded offsets are rate-limited to this
    com_offset_x: float = 0.0  # m, nominal CoM offset forward of the sole midpoint

    def __post_init__(self) -> None:
        check(self.max_com_offset >= 0, "standing.max_com_offset", "must be >= 0")
        check(self.com_offset_rate > 0, "standing.com_offset_rate", "must be > 0")


def heading_of_feet(feet: dict[str, FrameReference]) -> float:
    """Mean yaw of the two feet [rad]."""
    yaws = [yaw_of(feet[s].R) for s in SIDES]
    return float(np.arctan2(np.mean(np.sin(yaws)), np.mean(np.cos(yaws))))


def standing_references(terms: RigidBodyTerms, feet: dict[str, FrameReference],
                        com_offset_in_heading: np.ndarray, pelvis_height: float,
                        q_posture: np.ndarray) -> WbcReferences:
    """References that keep the CoM over the feet midpoint plus an offset (heading frame)."""
    yaw = heading_of_feet(feet)
    R_heading = rotation_z(yaw)
    midpoint = 0.5 * (feet["left"].p + feet["right"].p)
    com_target = midpoint + R_heading @ np.array([com_offset_in_heading[0], com_offset_in_heading[1], 0.0])
    com_target[2] = terms.com[2]
    pelvis = FrameReference(np.array([0.0, 0.0, pelvis_height]), R_heading)
    return WbcReferences(
        load_fraction={s: 1.0 for s in SIDES},
        stance_hold=dict(feet),
        swing={s: None for s in SIDES},
        pelvis=pelvis,
        chest_R=R_heading,
        com=ComReference(com_target),
        pelvis_height=pelvis_height,
        leg_length_accel={},
        cop={},
        q_posture=q_posture,
    )
