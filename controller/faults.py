"""Faults in the controller's loop: when a burst latches damping (quickster_hil.fault_log counts
and logs them), and injecting them on purpose (resilience tests).

A fault in the core is answered by the node with damping for that tick, a fresh core and, once a
usable state comes, control again; `burst` faults within `burst_window` of wall time latch the
damping instead (a core that fails every tick would otherwise be rebuilt every tick).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quickster_hil.config import check


class InjectedFault(RuntimeError):
    """Raised on purpose by FaultInjector (faults.core_exception_rate > 0)."""


@dataclass(frozen=True)
class FaultConfig:
    burst: int = 10  # faults within burst_window that latch damping (an ARM clears it)
    burst_window: float = 1.0  # s wall
    # Test condition, off by default: the probability per core tick of an exception raised
    # after the core has stepped (its state advanced, its output lost), seeded by `seed`.
    core_exception_rate: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        check(self.burst >= 1, "faults.burst", "must be >= 1")
        check(self.burst_window > 0.0, "faults.burst_window", "must be > 0 s")
        check(0.0 <= self.core_exception_rate <= 1.0, "faults.core_exception_rate", "must be in [0, 1]")


class FaultInjector:
    def __init__(self, config: FaultConfig):
        self.rate = config.core_exception_rate
        self.rng = np.random.default_rng([config.seed, 25])
        self.injected = 0

    def after_core_step(self, tick: int) -> None:
        if self.rate > 0.0 and self.rng.random() < self.rate:
            self.injected += 1
            raise InjectedFault(f"injected fault #{self.injected} at core tick {tick}")
