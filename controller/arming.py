"""When may the controller arm? Pure bookkeeping for the node: what is on the bus, and the
bus-check checks (quickster_hil.bus_check) over the recent ROBOT_STATEs.

- A sim is recognised by a (valid) SIM_TRUTH. On a sim bus the controller arms itself once a
  ROBOT_STATE has passed the per-message checks; the rate and at-rest accelerometer checks are
  skipped there (in lockstep the rate is the stack's own pace, and at tick 0 the unsupported
  robot is not at rest).
- Otherwise, `discovery_time` after the first ROBOT_STATE, it is a robot bus: arming needs the
  full checks over the last `arm_window` of wall time, including the rate and the ROBOT_STATEs
  the bus rejected (counted and dropped, so they never reach these checks themselves).
"""

from __future__ import annotations

import enum
from collections import deque

from controller.safety import SafetyConfig
from quickster_hil.bus_check import Check, Limits, check_robot_states, failed


class BusKind(enum.Enum):
    UNKNOWN = "unknown"  # still listening for SIM_TRUTH
    SIM = "sim"
    ROBOT = "robot"


class Arming:
    def __init__(self, config: SafetyConfig, joint_names: tuple[str, ...]):
        self.config, self.joint_names = config, tuple(joint_names)
        self.limits = Limits(rate_hz=config.expected_rate_hz, rate_tolerance=config.rate_tolerance)
        self.samples: deque = deque()  # (wall s, robot_state_t), the last arm_window
        self.error_counts: deque = deque()  # (wall s, total ROBOT_STATE rejected so far)
        self.first_wall: float | None = None
        self.sim_seen = False

    def add(self, msg, wall: float) -> None:
        """A ROBOT_STATE that passed the bus validator."""
        if self.first_wall is None:
            self.first_wall = wall
        self.samples.append((wall, msg))
        self._trim(wall)

    def note_rejections(self, wall: float, total: int) -> None:
        """The bus's running count of rejected ROBOT_STATEs (call every cycle)."""
        if not self.error_counts or self.error_counts[-1][1] != total:
            self.error_counts.append((wall, total))
        self._trim(wall)

    def kind(self, wall: float) -> BusKind:
        if self.sim_seen:
            return BusKind.SIM
        if self.first_wall is not None and wall - self.first_wall >= self.config.discovery_time:
            return BusKind.ROBOT
        return BusKind.UNKNOWN

    def window_full(self, wall: float) -> bool:
        return self.first_wall is not None and wall - self.first_wall >= self.config.arm_window

    def checks(self, wall: float, last_error: str) -> list[Check]:
        """The checks arming needs on this bus (see the module docstring)."""
        self._trim(wall)
        msgs = [m for _, m in self.samples]
        if self.sim_seen:
            return check_robot_states(msgs[-1:], self.joint_names, self.limits, None, at_rest=False)
        checks = check_robot_states(msgs, self.joint_names, self.limits, [t for t, _ in self.samples])
        return checks + [self._rejected(last_error)]

    def refusal(self, checks: list[Check]) -> str:
        """'' if every check passed, else why not, naming each failed check."""
        bad = failed(checks)
        return "; ".join(f"{c.name}: {c.detail}" for c in checks if c.name in bad)

    def _rejected(self, last_error: str) -> Check:
        counts = [n for _, n in self.error_counts]
        rejected = counts[-1] - counts[0] if len(counts) > 1 else 0
        if rejected == 0:
            return Check("rejected", True, "none rejected by the validator")
        return Check("rejected", False, f"{rejected} ROBOT_STATE rejected in the last "
                                        f"{self.config.arm_window:g} s ({last_error})")

    def _trim(self, wall: float) -> None:
        start = wall - self.config.arm_window
        while self.samples and self.samples[0][0] < start:
            self.samples.popleft()
        while len(self.error_counts) > 1 and self.error_counts[1][0] < start:
            self.error_counts.popleft()
