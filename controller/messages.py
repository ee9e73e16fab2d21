"""LCM encoding of the controller's outputs (JOINT_COMMAND, CONTROLLER_STATUS), decoding of
WALKING_COMMAND, and the CONTROLLER_ARM request (channel, message, validator). No logic beyond
plain field copies and the hold/damping command layout."""

from __future__ import annotations

import numpy as np

import lcmtypes
from controller.core import ControllerOutput, WalkingRequest
from controller.status import ControllerStatus
from quickster_hil.bus import MessageRejected, stats_fields

CONTROLLER_ARM = "CONTROLLER_ARM"  # lcmtypes.controller_arm_t: arm / disarm a running controller
MAX_REQUESTER_LENGTH = 128


def joint_command(out: ControllerOutput, joint_names: tuple[str, ...], state_utime: int,
                  utime: int) -> lcmtypes.joint_command_t:
    msg = lcmtypes.joint_command_t()
    n = len(joint_names)
    msg.utime, msg.state_utime = int(utime), int(state_utime)
    msg.mode = msg.MODE_DAMPING if out.damping else msg.MODE_TORQUE
    msg.num_joints, msg.joint_name = n, list(joint_names)
    msg.tau_ff = out.tau.tolist()
    zeros = [0.0] * n
    msg.q_des, msg.qd_des, msg.kp = zeros, zeros, zeros
    msg.kd = out.kd.tolist()
    return msg


def damping_command(joint_names: tuple[str, ...], kd: float, state_utime: int,
                    utime: int) -> lcmtypes.joint_command_t:
    n = len(joint_names)
    out = ControllerOutput(True, np.zeros(n), np.full(n, kd), ControllerStatus())
    return joint_command(out, joint_names, state_utime, utime)


def hold_command(joint_names: tuple[str, ...], q_hold: np.ndarray, kp: np.ndarray, kd: np.ndarray,
                 state_utime: int, utime: int) -> lcmtypes.joint_command_t:
    """PD hold of the posture q_hold [rad] with damping: τ = kp (q_hold − q) − kd q̇ (torque mode)."""
    msg = lcmtypes.joint_command_t()
    n = len(joint_names)
    msg.utime, msg.state_utime, msg.mode = int(utime), int(state_utime), msg.MODE_TORQUE
    msg.num_joints, msg.joint_name = n, list(joint_names)
    msg.tau_ff, msg.qd_des = [0.0] * n, [0.0] * n
    msg.q_des, msg.kp, msg.kd = [float(v) for v in q_hold], kp.tolist(), kd.tolist()
    return msg


def arm_request(action: int, requester: str, utime: int) -> lcmtypes.controller_arm_t:
    msg = lcmtypes.controller_arm_t()
    msg.utime, msg.action, msg.requester = int(utime), int(action), requester
    return msg


def validate_arm_request(msg) -> None:
    if msg.action not in (msg.ACTION_DISARM, msg.ACTION_ARM):
        raise MessageRejected(f"action = {msg.action} is not ACTION_DISARM or ACTION_ARM")
    if not 0 < len(msg.requester) <= MAX_REQUESTER_LENGTH or not msg.requester.isprintable():
        raise MessageRejected(f"requester must be 1-{MAX_REQUESTER_LENGTH} printable characters")


def safe_mode_status(utime: int, tick: int, state_source: str, safety_state: str,
                     message: str) -> ControllerStatus:
    """What CONTROLLER_STATUS says on a tick the core did not run (disarmed, hold, damping)."""
    return ControllerStatus(utime=int(utime), tick=int(tick), state_source=state_source,
                            safety_state=safety_state, fsm_state="none", message=message)


def walking_request(msg) -> WalkingRequest:
    return WalkingRequest(
        walk=bool(msg.walk), v=np.array([msg.vx, msg.vy, msg.yaw_rate]), step_width=float(msg.step_width),
        com_offset=np.array([msg.com_offset_x, msg.com_offset_y]), pelvis_height_offset=float(msg.pelvis_height_offset),
    )


def controller_status(s: ControllerStatus, tick_time_ms: float, bus_stats) -> lcmtypes.controller_status_t:
    msg = lcmtypes.controller_status_t()
    msg.utime, msg.tick = int(s.utime), int(s.tick)
    msg.state_source, msg.safety_state, msg.fsm_state = s.state_source, s.safety_state, s.fsm_state
    msg.message = s.message
    msg.support_side, msg.step_count = int(s.support_side), int(s.step_count)
    msg.time_in_state, msg.step_duration = float(s.time_in_state), float(s.step_duration)
    msg.alip_x, msg.alip_y, msg.alip_L_x, msg.alip_L_y = (float(v) for v in s.alip)
    msg.alip_predicted = [float(v) for v in s.alip_predicted]
    msg.pendulum_base_in_world = s.pendulum_base.tolist()
    msg.touchdown_desired_in_world = s.touchdown_desired.tolist()
    msg.swing_foot_desired_in_world = s.swing_desired.tolist()
    msg.leg_length_phase, msg.leg_length = s.leg_length_phase, float(s.leg_length)
    msg.leg_length_desired_accel = float(s.leg_length_accel)
    msg.cop_desired_in_world, msg.cop_measured_in_world = s.cop_desired.tolist(), s.cop_measured.tolist()
    msg.com_position_in_world, msg.com_velocity_in_world = s.com.tolist(), s.v_com.tolist()
    msg.velocity_command = s.velocity_command.tolist()
    msg.qp_status, msg.qp_iterations = int(s.qp_status), int(s.qp_iterations)
    msg.qp_solve_time_ms, msg.tick_time_ms = float(s.qp_solve_time_ms), float(tick_time_ms)
    msg.num_channels, msg.channel, msg.received, msg.decode_errors = stats_fields(bus_stats)
    return msg
