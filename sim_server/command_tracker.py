"""Which joint command the robot obeys at a tick: a small pure state machine.

    WAITING --first command--> TORQUE <--fresh command / stale or damping request--> DAMPING

A command is *stale* when the state it answers is more than `timeout` older than the current
sim time. Stale, or a command in MODE_DAMPING, means damping (τ = −k_d q̇); a fresh torque
command brings torque mode back. Times are sim utime [µs], never wall clock, so that lockstep
runs are deterministic.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from quickster_hil.backend import JointCommandArrays


class Mode(enum.Enum):
    WAITING = "waiting"  # no command has ever arrived
    TORQUE = "ok"
    DAMPING = "damping"


@dataclass(frozen=True)
class Decision:
    command: JointCommandArrays
    mode: Mode
    reason: str  # why damping ("" otherwise)
    stale: bool = False  # damping because commands stopped (not because one asked for it)


@dataclass
class CommandTracker:
    timeout_utime: int  # µs of sim time
    num_joints: int
    latest: JointCommandArrays | None = None
    latest_state_utime: int = -1  # µs, utime of the state `latest` answers
    ignored_future: int = 0  # commands answering a state not yet published (another run?)

    def offer(self, command: JointCommandArrays, state_utime: int, now_utime: int) -> None:
        """Keep the newest command that answers a state already published."""
        if state_utime > now_utime:
            self.ignored_future += 1
        elif state_utime >= self.latest_state_utime:
            self.latest, self.latest_state_utime = command, state_utime

    def answers(self, now_utime: int) -> bool:
        """True once the state published at now_utime has been answered."""
        return self.latest_state_utime == now_utime

    def conflict(self, reason: str) -> Decision:
        """Damping, whatever the commands say (e.g. two controllers answer)."""
        return Decision(JointCommandArrays.damping_only(self.num_joints), Mode.DAMPING, reason)

    def decide(self, now_utime: int) -> Decision:
        if self.latest is None:
            return Decision(JointCommandArrays.damping_only(self.num_joints), Mode.WAITING, "")
        if now_utime - self.latest_state_utime > self.timeout_utime:
            return Decision(JointCommandArrays.damping_only(self.num_joints), Mode.DAMPING,
                            f"no JOINT_COMMAND for more than {self.timeout_utime / 1000:g} ms "
                            f"of sim time", stale=True)
        if self.latest.damping:
            return Decision(self.latest, Mode.DAMPING, "JOINT_COMMAND requests damping")
        return Decision(self.latest, Mode.TORQUE, "")
