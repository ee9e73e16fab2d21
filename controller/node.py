"""The controller process: STATE_ESTIMATE (or SIM_TRUTH) in, JOINT_COMMAND + CONTROLLER_STATUS out,
behind the safety state machine (controller/safety.py) and the arming rules (controller/arming.py).

Each loop drains the bus (the handlers only record: the newest state, the latest ROBOT_STATE, arm
requests, walking commands) and then runs one cycle: arming, the safety machine, and what it says
to do. ARMED: the core runs on the newest state and its command echoes that state's utime.
HOLD / DAMPING / DISARMED: the latest ROBOT_STATE is answered with a hold or damping command
echoing its utime (so a lockstep sim accepts it), never NaN. Acting only on the newest state keeps
a slow tick from building a backlog in real time. WALKING_COMMANDs are queued and take effect when
the state time reaches their utime. On SIGINT/SIGTERM the node sends damping for a few cycles.
"""

from __future__ import annotations

import bisect
import sys
import time

import numpy as np

import lcmtypes
from controller import messages
from controller.arming import Arming, BusKind
from controller.config import ControllerConfig
from controller.core import Quickster, WalkingRequest
from controller.safety import Action, SafetyMachine, SafetyState, fall_reason
from controller.state import from_message
from controller.status import ControllerStatus
from quickster_hil import channels, validate, wire, wire_encode
from quickster_hil.bus import Bus, Heartbeat
from quickster_hil.model import RobotModel

SOURCES = {"estimate": channels.STATE_ESTIMATE, "truth": channels.SIM_TRUTH}
WAIT_S = 0.005  # s, longest sleep between cycles (the wall-time watchdog's resolution)
ARM_RETRY_S = 0.1  # s between automatic arming attempts


def log(text: str) -> None:
    print(f"[controller] {text}", file=sys.stderr, flush=True)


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
    def __init__(self, bus: Bus, robot: RobotModel, config: ControllerConfig, state_source: str,
                 arm: bool = False):
        self.bus, self.robot, self.config = bus, robot, config
        self.state_source, self.channel = state_source, SOURCES[state_source]
        self.core = Quickster(robot, config)
        self.commands = WalkingCommandQueue()
        self.heartbeat = Heartbeat(bus, "controller", config.node.heartbeat_hz)
        self.safety = SafetyMachine(config.safety)
        self.arming = Arming(config.safety, robot.joint_names)
        self.arm_flag, self.auto_arm, self.next_arm_try = arm, True, 0.0
        limits = robot.torque_limits()
        self.hold_kp = config.safety.hold_kp_per_torque_limit * limits
        self.hold_kd = config.safety.hold_kd_per_torque_limit * limits
        self.standing_height = robot.files.config.standing_base_height
        self.pending = None  # newest state not acted on yet
        self.robot_state = None  # latest ROBOT_STATE
        self.unanswered_since: float | None = None  # s wall, first ROBOT_STATE since the last answer
        self.answered_utime: int | None = None  # latest ROBOT_STATE answered in a safe mode
        self.acted_utime = -1
        self.last_command: bytes | None = None  # the JOINT_COMMAND of acted_utime, encoded
        self.command_encoder = wire_encode.JointCommandEncoder(robot.joint_names)
        self.status_encoder = messages.StatusEncoder()
        self.q_hold: np.ndarray | None = None
        self.arm_requests: list = []
        self.arm_result = ""  # outcome of the last ARM/DISARM request, for the next heartbeat
        self.safe_ticks = 0
        self.stop_requested = False
        self._subscribe(state_source)

    def _subscribe(self, state_source: str) -> None:
        names, bus = self.robot.joint_names, self.bus
        truth = {"validate": validate.make_sim_truth(names), "decode": wire.SimTruthDecoder(names).decode}
        if state_source == "estimate":
            bus.subscribe(channels.STATE_ESTIMATE, self.on_state, validate.make_state_estimate(names),
                          decode=wire.StateEstimateDecoder(names).decode)
            bus.subscribe(channels.SIM_TRUTH, self.on_sim_truth, **truth)
        else:
            bus.subscribe(channels.SIM_TRUTH, self.on_truth_state, **truth)
        bus.subscribe(channels.ROBOT_STATE, self.on_robot_state, validate.make_robot_state(names))
        bus.subscribe(channels.WALKING_COMMAND, self.on_walking_command, validate.walking_command)
        bus.subscribe(messages.CONTROLLER_ARM, self.arm_requests.append, messages.validate_arm_request,
                      msg_type=lcmtypes.controller_arm_t)

    # --- handlers: record only ------------------------------------------------------------------

    def on_walking_command(self, msg) -> None:
        self.commands.push(int(msg.utime), messages.walking_request(msg))

    def on_state(self, msg) -> None:
        if msg.utime > self.acted_utime:
            newest = self.pending is None or msg.utime > self.pending.utime
            # the estimator re-sends its last estimate as invalid when ROBOT_STATE goes stale:
            # that copy must not replace the valid original of the same utime
            if newest or (msg.utime == self.pending.utime and getattr(msg, "valid", True)):
                self.pending = msg
        elif msg.utime == self.acted_utime and self.last_command is not None \
                and self.safety.state is SafetyState.ARMED:
            self.bus.publish_bytes(channels.JOINT_COMMAND, self.last_command)  # a repeated state (start-up)

    def on_sim_truth(self, _msg) -> None:
        self.arming.sim_seen = True

    def on_truth_state(self, msg) -> None:
        self.on_sim_truth(msg)
        self.on_state(msg)

    def on_robot_state(self, msg) -> None:
        if self.robot_state is not None and msg.utime < self.robot_state.utime:
            self.acted_utime = -1  # the robot's clock restarted: states from now on are new
        now = time.monotonic()
        self.safety.observe_robot_state(msg.utime)
        self.robot_state = msg
        if self.unanswered_since is None:
            self.unanswered_since = now
        self.arming.add(msg, now)

    # --- one cycle ------------------------------------------------------------------------------

    def cycle(self) -> None:
        now = time.monotonic()
        self.arming.note_rejections(now, self.bus.stats[channels.ROBOT_STATE].decode_errors)
        self._handle_arm_requests(now)
        self._auto_arm(now)
        acted = self._offer_pending(now)
        self.safety.check(now)
        self._report_transitions()
        action = self.safety.action()
        if self.safety.state is SafetyState.DISARMED and self.arming.kind(now) is BusKind.UNKNOWN:
            action = Action.WAIT  # a lockstep sim waits for the first answer: do not damp it yet
        if action is Action.CONTROL and acted is not None:
            self._control(acted)
        elif action in (Action.HOLD, Action.DAMP) and self.unanswered_since is not None \
                and now - self.unanswered_since >= self.safety.answer_delay():
            self._answer_robot_state(action)

    def _offer_pending(self, now: float):
        msg, self.pending = self.pending, None
        if msg is None:
            return None
        fall = fall_reason(msg.base_position_in_world, msg.base_quat_wxyz, msg.foot_position_in_world,
                           self.standing_height, self.config.safety)
        valid, status = bool(getattr(msg, "valid", True)), getattr(msg, "status", "")
        return msg if self.safety.on_state(int(msg.utime), now, valid, status, fall) else None

    def _control(self, msg) -> None:
        if self.safety.take_reinit():
            self.core = Quickster(self.robot, self.config)
        t_arrival = self.bus.stats[self.channel].last_arrival_perf
        state = from_message(msg, self.state_source)
        out = self.core.step(state, self.commands.current(state.utime))
        command = messages.joint_command(self.command_encoder, out, msg.utime, msg.utime)
        tick_ms = (time.perf_counter() - t_arrival) * 1e3
        self.bus.publish_bytes(channels.JOINT_COMMAND, command)
        self._publish_status(out.status, tick_ms)
        self.acted_utime, self.last_command = int(msg.utime), command

    def _answer_robot_state(self, action: Action) -> None:
        rs = self.robot_state
        if rs is None or rs.utime == self.answered_utime:
            return
        t0 = time.perf_counter()
        encoder = self.command_encoder
        if action is Action.HOLD:
            if self.q_hold is None:
                self.q_hold = np.array(rs.q, dtype=float)
            command = messages.hold_command(encoder, self.q_hold, self.hold_kp, self.hold_kd, rs.utime, rs.utime)
        else:
            command = messages.damping_command(encoder, self.config.fallback.damping_kd, rs.utime, rs.utime)
        self.bus.publish_bytes(channels.JOINT_COMMAND, command)
        status = messages.safe_mode_status(rs.utime, self.safe_ticks, self.state_source,
                                           self.safety.state.value, self.safety.reason)
        self._publish_status(status, (time.perf_counter() - t0) * 1e3)
        self.answered_utime, self.safe_ticks = rs.utime, self.safe_ticks + 1
        self.unanswered_since = None

    # --- arming ---------------------------------------------------------------------------------

    def _handle_arm_requests(self, now: float) -> None:
        requests, self.arm_requests[:] = list(self.arm_requests), []
        for req in requests:
            if req.action == req.ACTION_DISARM:
                self.auto_arm = False
                self.safety.disarm(f"disarmed by {req.requester}")
                self.arm_result = f"arm request from {req.requester}: disarmed"
            elif self.safety.state is SafetyState.ARMED:
                self.arm_result = f"arm request from {req.requester}: already armed"
            else:
                refusal = self._try_arm(now, f"armed by {req.requester}")
                self.arm_result = f"arm request from {req.requester}: " + \
                                  (f"refused: {refusal}" if refusal else "armed")
            log(self.arm_result)

    def _auto_arm(self, now: float) -> None:
        kind = self.arming.kind(now)
        self.safety.wall_check = kind is not BusKind.SIM  # on a sim the robot's clock is the sim's
        if not self.auto_arm or self.safety.state is not SafetyState.DISARMED or now < self.next_arm_try:
            return
        if kind is BusKind.SIM or (kind is BusKind.ROBOT and self.arm_flag and self.arming.window_full(now)):
            self.next_arm_try = now + ARM_RETRY_S
            why = "sim bus (SIM_TRUTH seen)" if kind is BusKind.SIM else "--arm"
            if self._try_arm(now, f"armed: {why}") == "":
                self.auto_arm = False  # armed once; after a disarm or a fall only a request re-arms
        elif kind is BusKind.ROBOT and self.safety.reason == "not armed yet":
            self.safety.disarm("robot bus: waiting for an ARM request (or start with --arm)")

    def _try_arm(self, now: float, why: str) -> str:
        """Arm if the checks pass; return '' then, else the refusal naming each failed check."""
        if self.robot_state is None:
            refusal = "no valid ROBOT_STATE yet"
        else:
            stats = self.bus.stats[channels.ROBOT_STATE]
            refusal = self.arming.refusal(self.arming.checks(now, stats.last_error))
        if refusal:
            if self.safety.state is SafetyState.DISARMED:
                self.safety.disarm(f"arm refused: {refusal}")
            return refusal
        self.safety.arm(now, why)
        return ""

    # --- reporting ------------------------------------------------------------------------------

    def _report_transitions(self) -> None:
        for state, reason in self.safety.take_transitions():
            rs = self.robot_state
            self.q_hold = np.array(rs.q, dtype=float) if state is SafetyState.HOLD and rs is not None else None
            t = "-" if rs is None else f"{rs.utime * 1e-6:.3f}"
            log(f"t={t} s: {state.value}: {reason}")
            self.heartbeat.maybe_send(self.heartbeat_utime(), self.status_text(), force=True)

    def status_text(self) -> str:
        s = self.safety
        if s.state is SafetyState.ARMED:
            text = "ok"
        elif s.state is SafetyState.DISARMED:
            text = f"disarmed: {s.reason}"
        else:
            text = f"safe_mode: {s.state.value}: {s.reason}"
        return f"{text} [{self.arm_result}]" if self.arm_result else text

    def heartbeat_utime(self) -> int:
        return self.robot_state.utime if self.robot_state is not None else max(self.acted_utime, 0)

    # --- loop -----------------------------------------------------------------------------------

    def run(self) -> None:
        while not self.stop_requested:
            if self.bus.wait_readable(WAIT_S):
                self.bus.drain()
            self.cycle()
            force = bool(self.arm_result)
            self.heartbeat.maybe_send(self.heartbeat_utime(), self.status_text(), force=force)
            self.arm_result = "" if force else self.arm_result
        self.shutdown()

    def publish_damping(self) -> None:
        utime = self.heartbeat_utime()
        self.bus.publish_bytes(channels.JOINT_COMMAND, messages.damping_command(
            self.command_encoder, self.config.fallback.damping_kd, utime, utime))

    def _publish_status(self, status: ControllerStatus, tick_ms: float) -> None:
        data = self.status_encoder.encode(status, tick_ms, self.bus.stats)
        self.bus.publish_bytes(channels.CONTROLLER_STATUS, data)

    def shutdown(self) -> None:
        """Damping for a few cycles (answering the latest ROBOT_STATE), then a final heartbeat."""
        node = self.config.node
        for _ in range(node.shutdown_damping_cycles):
            self.publish_damping()
            if self.bus.wait_readable(node.shutdown_damping_period):
                self.bus.drain()
        self.heartbeat.maybe_send(self.heartbeat_utime(), "exiting", force=True)
        log(f"stopped after {self.core.tick} core ticks and {self.safe_ticks} safe-mode answers; "
            f"sent damping for {node.shutdown_damping_cycles} cycles")
