"""Where each decision variable lives in x = [q̈ (nv), f (3 per corner of each loaded foot)].

Forces are the ground reaction forces on the sole corners in world axes, [fx, fy, fz] in N,
for the feet in `contacts` only (in SIDES order): a swinging foot has no force variables at all,
so single support solves a smaller QP than double support (the swing foot's forces would only
be pinned to zero by their bounds and friction rows, which costs solver time).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from quickster_hil.robot import SIDES


@dataclass(frozen=True)
class Layout:
    nv: int
    corners_per_foot: int = 4
    contacts: tuple[str, ...] = SIDES  # the feet with force variables, in SIDES order

    def __post_init__(self) -> None:
        if not self.contacts or tuple(s for s in SIDES if s in self.contacts) != self.contacts:
            raise ValueError(f"contacts {self.contacts!r}: one or more of {SIDES}, in that order")

    @cached_property
    def num_corners(self) -> int:
        return len(self.contacts) * self.corners_per_foot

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
        """Slice of x holding the 3 x corners_per_foot forces of one loaded foot."""
        start = self.nv + 3 * self.corners_per_foot * self.contacts.index(side)
        return slice(start, start + 3 * self.corners_per_foot)
