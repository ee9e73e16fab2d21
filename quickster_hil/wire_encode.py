"""Fast LCM encoding of JOINT_COMMAND and SIM_TRUTH, byte-identical to lcm-gen's.

The generated lcmtypes code packs field by field through a BytesIO. Here the fixed parts are
precompiled `struct` formats and the joint name array is one block of bytes packed once
(quickster_hil.wire explains the layout); SimTruthEncoder falls back to the generated encoder for
whatever does not fit, so its bytes and its errors are lcm-gen's own.
"""

from __future__ import annotations

import struct
from typing import Sequence

import numpy as np

import lcmtypes
from quickster_hil.wire import STRING_LENGTH, string_block


class JointCommandEncoder:
    """JOINT_COMMAND bytes for a fixed list of joints: the fingerprint and the joint name block are
    packed once, here; per message the header is packed with struct and the arrays with numpy."""

    _HEAD = struct.Struct(">qqbi")  # utime, state_utime, mode, num_joints

    def __init__(self, joint_names: Sequence[str]):
        self.joint_names = tuple(joint_names)
        self.num_joints = len(self.joint_names)
        self.fingerprint = lcmtypes.joint_command_t._get_packed_fingerprint()
        self.names_block = string_block(self.joint_names)

    def encode(self, utime: int, state_utime: int, mode: int, tau_ff, q_des, qd_des, kp, kd) -> bytes:
        """The bytes of the lcmtypes.joint_command_t with these fields and this encoder's joint names.

        utime, state_utime [us]; mode: MODE_TORQUE or MODE_DAMPING; tau_ff [N m], q_des [rad],
        qd_des [rad/s], kp [N m/rad], kd [N m s/rad]: num_joints values each, taken as float64."""
        arrays = np.array((tau_ff, q_des, qd_des, kp, kd), dtype=">f8")
        if arrays.shape != (5, self.num_joints):
            raise ValueError(f"joint command arrays of shape {arrays.shape}, expected (5, {self.num_joints})")
        head = self._HEAD.pack(utime, state_utime, mode, self.num_joints)
        return b"".join((self.fingerprint, head, self.names_block, arrays.tobytes()))


class SimTruthEncoder:
    """`encode(msg)` gives `msg.encode()` for a sim_truth_t. Fast when the joint names are this
    encoder's and every array has its declared length; otherwise (where the generated code slices
    or raises) and on any packing error the generated encoder runs, so bytes and errors are its own."""

    _TAIL = struct.Struct(">7d")  # disturbance force (3), torque (3), terrain_height_offset
    _SIZES = (("base_position_in_world", 3), ("base_quat_wxyz", 4), ("base_velocity_in_world", 3),
              ("base_angular_velocity_in_base", 3), ("com_position_in_world", 3), ("com_velocity_in_world", 3),
              ("foot_contact", 2), ("foot_position_in_world", 2), ("disturbance_force_in_world", 3),
              ("disturbance_torque_in_world", 3))

    def __init__(self, joint_names: Sequence[str]):
        self.joint_names = list(joint_names)
        self.fingerprint = lcmtypes.sim_truth_t._get_packed_fingerprint()
        self.names_block = string_block(self.joint_names)
        n = len(self.joint_names)
        # utime, base (13 d), num_joints, joint_name, q, qd, com position and velocity, foot_contact, feet
        self.head = struct.Struct(f">q13di{len(self.names_block)}s{2 * n}d3d3d2b6d")

    def encode(self, msg: lcmtypes.sim_truth_t) -> bytes:
        try:
            if self._fits(msg):
                return self._encode_known(msg)
        except (struct.error, TypeError, AttributeError, ValueError):
            pass
        return msg.encode()  # raises as the generated encoder raises

    def _encode_known(self, msg) -> bytes:
        left, right = msg.foot_position_in_world
        head = self.head.pack(msg.utime, *msg.base_position_in_world, *msg.base_quat_wxyz, *msg.base_velocity_in_world,
                              *msg.base_angular_velocity_in_base, msg.num_joints, self.names_block, *msg.q, *msg.qd,
                              *msg.com_position_in_world, *msg.com_velocity_in_world, *msg.foot_contact, *left, *right)
        body = msg.disturbance_body.encode("utf-8")
        tail = self._TAIL.pack(*msg.disturbance_force_in_world, *msg.disturbance_torque_in_world,
                               msg.terrain_height_offset)
        return b"".join((self.fingerprint, head, STRING_LENGTH.pack(len(body) + 1), body, b"\0", tail))

    def _fits(self, msg) -> bool:
        n = len(self.joint_names)
        return (msg.num_joints == n and msg.joint_name == self.joint_names and len(msg.q) == n
                and len(msg.qd) == n and all(len(getattr(msg, name)) == k for name, k in self._SIZES)
                and all(len(p) == 3 for p in msg.foot_position_in_world))
