"""The controller's messages: JOINT_COMMAND and CONTROLLER_STATUS built from the core's outputs
(the bus encodes and seals them), WALKING_COMMAND decoded, and the CONTROLLER_ARM request
(channel, message, validator). No logic beyond plain field copies and the hold/damping layout."""

from __future__ import annotations

from typing import Sequence

import numpy as np

import lcmtypes
from controller.core import ControllerOutput, WalkingRequest
from controller.status import ControllerStatus
from quickster_hil.bus import MessageRejected, stats_fields

CONTROLLER_ARM = "CONTROLLER_ARM"  # lcmtypes.controller_arm_t: arm / disarm a running controller
MAX_REQUESTER_LENGTH = 128


def _blank(msg_type):
    """An lcmtypes instance without its __init__ defaults (the caller sets every field)."""
    return msg_type.__new__(msg_type)


class CommandBuilder:
    """JOINT_COMMAND messages for a fixed list of joints (tau_ff [N m], q_des [rad], qd_des
    [rad/s], kp [N m/rad], kd [N m s/rad], one value per joint)."""

    def __init__(self, joint_names: Sequence[str]):
        self.joint_names = list(joint_names)
        self.num_joints = len(self.joint_names)
        self.zeros = np.zeros(self.num_joints)

    def message(self, utime: int, state_utime: int, mode: int, tau_ff, q_des, qd_des, kp, kd):
        msg = _blank(lcmtypes.joint_command_t)
        msg.utime, msg.publisher_id, msg.seq, msg.state_utime, msg.mode = int(utime), 0, 0, int(state_utime), mode
        msg.num_joints, msg.joint_name = self.num_joints, self.joint_names
        msg.tau_ff, msg.q_des, msg.qd_des, msg.kp, msg.kd = tau_ff, q_des, qd_des, kp, kd
        msg.crc32 = 0
        for values in (tau_ff, q_des, qd_des, kp, kd):
            if len(values) != self.num_joints:
                raise ValueError(f"joint command array of {len(values)} values, expected {self.num_joints}")
        return msg


def joint_command(builder: CommandBuilder, out: ControllerOutput, state_utime: int, utime: int):
    """The JOINT_COMMAND of a core tick: τ_ff = out.tau with damping out.kd, no PD targets."""
    mode = lcmtypes.joint_command_t.MODE_DAMPING if out.damping else lcmtypes.joint_command_t.MODE_TORQUE
    z = builder.zeros
    return builder.message(utime, state_utime, mode, out.tau, z, z, z, out.kd)


def damping_command(builder: CommandBuilder, kd: float, state_utime: int, utime: int):
    """MODE_DAMPING with the same kd [N m s/rad] on every joint."""
    z = builder.zeros
    return builder.message(utime, state_utime, lcmtypes.joint_command_t.MODE_DAMPING, z, z, z, z,
                           np.full(builder.num_joints, float(kd)))


def hold_command(builder: CommandBuilder, q_hold: np.ndarray, kp: np.ndarray, kd: np.ndarray,
                 state_utime: int, utime: int):
    """PD hold of the posture q_hold [rad] with damping: τ = kp (q_hold − q) − kd q̇ (torque mode)."""
    z = builder.zeros
    return builder.message(utime, state_utime, lcmtypes.joint_command_t.MODE_TORQUE, z, q_hold, z, kp, kd)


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


def status_message(s: ControllerStatus, tick_time_ms: float, bus_stats, core_faults: int = 0):
    """s as a controller_status_t, with tick_time_ms [ms], the fault count and the message counts
    of bus_stats (vectors are cut to their sizes, as lcm-gen cuts them)."""
    msg = _blank(lcmtypes.controller_status_t)
    msg.utime, msg.publisher_id, msg.seq, msg.tick = int(s.utime), 0, 0, int(s.tick)
    msg.state_source, msg.safety_state, msg.message, msg.fsm_state = s.state_source, s.safety_state, s.message, s.fsm_state
    msg.support_side, msg.step_count = int(s.support_side), int(s.step_count)
    msg.time_in_state, msg.step_duration = float(s.time_in_state), float(s.step_duration)
    msg.alip_x, msg.alip_y, msg.alip_L_x, msg.alip_L_y = (float(v) for v in s.alip)
    msg.alip_predicted, msg.pendulum_base_in_world = s.alip_predicted, s.pendulum_base
    msg.touchdown_desired_in_world, msg.swing_foot_desired_in_world = s.touchdown_desired, s.swing_desired
    msg.leg_length_phase, msg.leg_length = s.leg_length_phase, float(s.leg_length)
    msg.leg_length_desired_accel = float(s.leg_length_accel)
    msg.cop_desired_in_world, msg.cop_measured_in_world = s.cop_desired, s.cop_measured
    msg.com_position_in_world, msg.com_velocity_in_world, msg.velocity_command = s.com, s.v_com, s.velocity_command
    msg.qp_status, msg.qp_iterations = int(s.qp_status), int(s.qp_iterations)
    msg.qp_solve_time_ms, msg.tick_time_ms = float(s.qp_solve_time_ms), float(tick_time_ms)
    msg.core_faults = int(core_faults)
    msg.num_channels, msg.channel, msg.received, msg.decode_errors = stats_fields(bus_stats)
    msg.crc32 = 0
    return msg
