"""The controller process: STATE_ESTIMATE (or SIM_TRUTH) in, JOINT_COMMAND + CONTROLLER_STATUS out.

Thin: decode and validate (Bus), convert to a RobotState, call the pure Quickster core, encode,
publish. Each command echoes the utime of the state it answers (lockstep key). WALKING_COMMANDs
are queued and take effect when the state time reaches their utime (deterministic scenarios).
On SIGINT/SIGTERM the node answers with damping for a few cycles before it exits.
"""

from __future__ import annotations

import bisect
import sys
import time

from controller import messages
from controller.config import ControllerConfig
from controller.core import Quickster, WalkingRequest
from controller.state import from_message
from quickster_hil import channels, validate
from quickster_hil.bus import Bus, Heartbeat
from quickster_hil.model import RobotModel

SOURCES = {"estimate": channels.STATE_ESTIMATE, "truth": channels.SIM_TRUTH}


class WalkingCommandQueue:
    """WALKING_COMMANDs ordered by utime; `current(t)` is the latest one due at time t."""

    def __init__(self):
        self.utimes: list[int] = []
        self.requests: list[WalkingRequest] = []
        self.active = WalkingRequest()

    def push(self, utime: int, request: WalkingRequest) -> None:
        i = bisect.bisect_right(self.utimes, utime)
        self.utimes.insert(i, utime)
        self.requests.insert(i, request)

    def current(self, utime: int) -> WalkingRequest:
        while self.utimes and self.utimes[0] <= utime:
            self.utimes.pop(0)
            self.active = self.requests.pop(0)
        return self.active


class ControllerNode:
    def __init__(self, bus: Bus, robot: RobotModel, config: ControllerConfig, state_source: str):
        self.bus, self.robot, self.config = bus, robot, config
        self.state_source = state_source
        self.core = Quickster(robot, config)
        self.commands = WalkingCommandQueue()
        self.heartbeat = Heartbeat(bus, "controller", config.node.heartbeat_hz)
        self.last_state_utime = 0
        self.stop_requested = False
        self.shutting_down = False
        self.channel = SOURCES[state_source]
        validator = validate.make_state_estimate if state_source == "estimate" else validate.make_sim_truth
        bus.subscribe(self.channel, self.on_state, validator(robot.joint_names))
        bus.subscribe(channels.WALKING_COMMAND, self.on_walking_command, validate.walking_command)

    def on_walking_command(self, msg) -> None:
        self.commands.push(int(msg.utime), messages.walking_request(msg))

    def on_state(self, msg) -> None:
        self.last_state_utime = msg.utime
        if self.shutting_down:
            self.publish_damping()
            return
        t_arrival = self.bus.stats[self.channel].last_arrival_perf
        state = from_message(msg, self.state_source)
        out = self.core.step(state, self.commands.current(state.utime))
        command = messages.joint_command(out, self.robot.joint_names, msg.utime, msg.utime)
        tick_ms = (time.perf_counter() - t_arrival) * 1e3
        self.bus.publish(channels.JOINT_COMMAND, command)
        self.bus.publish(channels.CONTROLLER_STATUS, messages.controller_status(out.status, tick_ms, self.bus.stats))

    def publish_damping(self) -> None:
        self.bus.publish(channels.JOINT_COMMAND, messages.damping_command(
            self.robot.joint_names, self.config.fallback.damping_kd, self.last_state_utime, self.last_state_utime))

    def run(self) -> None:
        while not self.stop_requested:
            if self.bus.wait_readable(0.05):
                self.bus.drain()
            self.heartbeat.maybe_send(self.last_state_utime, "ok")
        self.shutdown()

    def shutdown(self) -> None:
        """Damping for a few cycles (answering any states that still come), then a final heartbeat."""
        node = self.config.node
        self.shutting_down = True
        for _ in range(node.shutdown_damping_cycles):
            self.publish_damping()
            if self.bus.wait_readable(node.shutdown_damping_period):
                self.bus.drain()
        self.heartbeat.maybe_send(self.last_state_utime, "exiting", force=True)
        print(f"[controller] stopped after {self.core.tick} ticks; sent damping for "
              f"{node.shutdown_damping_cycles} cycles", file=sys.stderr, flush=True)
