"""SIM_DISTURBANCE schedule in sim time (pure): pushes and terrain height changes.

Everything is keyed by sim utime [µs], never by arrival wall time, so a lockstep run that
asks for a push at t = 1.5 s gets it at exactly that tick every time. A request whose start
is 0 or already past starts at the next tick.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import lcmtypes


@dataclass(frozen=True)
class Wrench:
    """Force and torque applied at the origin of `body`, both in world."""

    body: str
    force_in_world: np.ndarray  # N
    torque_in_world: np.ndarray  # N m
    start_utime: int  # µs, first tick it is applied at
    end_utime: int  # µs, first tick it is no longer applied at

    def active_at(self, utime: int) -> bool:
        return self.start_utime <= utime < self.end_utime


@dataclass(frozen=True)
class TerrainChange:
    height: float  # m, floor surface height from start_utime on
    start_utime: int  # µs


@dataclass
class DisturbanceSchedule:
    base_body: str
    wrenches: list[Wrench] = field(default_factory=list)
    terrain: list[TerrainChange] = field(default_factory=list)

    def add(self, msg: lcmtypes.sim_disturbance_t, next_utime: int) -> None:
        """Schedule a validated message; `next_utime` is the sim time of the next tick [µs]."""
        start = max(int(msg.utime), next_utime)
        if msg.kind == msg.KIND_WRENCH:
            end = start + int(round(msg.duration * 1e6))
            self.wrenches.append(Wrench(msg.body or self.base_body,
                                        np.array(msg.force_in_world, dtype=float),
                                        np.array(msg.torque_in_world, dtype=float), start, end))
        else:
            self.terrain.append(TerrainChange(float(msg.terrain_height), start))
            self.terrain.sort(key=lambda change: change.start_utime)

    def wrenches_at(self, utime: int) -> list[Wrench]:
        """Wrenches applied during the step that starts at `utime`; drops finished ones."""
        self.wrenches = [w for w in self.wrenches if w.end_utime > utime]
        return [w for w in self.wrenches if w.active_at(utime)]

    def terrain_height_at(self, utime: int) -> float:
        """Floor height [m] at `utime`: the latest change that has started (0 before any)."""
        height = 0.0
        for change in self.terrain:
            if change.start_utime <= utime:
                height = change.height
        return height
