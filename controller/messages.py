"""LCM encoding of the controller's outputs (JOINT_COMMAND, CONTROLLER_STATUS) and decoding
of WALKING_COMMAND. No logic: plain field copies."""

from __future__ import annotations

import numpy as np

import lcmtypes
from controller.core import ControllerOutput, WalkingRequest
from controller.status import ControllerStatus
from quickster_hil.bus import stats_fields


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
