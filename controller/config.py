"""Controller process configuration: the Quickster core's config plus the node's own."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from controller.core import QuicksterConfig
from controller.faults import FaultConfig
from controller.safety import SafetyConfig
from quickster_hil import config
from quickster_hil.config import check
from quickster_hil.streams import StreamConfig


@dataclass(frozen=True)
class NodeConfig:
    shutdown_damping_cycles: int = 50  # damping commands sent on SIGINT/SIGTERM before exiting
    shutdown_damping_period: float = 0.002  # s between them when no state arrives to answer
    heartbeat_hz: float = 10.0
    stream: StreamConfig = field(default_factory=StreamConfig)  # per state channel (quickster_hil.streams)

    def __post_init__(self) -> None:
        check(self.shutdown_damping_cycles >= 1, "node.shutdown_damping_cycles", "must be >= 1")
        check(self.heartbeat_hz > 0, "node.heartbeat_hz", "must be > 0")


@dataclass(frozen=True)
class ControllerConfig(QuicksterConfig):
    node: NodeConfig = field(default_factory=NodeConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)


def load_config(path: str | Path | None, overrides: dict | None = None) -> ControllerConfig:
    return config.load(ControllerConfig, path, overrides)
