"""LCM encoding of the controller's outputs (JOINT_COMMAND through quickster_hil.wire_encode,
CONTROLLER_STATUS through StatusEncoder: lcm-gen's bytes, packed faster), decoding of
WALKING_COMMAND, and the CONTROLLER_ARM request (channel, message, validator). No logic beyond
plain field copies and the hold/damping command layout."""

from __future__ import annotations

import struct

import numpy as np

import lcmtypes
from controller.core import ControllerOutput, WalkingRequest
from controller.status import ControllerStatus
from quickster_hil import wire, wire_encode
from quickster_hil.bus import MessageRejected, stats_fields

CONTROLLER_ARM = "CONTROLLER_ARM"  # lcmtypes.controller_arm_t: arm / disarm a running controller
MAX_REQUESTER_LENGTH = 128


def joint_command(encoder: wire_encode.JointCommandEncoder, out: ControllerOutput, state_utime: int,
                  utime: int) -> bytes:
    """The JOINT_COMMAND of a core tick: τ_ff = out.tau with damping out.kd, no PD targets."""
    msg_type = lcmtypes.joint_command_t
    zeros = np.zeros(encoder.num_joints)
    mode = msg_type.MODE_DAMPING if out.damping else msg_type.MODE_TORQUE
    return encoder.encode(int(utime), int(state_utime), mode, out.tau, zeros, zeros, zeros, out.kd)


def damping_command(encoder: wire_encode.JointCommandEncoder, kd: float, state_utime: int, utime: int) -> bytes:
    """MODE_DAMPING with the same kd [N m s/rad] on every joint."""
    n = encoder.num_joints
    out = ControllerOutput(True, np.zeros(n), np.full(n, kd), ControllerStatus())
    return joint_command(encoder, out, state_utime, utime)


def hold_command(encoder: wire_encode.JointCommandEncoder, q_hold: np.ndarray, kp: np.ndarray, kd: np.ndarray,
                 state_utime: int, utime: int) -> bytes:
    """PD hold of the posture q_hold [rad] with damping: τ = kp (q_hold − q) − kd q̇ (torque mode)."""
    torque, zeros = lcmtypes.joint_command_t.MODE_TORQUE, np.zeros(encoder.num_joints)
    return encoder.encode(int(utime), int(state_utime), torque, zeros, q_hold, zeros, kp, kd)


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


class StatusEncoder:
    """CONTROLLER_STATUS bytes of a ControllerStatus: those lcmtypes.controller_status_t.encode()
    gives, packed with precompiled formats (the channel names only when they change)."""

    _HEAD = struct.Struct(">qi")  # utime, tick
    # support_side, step_count, time_in_state, step_duration, alip_x/y/L_x/L_y, alip_predicted,
    # pendulum_base_in_world, touchdown_desired_in_world, swing_foot_desired_in_world
    _MIDDLE = struct.Struct(">bidddddd4d3d3d3d")
    # leg_length, leg_length_desired_accel, cop desired/measured, CoM position/velocity,
    # velocity_command, qp_status, qp_iterations, qp_solve_time_ms, tick_time_ms, num_channels
    _TAIL = struct.Struct(">dd3d3d3d3d3dbiddi")

    def __init__(self):
        self.fingerprint = lcmtypes.controller_status_t._get_packed_fingerprint()
        self.channels = wire.KnownStrings()

    def encode(self, s: ControllerStatus, tick_time_ms: float, bus_stats) -> bytes:
        """s as CONTROLLER_STATUS, with tick_time_ms [ms] and the message counts of bus_stats."""
        count, channels, received, decode_errors = stats_fields(bus_stats)
        if channels != self.channels.strings:
            self.channels = wire.KnownStrings(channels)
        alip_x, alip_y, alip_L_x, alip_L_y = s.alip.tolist()
        # vectors are cut to their sizes, as lcm-gen cuts them (and fewer values raise, as there)
        middle = self._MIDDLE.pack(
            int(s.support_side), int(s.step_count), float(s.time_in_state), float(s.step_duration),
            alip_x, alip_y, alip_L_x, alip_L_y, *s.alip_predicted.tolist()[:4], *s.pendulum_base.tolist()[:3],
            *s.touchdown_desired.tolist()[:3], *s.swing_desired.tolist()[:3])
        tail = self._TAIL.pack(
            float(s.leg_length), float(s.leg_length_accel), *s.cop_desired.tolist()[:3],
            *s.cop_measured.tolist()[:3], *s.com.tolist()[:3], *s.v_com.tolist()[:3],
            *s.velocity_command.tolist()[:3], int(s.qp_status), int(s.qp_iterations), float(s.qp_solve_time_ms),
            float(tick_time_ms), count)
        string = wire.encode_string
        return b"".join((self.fingerprint, self._HEAD.pack(int(s.utime), int(s.tick)), string(s.state_source),
                         string(s.safety_state), string(s.message), string(s.fsm_state), middle,
                         string(s.leg_length_phase), tail, self.channels.block,
                         struct.pack(f">{2 * count}i", *received, *decode_errors)))
