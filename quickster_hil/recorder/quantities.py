"""Derived quantities shared by the recorder and the log analysis (pure functions, SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass

FALL_HEIGHT_FRACTION = 0.55  # fall: base below this fraction of the standing base height
RECOVER_HEIGHT_FRACTION = 0.75  # re-armed once the base is back above this fraction
SUPPORT_NAMES = {-1: "none", 0: "double", 1: "left", 2: "right"}


def heading_velocity(quat_wxyz, v_base_in_world, omega_base_in_base) -> tuple[float, float, float]:
    """(vx, vy, yaw_rate) of the base: linear velocity in the heading frame, yaw rate about world z.

    Heading = yaw of the base x axis (rotations.yaw_of); yaw_rate = (R_world_base ω_base)_z.
    Written out in scalars from the quaternion: this runs for every state message. An unset
    (zero) quaternion gives NaNs: a gap in the plots, not an error.
    """
    w, x, y, z = quat_wxyz
    norm_sq = w * w + x * x + y * y + z * z
    if not norm_sq > 1e-12:
        return (math.nan, math.nan, math.nan)
    w, x, y, z = (c / math.sqrt(norm_sq) for c in (w, x, y, z))
    yaw = math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))  # atan2(R10, R00)
    c, s = math.cos(yaw), math.sin(yaw)
    vx_w, vy_w = v_base_in_world[0], v_base_in_world[1]
    wx, wy, wz = omega_base_in_base
    yaw_rate = 2 * (x * z - w * y) * wx + 2 * (y * z + w * x) * wy + (1 - 2 * (x * x + y * y)) * wz
    return (c * vx_w + s * vy_w, -s * vx_w + c * vy_w, yaw_rate)


def support_name(support_side: int) -> str:
    return SUPPORT_NAMES.get(int(support_side), f"unknown({support_side})")


def landed_side(previous_support: int, support: int) -> str | None:
    """Which foot just touched down when CONTROLLER_STATUS.support_side changes, if any.

    Single support on one side ends by the other (swing) foot landing: into double support,
    or straight into single support on the landed foot.
    """
    if previous_support == 1 and support in (0, 2):
        return "right"
    if previous_support == 2 and support in (0, 1):
        return "left"
    return None


@dataclass
class FallDetector:
    """Detects falls from SIM_TRUTH base height relative to the floor under the robot."""

    standing_base_height: float  # m
    fallen: bool = False

    def update(self, base_height_above_floor: float) -> bool:
        """True exactly once per fall (when the base drops below the fall height)."""
        if self.fallen:
            if base_height_above_floor > RECOVER_HEIGHT_FRACTION * self.standing_base_height:
                self.fallen = False
            return False
        if base_height_above_floor < FALL_HEIGHT_FRACTION * self.standing_base_height:
            self.fallen = True
            return True
        return False

    @property
    def threshold(self) -> float:
        return FALL_HEIGHT_FRACTION * self.standing_base_height


def push_direction_deg(force_in_world) -> float:
    """Direction of a horizontal push in world, degrees counter-clockwise from +x."""
    return math.degrees(math.atan2(force_in_world[1], force_in_world[0]))
