"""The controller process: STATE_ESTIMATE (or SIM_TRUTH) in, JOINT_COMMAND + CONTROLLER_STATUS out,
behind the safety state machine (controller/safety.py) and the arming rules (controller/arming.py).

Each loop drains the bus (controller/inputs.py: the handlers only record, and only states of one
stream per channel get through) and runs one cycle: restarts and conflicts on the bus, arming,
the safety machine, and what it says to do. ARMED: the core runs on the newest state and its
command echoes that state's utime. HOLD / DAMPING / DISARMED: the latest ROBOT_STATE is answered
with a hold or damping command echoing its utime (so a lockstep sim accepts it), never NaN; on a
lockstep sim the answer waits `safety.lockstep_answer_delay` of wall time, so that a missing
state stream pauses the world instead of letting the robot topple in a hold. An exception in
the core or anywhere in the loop never ends the process: damping for that tick, a fresh core
(controller/faults.py). On SIGINT/SIGTERM the node sends damping for a few cycles.
"""

from __future__ import annotations

import time

import numpy as np

from controller import messages
from controller.arming import Arming, BusKind
from controller.node_arming import ArmingRules, log
from controller.config import ControllerConfig
from controller.core import Quickster
from controller.faults import FaultInjector
from controller.inputs import ControllerInputs
from controller.safety import Action, SafetyMachine, SafetyState, fall_reason
from controller.state import from_message
from controller.status import ControllerStatus
from quickster_hil import channels
from quickster_hil.bus import Bus, Heartbeat
from quickster_hil.fault_log import FaultLog
from quickster_hil.model import RobotModel
from quickster_hil.validate import JointLimits

WAIT_S = 0.005  # s, longest sleep between cycles (the wall-time watchdog's resolution)


class ControllerNode(ArmingRules):
    def __init__(self, bus: Bus, robot: RobotModel, config: ControllerConfig, state_source: str,
                 arm: bool = False):
        self.bus, self.robot, self.config, self.state_source = bus, robot, config, state_source
        self.inputs = ControllerInputs(bus, robot.joint_names, JointLimits.of(robot), state_source,
                                       config.node.stream)
        self.channel = self.inputs.channel
        self.core: Quickster | None = None  # built when control (re)starts
        self.steps_before = 0  # steps of the cores replaced so far (CONTROLLER_STATUS counts on)
        self.ticks = 0  # core ticks over every core
        self.heartbeat = Heartbeat(bus, "controller", config.node.heartbeat_hz)
        self.safety = SafetyMachine(config.safety)
        self.arming = Arming(config.safety, robot.joint_names)
        faults = config.faults
        self.fault_log = FaultLog("[controller]", faults.burst, faults.burst_window)
        self.injector = FaultInjector(faults)
        self.core_faults = 0
        self.arm_flag, self.auto_arm, self.next_arm_try = arm, True, 0.0
        limits = robot.torque_limits()
        self.hold_kp = config.safety.hold_kp_per_torque_limit * limits
        self.hold_kd = config.safety.hold_kd_per_torque_limit * limits
        self.standing_height = robot.files.config.standing_base_height
        self.commands = messages.CommandBuilder(robot.joint_names)
        self.unanswered_since: float | None = None  # s wall, first ROBOT_STATE since the last answer
        self.answered_utime: int | None = None  # latest ROBOT_STATE answered in a safe mode
        self.acted_utime = -1
        self.last_command = None  # the JOINT_COMMAND of acted_utime
        self.q_hold: np.ndarray | None = None
        self.outage_wall: float | None = None  # s wall, when the current safe-mode outage began
        self.conflicts_reported: set[tuple[str, int]] = set()
        self.arm_result = ""  # outcome of the last ARM/DISARM request, for the next heartbeat
        self.safe_ticks = 0
        self.stop_requested = False

    # --- one cycle ------------------------------------------------------------------------------

    def cycle(self) -> None:
        now = time.monotonic()
        self._take_robot_states(now)
        self._bus_events()
        self.arming.note_rejections(now, self.bus.stats[channels.ROBOT_STATE].decode_errors)
        self._handle_arm_requests(now)
        self._auto_arm(now)
        self._take_repeats()
        acted = self._offer_pending(now)
        self.safety.check(now)
        self._report_transitions()
        action = self.safety.action()
        if self.safety.state is SafetyState.DISARMED and self.arming.kind(now) is BusKind.UNKNOWN:
            action = Action.WAIT  # a lockstep sim waits for the first answer: do not damp it yet
        if action is Action.CONTROL and acted is not None:
            self._control(acted)
        elif action in (Action.HOLD, Action.DAMP) and self.unanswered_since is not None \
                and now - self.unanswered_since >= self._answer_delay(now):
            self._answer_robot_state(action)

    def _take_robot_states(self, now: float) -> None:
        heard = self.inputs.heard
        for msg in heard.unconfirmed:  # a restarted clock, not yet trusted: keep it damped
            self._send(messages.damping_command(self.commands, self.config.fallback.damping_kd, msg.utime, msg.utime))
        heard.unconfirmed.clear()
        if heard.robot_state_new:
            heard.robot_state_new = False
            self.safety.observe_robot_state(heard.robot_state.utime)
            if self.unanswered_since is None:
                self.unanswered_since = now
            self.arming.add(heard.robot_state, now)
        self.arming.sim_seen = heard.sim_seen

    def _bus_events(self) -> None:
        """Restarted streams void the core; a second publisher on a state channel latches damping."""
        for channel, why in self.inputs.take_restarts().items():
            log(f"{channel} stream replaced: {why}")
            self._drop_core()
            if channel == channels.ROBOT_STATE:
                rs = self.inputs.heard.robot_state
                self.safety.robot_restarted(rs.utime if rs is not None else 0, why)
                if self.arming.kind(time.monotonic()) is BusKind.ROBOT and self.safety.state is not SafetyState.DISARMED:
                    self.safety.disarm(f"robot restarted ({why}): arm again")  # a driver restart is not ours to undo
                self.acted_utime, self.answered_utime, self.q_hold = -1, None, None
        for channel, conflict in self.inputs.conflicts():
            key = (channel, conflict.publisher_id)
            if key not in self.conflicts_reported:
                self.conflicts_reported.add(key)
                self.safety.fault(self.inputs.describe(channel, conflict), latch=True)

    def _answer_delay(self, now: float) -> float:
        """s wall a ROBOT_STATE waits for its safe-mode answer: while resuming (safety.py), and
        on a lockstep sim for the first `lockstep_pause` of an outage (the sim then waits too)."""
        cfg = self.config.safety
        delay = self.safety.answer_delay()
        if self.inputs.heard.lockstep and self.safety.state is SafetyState.HOLD:
            self.outage_wall = self.outage_wall if self.outage_wall is not None else now
            if now - self.outage_wall < cfg.lockstep_pause:
                delay = max(delay, cfg.lockstep_answer_delay)
        return delay

    def _offer_pending(self, now: float):
        msg, self.inputs.heard.pending = self.inputs.heard.pending, None
        if msg is None:
            return None
        fall = fall_reason(msg.base_position_in_world, msg.base_quat_wxyz, msg.foot_position_in_world,
                           self.standing_height, self.config.safety)
        valid, status = bool(getattr(msg, "valid", True)), getattr(msg, "status", "")
        return msg if self.safety.on_state(int(msg.utime), now, valid, status, fall) else None

    def _control(self, msg) -> None:
        if self.safety.take_reinit() or self.core is None:
            self._drop_core()
            self.core = Quickster(self.robot, self.config)
        self.outage_wall = None
        t_arrival = self.bus.stats[self.channel].last_arrival_perf
        try:
            state = from_message(msg, self.state_source)
            out = self.core.step(state, self.inputs.commands.current(state.utime))
            self.ticks += 1
            self.injector.after_core_step(self.ticks)
            command = messages.joint_command(self.commands, out, msg.utime, msg.utime)
        except Exception as exc:  # noqa: BLE001 - a core fault must never end the process
            self._core_fault(exc, msg)
            return
        self._send(command)
        out.status.step_count += self.steps_before
        self._publish_status(out.status, (time.perf_counter() - t_arrival) * 1e3)
        self.acted_utime, self.last_command = int(msg.utime), command

    def _drop_core(self) -> None:
        """A fresh core next time control runs (its step count carries on in the status)."""
        if self.core is not None:
            self.steps_before += self.core.gait.step_count
        self.core = None

    def _core_fault(self, exc: BaseException, msg) -> None:
        """Damping for the state that failed, a fresh core next time, the fault counted."""
        self._drop_core()
        self.core_faults += 1
        burst = self.fault_log.record(exc, "the core", time.monotonic())
        self._send(messages.damping_command(self.commands, self.config.fallback.damping_kd, msg.utime, msg.utime))
        self.answered_utime = int(msg.utime)
        reason = f"core fault #{self.core_faults}: {type(exc).__name__}: {exc}"[:200]
        if burst:
            reason = f"{self.config.faults.burst} core faults within {self.config.faults.burst_window:g} s; " \
                     f"last: {reason}"
        self.safety.fault(reason, latch=burst, wall=time.monotonic())
        self._report_transitions()
        status = messages.safe_mode_status(msg.utime, self.safe_ticks, self.state_source, self.safety.state.value, reason)
        status.step_count = self.steps_before
        self._publish_status(status, 0.0)

    def _take_repeats(self) -> None:
        """A state sent again (a lockstep sim re-sending its first tick until answered): answered
        again with the same command, or, not acted on yet (the node was not armed then), offered
        again as the newest state."""
        heard = self.inputs.heard
        for msg in heard.repeats:
            if msg.utime == self.acted_utime and self.last_command is not None and \
                    self.safety.state is SafetyState.ARMED:
                self._send(self.last_command)
            elif msg.utime > self.acted_utime and (heard.pending is None or msg.utime >= heard.pending.utime):
                heard.pending = msg
        heard.repeats.clear()

    def _answer_robot_state(self, action: Action) -> None:
        rs = self.inputs.heard.robot_state
        if rs is None or rs.utime == self.answered_utime:
            return
        t0 = time.perf_counter()
        if action is Action.HOLD:
            if self.q_hold is None:
                self.q_hold = np.array(rs.q, dtype=float)
            command = messages.hold_command(self.commands, self.q_hold, self.hold_kp, self.hold_kd, rs.utime, rs.utime)
        else:
            command = messages.damping_command(self.commands, self.config.fallback.damping_kd, rs.utime, rs.utime)
        self._send(command)
        status = messages.safe_mode_status(rs.utime, self.safe_ticks, self.state_source,
                                           self.safety.state.value, self.safety.reason)
        status.step_count = self.steps_before + (self.core.gait.step_count if self.core is not None else 0)
        self._publish_status(status, (time.perf_counter() - t0) * 1e3)
        self.answered_utime, self.safe_ticks = rs.utime, self.safe_ticks + 1
        self.unanswered_since = None

    # --- reporting ------------------------------------------------------------------------------

    def _report_transitions(self) -> None:
        for state, reason in self.safety.take_transitions():
            rs = self.inputs.heard.robot_state
            self.q_hold = np.array(rs.q, dtype=float) if state is SafetyState.HOLD and rs is not None else None
            if state is not SafetyState.HOLD:
                self.outage_wall = None
            t = "-" if rs is None else f"{rs.utime * 1e-6:.3f}"
            log(f"t={t} s: {state.value}: {reason}")
            self._send_heartbeat(force=True)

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
        rs = self.inputs.heard.robot_state
        return rs.utime if rs is not None else max(self.acted_utime, 0)

    def _send_heartbeat(self, force: bool = False) -> None:
        self.heartbeat.faults = self.fault_log.count
        self.heartbeat.maybe_send(self.heartbeat_utime(), self.status_text(), force=force)

    # --- loop -----------------------------------------------------------------------------------

    def run(self) -> None:
        while not self.stop_requested:
            try:
                if self.bus.wait_readable(WAIT_S):
                    self.bus.drain()
                self.cycle()
            except Exception as exc:  # noqa: BLE001 - no exception ends a control process
                self._loop_fault(exc)
            force = bool(self.arm_result)
            self._send_heartbeat(force=force)
            self.arm_result = "" if force else self.arm_result
        self.shutdown()

    def _loop_fault(self, exc: BaseException) -> None:
        """An exception outside the core: logged and counted, damping, the loop goes on."""
        self._drop_core()
        burst = self.fault_log.record(exc, "the node's loop", time.monotonic())
        self.safety.fault(f"node fault: {type(exc).__name__}: {exc}"[:200], latch=burst)
        try:
            self.publish_damping()
        except Exception:  # noqa: BLE001 - the bus itself failing: nothing more to send
            pass

    def publish_damping(self) -> None:
        utime = self.heartbeat_utime()
        self._send(messages.damping_command(self.commands, self.config.fallback.damping_kd, utime, utime))

    def _send(self, command) -> None:
        self.bus.publish(channels.JOINT_COMMAND, command)

    def _publish_status(self, status: ControllerStatus, tick_ms: float) -> None:
        msg = messages.status_message(status, tick_ms, self.bus.stats, self.core_faults)
        self.bus.publish(channels.CONTROLLER_STATUS, msg)

    def shutdown(self) -> None:
        """Damping for a few cycles (answering the latest ROBOT_STATE), then a final heartbeat."""
        node = self.config.node
        for _ in range(node.shutdown_damping_cycles):
            self.publish_damping()
            if self.bus.wait_readable(node.shutdown_damping_period):
                try:
                    self.bus.drain()
                    self._take_robot_states(time.monotonic())
                except Exception as exc:  # noqa: BLE001 - shutting down: log and go on damping
                    self.fault_log.record(exc, "shutdown", time.monotonic())
        self.heartbeat.maybe_send(self.heartbeat_utime(), "exiting", force=True)
        log(f"stopped after {self.ticks} core ticks, {self.core_faults} core faults and {self.safe_ticks} "
            f"safe-mode answers; sent damping for {node.shutdown_damping_cycles} cycles")
