"""Fault injection of the sim's robot link (sim-only test conditions, [faults] in SimConfig).

Pure: a seeded Generator and times passed in. `drop_state()` says whether this tick's ROBOT_STATE
is lost; `CommandDelay` holds each received JOINT_COMMAND for a random extra latency (uniform in
[0, command_latency_max] of wall time) before the robot may apply it. Each draw comes from the
faults' own Generator, so turning faults on leaves the sensor noise sequence unchanged.
"""

from __future__ import annotations

import heapq
import itertools
from typing import Any

import numpy as np

from sim_server.config import FaultConfig


class FaultInjector:
    def __init__(self, cfg: FaultConfig, rng: np.random.Generator):
        self.cfg, self.rng = cfg, rng
        self.dropped_states = 0
        self.delayed_commands = 0

    @property
    def active(self) -> bool:
        return self.cfg.state_drop_fraction > 0.0 or self.cfg.command_latency_max > 0.0

    def drop_state(self) -> bool:
        if self.cfg.state_drop_fraction <= 0.0:
            return False
        dropped = bool(self.rng.random() < self.cfg.state_drop_fraction)
        self.dropped_states += dropped
        return dropped

    def command_latency(self) -> float:
        """s of extra latency for the next command (0 when off)."""
        if self.cfg.command_latency_max <= 0.0:
            return 0.0
        self.delayed_commands += 1
        return float(self.rng.uniform(0.0, self.cfg.command_latency_max))


class CommandDelay:
    """Items released in order of their due time [s]; FIFO among equal times."""

    def __init__(self):
        self._heap: list[tuple[float, int, Any]] = []
        self._order = itertools.count()

    def push(self, due: float, item: Any) -> None:
        heapq.heappush(self._heap, (due, next(self._order), item))

    def pop_due(self, now: float) -> list[Any]:
        out = []
        while self._heap and self._heap[0][0] <= now:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def next_due(self) -> float:
        """Due time [s] of the next item (call only when not empty)."""
        return self._heap[0][0]

    def __len__(self) -> int:
        return len(self._heap)
