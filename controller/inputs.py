"""What the controller node hears: its subscriptions, each state channel behind a stream gate
(quickster_hil.streams), and the bookkeeping the handlers do (they only record).

- the state (STATE_ESTIMATE, or SIM_TRUTH with --state-source truth): only newer states of one
  stream reach `on_state`; a repeated one re-sends the command that answered it;
- ROBOT_STATE: the robot's clock for staleness and arming, answered in the safe modes; states of
  a restarted clock that is not yet confirmed are answered with damping (so a restarted lockstep
  sim can advance to where its new stream is confirmed);
- SIM_TRUTH (estimate mode): only whether a sim is on the bus, and whether it runs in lockstep;
- WALKING_COMMAND: queued by utime, newest wins; an older one than the command in force is stale.
Two live publishers on any state channel are a conflict (`conflicts()`), which the node damps on.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import lcmtypes
from controller import messages
from controller.core import WalkingRequest
from quickster_hil import channels, validate
from quickster_hil.bus import Bus
from quickster_hil.integrity import Reason, describe_publisher
from quickster_hil.streams import Conflict, StreamConfig, StreamGate

SOURCES = {"estimate": channels.STATE_ESTIMATE, "truth": channels.SIM_TRUTH}


class WalkingCommandQueue:
    """WALKING_COMMANDs ordered by utime; `current(t)` is the latest one due at time t."""

    def __init__(self):
        self.utimes: list[int] = []
        self.requests: list[WalkingRequest] = []
        self.active = WalkingRequest()
        self.active_utime = -1

    def push(self, utime: int, request: WalkingRequest) -> bool:
        """Queue a command; False (dropped) if it is older than the one in force."""
        if utime < self.active_utime:
            return False
        i = bisect.bisect_right(self.utimes, utime)
        self.utimes.insert(i, utime)
        self.requests.insert(i, request)
        return True

    def current(self, utime: int) -> WalkingRequest:
        while self.utimes and self.utimes[0] <= utime:
            self.active_utime = self.utimes.pop(0)
            self.active = self.requests.pop(0)
        return self.active


@dataclass
class Heard:
    """What the handlers recorded since the node last looked."""

    pending: object = None  # newest state not acted on yet
    robot_state: object = None  # latest ROBOT_STATE of the robot's stream
    robot_state_new: bool = False  # a ROBOT_STATE arrived since the last answer
    unconfirmed: list = field(default_factory=list)  # ROBOT_STATEs of a restarted clock, to damp
    repeats: list = field(default_factory=list)  # repeated (valid) states, to re-answer or act on
    arm_requests: list = field(default_factory=list)
    sim_seen: bool = False
    lockstep: bool = False  # the sim steps only once answered (SIM_TRUTH.lockstep)


class ControllerInputs:
    def __init__(self, bus: Bus, joint_names, limits: validate.JointLimits, state_source: str,
                 stream: StreamConfig = StreamConfig()):
        self.bus, self.state_source, self.channel = bus, state_source, SOURCES[state_source]
        self.heard = Heard()
        self.commands = WalkingCommandQueue()
        self.gates = {ch: StreamGate(stream) for ch in {self.channel, channels.ROBOT_STATE, channels.SIM_TRUTH}}
        self.names: dict[int, str] = {}  # publisher id -> process, from heartbeats
        self._subscribe(tuple(joint_names), limits)

    def _subscribe(self, names, limits) -> None:
        bus, gates = self.bus, self.gates
        if self.state_source == "estimate":
            bus.subscribe(channels.STATE_ESTIMATE, self._on_state, validate.make_state_estimate(names, limits),
                          gate=gates[channels.STATE_ESTIMATE], on_repeat=self._on_repeat, plausible=limits.jump)
            # only whether a sim is there (and who): its values are never used, so checked lightly
            bus.subscribe(channels.SIM_TRUTH, self._on_sim_truth, validate.make_sim_truth(names),
                          gate=gates[channels.SIM_TRUTH])
        else:
            bus.subscribe(channels.SIM_TRUTH, self._on_truth_state, validate.make_sim_truth(names, limits),
                          gate=gates[channels.SIM_TRUTH], on_repeat=self._on_repeat, plausible=limits.jump)
        bus.subscribe(channels.ROBOT_STATE, self._on_robot_state, validate.make_robot_state(names, limits),
                      gate=gates[channels.ROBOT_STATE], on_rejected=self._on_robot_state_rejected,
                      plausible=limits.jump)
        bus.subscribe(channels.WALKING_COMMAND, self._on_walking_command, validate.walking_command)
        bus.subscribe(messages.CONTROLLER_ARM, self.heard.arm_requests.append, messages.validate_arm_request,
                      msg_type=lcmtypes.controller_arm_t)
        bus.subscribe(channels.HEARTBEAT, self._on_heartbeat, validate.heartbeat)

    # --- handlers: record only --------------------------------------------------------------

    def _on_state(self, msg) -> None:
        pending = self.heard.pending
        if pending is None or msg.utime > pending.utime:
            self.heard.pending = msg

    def _on_repeat(self, msg) -> None:
        if getattr(msg, "valid", True):
            self.heard.repeats.append(msg)

    def _on_sim_truth(self, msg) -> None:
        self.heard.sim_seen, self.heard.lockstep = True, bool(msg.lockstep)

    def _on_truth_state(self, msg) -> None:
        self._on_sim_truth(msg)
        self._on_state(msg)

    def _on_robot_state(self, msg) -> None:
        self.heard.robot_state, self.heard.robot_state_new = msg, True

    def _on_robot_state_rejected(self, reason: str, msg) -> None:
        if reason == Reason.PENDING:
            self.heard.unconfirmed.append(msg)

    def _on_walking_command(self, msg) -> None:
        if not self.commands.push(int(msg.utime), messages.walking_request(msg)):
            self.bus.stats[channels.WALKING_COMMAND].rejected[Reason.STALE] += 1

    def _on_heartbeat(self, msg) -> None:
        if len(self.names) < 256:
            self.names[msg.publisher_id] = f"{msg.process} (pid {msg.pid})"

    # --- what the node asks ----------------------------------------------------------------

    def conflicts(self) -> list[tuple[str, Conflict]]:
        """(channel, conflict) for every state channel with a second live publisher."""
        return [(ch, g.conflict) for ch, g in sorted(self.gates.items()) if g.conflict is not None]

    def describe(self, channel: str, conflict: Conflict) -> str:
        own = self.gates[channel].publisher_id
        return (f"second publisher on {channel}: {describe_publisher(conflict.publisher_id, self.names)}, "
                f"beside {describe_publisher(own, self.names) if own is not None else 'none'}")

    def take_restarts(self) -> dict[str, str]:
        """{channel: why} for every state stream replaced since the last call."""
        out = {}
        for ch, gate in self.gates.items():
            why = gate.take_restart()
            if why:
                out[ch] = why
        return out
