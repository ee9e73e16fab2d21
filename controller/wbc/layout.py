"""Where each decision variable lives in x = [q̈ (nv), f (3 per corner)].

Forces are the ground reaction forces on the sole corners in world axes, ordered
left corners then right corners, each [fx, fy, fz] in N.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from quickster_hil.robot import SIDES


@dataclass(frozen=True)
class Layout:
    nv: int
    corners_per_foot: int = 4

    @cached_property
    def num_corners(self) -> int:
        return len(SIDES) * self.corners_per_foot

    @cached_property
    def n(self) -> int:
        return self.nv + 3 * self.num_corners

    @cached_property
    def qdd(self) -> slice:
        return slice(0, self.nv)

    @cached_property
    def forces(self) -> slice:
        return slice(self.nv, self.n)

    def foot_forces(self, side: str) -> slice:
        """Slice of x holding the 3 x corners_per_foot forces of one foot."""
        start = self.nv + 3 * self.corners_per_foot * SIDES.index(side)
        return slice(start, start + 3 * self.corners_per_foot)

