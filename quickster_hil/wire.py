"""Fast LCM decoding of the 1 kHz messages, with the same results as lcm-gen's (encoding: wire_encode).

The generated lcmtypes code packs and unpacks field by field through a BytesIO (10-20 us a
message). Here a message's fixed parts are precompiled `struct` formats (big-endian, no padding:
one format for several fields gives the bytes the generated code writes field by field), and a
constant string array (the joint names, the estimator's filter state names, the bus channels) is
one block of bytes, compared or copied whole.

The decoders fall back to the generated decode for whatever does not fit the fast layout (other
joint names, a bad fingerprint, truncated data), so every result and every error is lcm-gen's own:
a malformed message still raises, and `Bus` counts and drops it. Trailing bytes after a message
are ignored, as the generated decoders ignore them.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from typing import Sequence


import lcmtypes

STRING_LENGTH = struct.Struct(">I")  # a string's byte count, its terminating NUL included


@lru_cache(maxsize=256)
def encode_string(text: str) -> bytes:
    """One LCM string: byte count + UTF-8 bytes + NUL (cached: the same few strings recur)."""
    encoded = text.encode("utf-8")
    return STRING_LENGTH.pack(len(encoded) + 1) + encoded + b"\0"


def string_block(strings: Sequence[str]) -> bytes:
    """An LCM string array as it is on the wire (without its size field)."""
    return b"".join(encode_string(s) for s in strings)


def blank(msg_type):
    """An instance of an lcmtypes class without its __init__ defaults (the caller sets every slot)."""
    return msg_type.__new__(msg_type)


class KnownStrings:
    """A string array and its wire bytes. Decoding `block` as `len(strings)` strings gives `strings`
    back, so a decoder that finds `block` where the array is has the generated decode's result."""

    def __init__(self, strings: Sequence[str] = ()):
        self.strings, self.block = list(strings), string_block(strings)


class FastDecoder:
    """`decode(data)` gives what `msg_type.decode(data)` gives. The fast path (`_decode_known`, a
    precompiled layout) is laid out for the strings (joint names, ...) of the last message the
    generated decoder decoded, at first for `joint_names`; any other data goes to the generated
    decoder, which raises on malformed data as ever."""

    msg_type: type

    def __init__(self, joint_names: Sequence[str] = ()):
        self.fingerprint = self.msg_type._get_packed_fingerprint()
        self._expect(KnownStrings(joint_names))

    def decode(self, data: bytes):
        msg = self._decode_known(data) if isinstance(data, bytes) and data.startswith(self.fingerprint) else None
        if msg is None:
            msg = self.msg_type.decode(data)  # raises on malformed data
            self._learn(msg)
        return msg

    def _learn(self, msg) -> None:
        self._expect(KnownStrings(msg.joint_name))

    def _expect(self, joint_names: KnownStrings) -> None:
        raise NotImplementedError

    def _decode_known(self, data: bytes):
        """The message, or None when the data does not have the expected layout."""
        raise NotImplementedError

    def _unpack(self, layout: struct.Struct, data: bytes, names_at: int) -> tuple | None:
        """layout's values after the fingerprint, or None if the data is too short for it or the
        joint count and name block at values[names_at:names_at + 2] are not the expected ones."""
        try:
            values = layout.unpack_from(data, 8)
        except struct.error:
            return None
        expected = (len(self.joint_names.strings), self.joint_names.block)
        return values if values[names_at:names_at + 2] == expected else None


class StateEstimateDecoder(FastDecoder):
    """`decode(data)` gives what `lcmtypes.state_estimate_t.decode(data)` gives. It is fast when the
    joint names, the filter state names and the innovation count are those of the last message the
    generated decoder decoded (the joint names: at first, `joint_names`): all that follows the
    status string is then one precompiled format."""

    msg_type = lcmtypes.state_estimate_t
    _HEAD = struct.Struct(">qbI")  # utime, valid, status byte count

    def _learn(self, msg) -> None:
        self._expect(KnownStrings(msg.joint_name), KnownStrings(msg.state_name), msg.num_innovations)

    def _expect(self, joint_names: KnownStrings, state_names: KnownStrings = KnownStrings(),
                num_innovations: int = 0) -> None:
        """Lay out the fast path for these joint and filter state names and this many innovations."""
        self.joint_names, self.state_names, self.num_innovations = joint_names, state_names, num_innovations
        n, s = len(self.joint_names.strings), len(state_names.strings)
        # base (13 d), num_joints, joint_name, q, qd, foot_contact, contact_probability,
        # foot_position_in_world, num_states, state_name, covariance_diagonal, tick_time_ms,
        # num_innovations, innovation
        self.body = struct.Struct(f">13di{len(self.joint_names.block)}s{2 * n}d2b2d6di"
                                  f"{len(state_names.block)}s{s}ddi{num_innovations}d")

    def _decode_known(self, data: bytes) -> lcmtypes.state_estimate_t | None:
        """The message, or None when it does not have the expected layout."""
        try:
            utime, valid, status_length = self._HEAD.unpack_from(data, 8)
            start = 8 + self._HEAD.size
            values = self.body.unpack_from(data, start + status_length)
        except struct.error:  # too short for the layout
            return None
        n, s = len(self.joint_names.strings), len(self.state_names.strings)
        feet = 15 + 2 * n  # index of foot_contact, after q and qd
        tail = feet + 12 + s  # index of tick_time_ms, after covariance_diagonal
        if (values[13], values[14], values[feet + 10], values[feet + 11], values[tail + 1]) != \
                (n, self.joint_names.block, s, self.state_names.block, self.num_innovations):
            return None
        msg = blank(self.msg_type)
        msg.utime, msg.valid = utime, bool(valid)
        msg.status = data[start:start + status_length][:-1].decode("utf-8", "replace")
        _set_base(msg, values, 0)
        msg.num_joints, msg.joint_name = n, list(self.joint_names.strings)
        msg.q, msg.qd = values[15:15 + n], values[15 + n:feet]
        msg.foot_contact = [bool(values[feet]), bool(values[feet + 1])]
        msg.contact_probability = values[feet + 2:feet + 4]
        msg.foot_position_in_world = [values[feet + 4:feet + 7], values[feet + 7:feet + 10]]
        msg.num_states, msg.state_name = s, list(self.state_names.strings)
        msg.covariance_diagonal = values[feet + 12:tail]
        msg.tick_time_ms, msg.num_innovations, msg.innovation = values[tail], values[tail + 1], values[tail + 2:]
        return msg


class SimTruthDecoder(FastDecoder):
    """`decode(data)` gives what `lcmtypes.sim_truth_t.decode(data)` gives. It is fast when the joint
    names are those of the last message the generated decoder decoded (at first, `joint_names`):
    what precedes and what follows the disturbance_body string are then one precompiled format each."""

    _TAIL = struct.Struct(">7d")  # disturbance force (3), torque (3), terrain_height_offset

    msg_type = lcmtypes.sim_truth_t

    def _expect(self, joint_names: KnownStrings) -> None:
        self.joint_names, n = joint_names, len(joint_names.strings)
        # utime, base (13 d), num_joints, joint_name, q, qd, com_position_in_world,
        # com_velocity_in_world, foot_contact, foot_position_in_world, disturbance_body byte count
        self.head = struct.Struct(f">q13di{len(joint_names.block)}s{2 * n}d3d3d2b6dI")

    def _decode_known(self, data: bytes) -> lcmtypes.sim_truth_t | None:
        """The message, or None when it does not have the expected layout."""
        try:
            values = self.head.unpack_from(data, 8)
            start = 8 + self.head.size
            tail = self._TAIL.unpack_from(data, start + values[-1])
        except struct.error:  # too short for the layout
            return None
        n = len(self.joint_names.strings)
        if (values[14], values[15]) != (n, self.joint_names.block):
            return None
        com = 16 + 2 * n  # index of com_position_in_world, after q and qd
        msg = blank(self.msg_type)
        msg.utime = values[0]
        _set_base(msg, values, 1)
        msg.num_joints, msg.joint_name = n, list(self.joint_names.strings)
        msg.q, msg.qd = values[16:16 + n], values[16 + n:com]
        msg.com_position_in_world, msg.com_velocity_in_world = values[com:com + 3], values[com + 3:com + 6]
        msg.foot_contact = [bool(values[com + 6]), bool(values[com + 7])]
        msg.foot_position_in_world = [values[com + 8:com + 11], values[com + 11:com + 14]]
        msg.disturbance_body = data[start:start + values[-1]][:-1].decode("utf-8", "replace")
        msg.disturbance_force_in_world, msg.disturbance_torque_in_world = tail[0:3], tail[3:6]
        msg.terrain_height_offset = tail[6]
        return msg


class RobotStateDecoder(FastDecoder):
    """`decode(data)` gives what `lcmtypes.robot_state_t.decode(data)` gives. It is fast when the
    joint names are those of the last message the generated decoder decoded (at first,
    `joint_names`): the whole message is then one precompiled format."""

    msg_type = lcmtypes.robot_state_t

    def _expect(self, joint_names: KnownStrings) -> None:
        self.joint_names, n = joint_names, len(joint_names.strings)
        # utime, num_joints, joint_name, q, qd, tau_measured, imu quat, gyro, accel, two wrenches
        self.body = struct.Struct(f">qi{len(joint_names.block)}s{3 * n}d4d3d3d6d6d")

    def _decode_known(self, data: bytes) -> lcmtypes.robot_state_t | None:
        values = self._unpack(self.body, data, 1)
        if values is None:
            return None
        n = len(self.joint_names.strings)
        i = 3 + 3 * n  # index of imu_quat_wxyz
        msg = blank(self.msg_type)
        msg.utime, msg.num_joints, msg.joint_name = values[0], n, list(self.joint_names.strings)
        msg.q, msg.qd, msg.tau_measured = values[3:3 + n], values[3 + n:3 + 2 * n], values[3 + 2 * n:i]
        msg.imu_quat_wxyz, msg.imu_gyro, msg.imu_accel = values[i:i + 4], values[i + 4:i + 7], values[i + 7:i + 10]
        msg.wrench_left_in_sole, msg.wrench_right_in_sole = values[i + 10:i + 16], values[i + 16:i + 22]
        return msg


class JointCommandDecoder(FastDecoder):
    """`decode(data)` gives what `lcmtypes.joint_command_t.decode(data)` gives. It is fast when the
    joint names are those of the last message the generated decoder decoded (at first,
    `joint_names`): the whole message is then one precompiled format."""

    msg_type = lcmtypes.joint_command_t

    def _expect(self, joint_names: KnownStrings) -> None:
        self.joint_names, n = joint_names, len(joint_names.strings)
        # utime, state_utime, mode, num_joints, joint_name, tau_ff, q_des, qd_des, kp, kd
        self.body = struct.Struct(f">qqbi{len(joint_names.block)}s{5 * n}d")

    def _decode_known(self, data: bytes) -> lcmtypes.joint_command_t | None:
        values = self._unpack(self.body, data, 3)
        if values is None:
            return None
        n = len(self.joint_names.strings)
        msg = blank(self.msg_type)
        msg.utime, msg.state_utime, msg.mode = values[0], values[1], values[2]
        msg.num_joints, msg.joint_name = n, list(self.joint_names.strings)
        msg.tau_ff, msg.q_des, msg.qd_des = values[5:5 + n], values[5 + n:5 + 2 * n], values[5 + 2 * n:5 + 3 * n]
        msg.kp, msg.kd = values[5 + 3 * n:5 + 4 * n], values[5 + 4 * n:5 + 5 * n]
        return msg


FAST_DECODERS = {d.msg_type: d for d in (StateEstimateDecoder, SimTruthDecoder, RobotStateDecoder, JointCommandDecoder)}


def decoder_for(msg_type):
    """A fresh `decode(data)` for msg_type: a fast decoder of this module, else the generated one."""
    fast = FAST_DECODERS.get(msg_type)
    return fast().decode if fast is not None else msg_type.decode


def _set_base(msg, values: tuple, i: int) -> None:
    """The floating-base fields of state_estimate_t and sim_truth_t from values[i:i + 13]."""
    msg.base_position_in_world, msg.base_quat_wxyz = values[i:i + 3], values[i + 3:i + 7]
    msg.base_velocity_in_world, msg.base_angular_velocity_in_base = values[i + 7:i + 10], values[i + 10:i + 13]
