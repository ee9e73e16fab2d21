"""quickster_hil.wire and wire_encode: the fast decoders give lcm-gen's messages and errors, the joint command
encoder lcm-gen's bytes, on random messages with awkward values, names, sizes and corruption."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

import lcmtypes
from quickster_hil import wire, wire_encode
from quickster_hil.robot import load_robot

NAMES = load_robot().config.joint_names
NAN_PAYLOAD = struct.unpack(">d", bytes.fromhex("7ff8000000001234"))[0]
SIGNALLING_NAN = struct.unpack(">d", bytes.fromhex("7ff0000000000001"))[0]
SPECIAL = (math.nan, -math.nan, NAN_PAYLOAD, SIGNALLING_NAN, math.inf, -math.inf, -0.0, 0.0, 5e-324, -1e-310,
           1.7976931348623157e308, -2.0 ** 60, 1e5, -1e5)
TEXTS = ("", "ok", "bias_init; slip:left nis=12", "stale: no ROBOT_STATE for 250 ms", "ünïcødé ✓ 歩行", "a\0b",
         "x" * 300)


def doubles(rng, size: int) -> list[float]:
    """Random floats over many magnitudes, a fifth of them special (NaN, ±inf, -0, subnormal, huge)."""
    values = (rng.normal(size=size) * 10.0 ** rng.integers(-8, 9, size=size)).tolist()
    return [SPECIAL[rng.integers(len(SPECIAL))] if rng.random() < 0.2 else v for v in values]


def text(rng) -> str:
    return TEXTS[rng.integers(len(TEXTS))] if rng.random() < 0.7 else "".join(
        chr(c) for c in rng.integers(32, 0x3000, size=rng.integers(0, 20)))


def int64(rng) -> int:
    return int(rng.choice([0, 1, -1, 2 ** 63 - 1, -2 ** 63, int(rng.integers(0, 10 ** 15))]))


def canonical(value):
    """A field value as nested (type, value) pairs, floats as their bits (NaN equals itself)."""
    if isinstance(value, (list, tuple)):
        return type(value).__name__, tuple(canonical(v) for v in value)
    if isinstance(value, float):
        return "float", struct.pack(">d", value)
    return type(value).__name__, value


def fields(msg) -> dict:
    return {name: canonical(getattr(msg, name)) for name in msg.__slots__}


def outcome(decode, data):
    """What decode(data) gives: the message's fields, or the exception's type and text."""
    try:
        return fields(decode(data))
    except Exception as exc:  # noqa: BLE001 - the error is the result compared
        return type(exc), str(exc)


def random_base(msg, rng) -> None:
    msg.base_position_in_world, msg.base_quat_wxyz = doubles(rng, 3), doubles(rng, 4)
    msg.base_velocity_in_world, msg.base_angular_velocity_in_base = doubles(rng, 3), doubles(rng, 3)
    msg.foot_contact = [bool(rng.integers(2)), bool(rng.integers(2))]
    msg.foot_position_in_world = [doubles(rng, 3), doubles(rng, 3)]


def random_joints(msg, rng, names) -> None:
    msg.num_joints, msg.joint_name = len(names), list(names)
    msg.q, msg.qd = doubles(rng, len(names)), doubles(rng, len(names))


def random_estimate(rng, names=NAMES, state_names=None, num_innovations=None) -> lcmtypes.state_estimate_t:
    msg = lcmtypes.state_estimate_t()
    msg.utime, msg.valid, msg.status = int64(rng), bool(rng.integers(2)), text(rng)
    random_base(msg, rng)
    random_joints(msg, rng, names)
    msg.contact_probability = doubles(rng, 2)
    if state_names is None:
        state_names = [text(rng) for _ in range(rng.integers(0, 16))]
    msg.num_states, msg.state_name = len(state_names), list(state_names)
    msg.covariance_diagonal, msg.tick_time_ms = doubles(rng, len(state_names)), doubles(rng, 1)[0]
    msg.num_innovations = int(rng.integers(0, 16)) if num_innovations is None else num_innovations
    msg.innovation = doubles(rng, msg.num_innovations)
    return msg


def random_truth(rng, names=NAMES) -> lcmtypes.sim_truth_t:
    msg = lcmtypes.sim_truth_t()
    msg.utime = int64(rng)
    random_base(msg, rng)
    random_joints(msg, rng, names)
    msg.com_position_in_world, msg.com_velocity_in_world = doubles(rng, 3), doubles(rng, 3)
    msg.disturbance_body = text(rng)
    msg.disturbance_force_in_world, msg.disturbance_torque_in_world = doubles(rng, 3), doubles(rng, 3)
    msg.terrain_height_offset = doubles(rng, 1)[0]
    return msg


def random_robot_state(rng, names=NAMES) -> lcmtypes.robot_state_t:
    msg = lcmtypes.robot_state_t()
    msg.utime, msg.num_joints, msg.joint_name = int64(rng), len(names), list(names)
    msg.q, msg.qd, msg.tau_measured = (doubles(rng, len(names)) for _ in range(3))
    msg.imu_quat_wxyz, msg.imu_gyro, msg.imu_accel = doubles(rng, 4), doubles(rng, 3), doubles(rng, 3)
    msg.wrench_left_in_sole, msg.wrench_right_in_sole = doubles(rng, 6), doubles(rng, 6)
    return msg


def random_command(rng, names=NAMES) -> lcmtypes.joint_command_t:
    msg = lcmtypes.joint_command_t()
    msg.utime, msg.state_utime = int64(rng), int64(rng)
    msg.mode = int(rng.choice([msg.MODE_TORQUE, msg.MODE_DAMPING, -128, 127]))
    msg.num_joints, msg.joint_name = len(names), list(names)
    msg.tau_ff, msg.q_des, msg.qd_des = doubles(rng, len(names)), doubles(rng, len(names)), doubles(rng, len(names))
    msg.kp, msg.kd = doubles(rng, len(names)), doubles(rng, len(names))
    return msg


DECODERS = {"state_estimate": (wire.StateEstimateDecoder, lcmtypes.state_estimate_t, random_estimate),
            "sim_truth": (wire.SimTruthDecoder, lcmtypes.sim_truth_t, random_truth),
            "robot_state": (wire.RobotStateDecoder, lcmtypes.robot_state_t, random_robot_state),
            "joint_command": (wire.JointCommandDecoder, lcmtypes.joint_command_t, random_command)}
OTHER_NAMES = {"reversed": NAMES[::-1], "renamed": ("hip",) + NAMES[1:], "one fewer": NAMES[:-1],
               "one more": NAMES + ("extra",), "none": (), "longer name": (NAMES[0] + "x",) + NAMES[1:]}


@pytest.mark.parametrize("kind", DECODERS)
def test_random_messages_decode_as_lcm_gen_decodes_them(kind):
    decoder_type, msg_type, random_msg = DECODERS[kind]
    decoder, rng = decoder_type(NAMES), np.random.default_rng(1)
    msg = random_msg(rng)
    for k in range(400):
        if kind == "state_estimate" and k % 3:  # mostly the layout of the previous estimate
            msg = random_estimate(rng, state_names=msg.state_name, num_innovations=msg.num_innovations)
        else:
            msg = random_msg(rng)
        data = msg.encode()
        assert fields(decoder.decode(data)) == fields(msg_type.decode(data))


def test_the_fast_path_runs_without_the_generated_decoder(monkeypatch):
    rng = np.random.default_rng(2)
    estimates = wire.StateEstimateDecoder(NAMES)
    first = random_estimate(rng)
    estimates.decode(first.encode())  # learns the filter's state names and innovation count
    same_layout = [random_estimate(rng, state_names=first.state_name, num_innovations=first.num_innovations)
                   for _ in range(20)]
    others = {kind: (DECODERS[kind][0](NAMES), [DECODERS[kind][2](rng) for _ in range(20)])
              for kind in ("sim_truth", "robot_state", "joint_command")}
    expected = [fields(m.decode(m.encode())) for m in same_layout] + \
        [fields(m.decode(m.encode())) for _, msgs in others.values() for m in msgs]

    def generated_decode(_data):
        raise AssertionError("the generated decoder ran")
    for _, msg_type, _ in DECODERS.values():
        monkeypatch.setattr(msg_type, "decode", generated_decode)
    got = [fields(estimates.decode(m.encode())) for m in same_layout] + \
        [fields(decoder.decode(m.encode())) for decoder, msgs in others.values() for m in msgs]
    assert got == expected


@pytest.mark.parametrize("kind", DECODERS)
def test_a_decoder_learns_the_joint_names_of_the_last_generated_decode(kind, monkeypatch):
    """Built without names (Bus.subscribe's default), the first message goes to the generated
    decoder and the next ones with its joint names take the fast path."""
    decoder_type, msg_type, random_msg = DECODERS[kind]
    rng = np.random.default_rng(8)
    decoder = decoder_type()
    for names in (NAMES, OTHER_NAMES["reversed"]):
        first = random_msg(rng, names=names)
        if kind == "state_estimate":
            msgs = [random_estimate(rng, names, first.state_name, first.num_innovations) for _ in range(5)]
        else:
            msgs = [random_msg(rng, names=names) for _ in range(5)]
        expected = [fields(m.decode(m.encode())) for m in msgs]
        generated, calls = msg_type.decode, []
        monkeypatch.setattr(msg_type, "decode", lambda d: calls.append(d) or generated(d))
        assert fields(decoder.decode(first.encode())) == fields(generated(first.encode()))
        assert [fields(decoder.decode(m.encode())) for m in msgs] == expected
        assert len(calls) == 1  # only the first
        monkeypatch.undo()


def test_the_bus_decodes_with_the_fast_decoders_by_default():
    for _, msg_type, _ in DECODERS.values():
        assert wire.decoder_for(msg_type).__self__.msg_type is msg_type
    assert wire.decoder_for(lcmtypes.heartbeat_t) == lcmtypes.heartbeat_t.decode


def test_sim_truth_encodes_to_the_bytes_of_lcm_gen():
    rng = np.random.default_rng(9)
    encoder = wire_encode.SimTruthEncoder(NAMES)
    for _ in range(300):
        msg = random_truth(rng)
        if rng.random() < 0.3:  # numpy values, as a sim could pass them
            msg.q, msg.base_quat_wxyz = np.array(msg.q), np.array(msg.base_quat_wxyz)
        assert encoder.encode(msg) == lcmtypes.sim_truth_t.encode(msg)


def test_sim_truth_encoding_of_other_joints_and_bad_fields_is_lcm_gen_s():
    rng = np.random.default_rng(10)
    for names in OTHER_NAMES.values():
        msg = random_truth(rng, names)
        assert wire_encode.SimTruthEncoder(NAMES).encode(msg) == msg.encode()
    encoder = wire_encode.SimTruthEncoder(NAMES)
    msg = random_truth(rng)
    msg.com_position_in_world = msg.com_position_in_world + [1.0]  # lcm-gen writes the first 3
    assert encoder.encode(msg) == msg.encode()
    for field, bad in (("utime", 2 ** 63), ("q", [0.0] * 28), ("terrain_height_offset", "x"),
                       ("disturbance_body", "\ud800"), ("foot_position_in_world", [[0.0] * 3])):
        msg = random_truth(rng)
        setattr(msg, field, bad)
        with pytest.raises(Exception) as generated:
            msg.encode()
        with pytest.raises(type(generated.value)):
            encoder.encode(msg)


@pytest.mark.parametrize("other", OTHER_NAMES)
@pytest.mark.parametrize("kind", DECODERS)
def test_other_joint_names_are_decoded_by_the_generated_decoder(kind, other, monkeypatch):
    decoder_type, msg_type, random_msg = DECODERS[kind]
    rng = np.random.default_rng(3)
    data = random_msg(rng, names=OTHER_NAMES[other]).encode()
    expected, calls = fields(msg_type.decode(data)), []
    generated = msg_type.decode
    monkeypatch.setattr(msg_type, "decode", lambda d: calls.append(d) or generated(d))
    assert fields(decoder_type(NAMES).decode(data)) == expected
    assert calls == [data]


@pytest.mark.parametrize("kind", DECODERS)
def test_truncated_corrupted_and_padded_data_give_what_lcm_gen_gives(kind):
    decoder_type, msg_type, random_msg = DECODERS[kind]
    rng = np.random.default_rng(4)
    decoder = decoder_type(NAMES)
    for k in range(6):
        data = random_msg(rng).encode()
        decoder.decode(data)  # the layout of this message is the expected one
        prefixes = [data[:size] for size in range(len(data))]  # every truncation, down to nothing
        corrupted = []
        for _ in range(300):
            b = bytearray(data)
            for i in rng.integers(0, len(b), size=rng.integers(1, 4)):
                b[i] = int(rng.integers(256))
            corrupted.append(bytes(b))
        padded = [data + bytes(rng.integers(0, 256, size=n).astype(np.uint8)) for n in (1, 8, 100)]
        for candidate in prefixes + corrupted + padded + [bytearray(data), memoryview(data)]:
            assert outcome(decoder.decode, candidate) == outcome(msg_type.decode, candidate)


@pytest.mark.parametrize("kind", DECODERS)
def test_malformed_data_raises(kind):
    decoder_type, msg_type, random_msg = DECODERS[kind]
    decoder, data = decoder_type(NAMES), random_msg(np.random.default_rng(5)).encode()
    with pytest.raises(ValueError, match="Decode error"):
        decoder.decode(b"\xff" + data[1:])  # bad fingerprint
    with pytest.raises(ValueError, match="Decode error"):
        other = lcmtypes.heartbeat_t if msg_type is lcmtypes.joint_command_t else lcmtypes.joint_command_t
        decoder.decode(other().encode())  # another type
    with pytest.raises(struct.error):
        decoder.decode(data[:-1])
    with pytest.raises(struct.error):
        decoder.decode(data[:8] + b"\x00" * 10)


def encode_fields(encoder: wire_encode.JointCommandEncoder, msg, as_array) -> bytes:
    return encoder.encode(msg.utime, msg.state_utime, msg.mode, *(as_array(getattr(msg, name))
                          for name in ("tau_ff", "q_des", "qd_des", "kp", "kd")))


@pytest.mark.parametrize("as_array", [np.array, list, tuple], ids=["ndarray", "list", "tuple"])
def test_joint_commands_encode_to_the_bytes_of_lcm_gen(as_array):
    encoder, rng = wire_encode.JointCommandEncoder(NAMES), np.random.default_rng(6)
    for _ in range(300):
        msg = random_command(rng)
        assert encode_fields(encoder, msg, as_array) == msg.encode()


def test_joint_commands_for_other_joints_and_bad_fields():
    rng = np.random.default_rng(7)
    for names in OTHER_NAMES.values():
        msg = random_command(rng, names)
        assert encode_fields(wire_encode.JointCommandEncoder(names), msg, np.array) == msg.encode()
    encoder, msg = wire_encode.JointCommandEncoder(NAMES), random_command(rng)
    with pytest.raises(ValueError, match=r"shape \(5, 28\), expected \(5, 29\)"):
        encoder.encode(0, 0, 0, *[np.zeros(28)] * 5)
    with pytest.raises(ValueError):
        encoder.encode(0, 0, 0, np.zeros(30), *[np.zeros(29)] * 4)
    for field, bad in (("mode", 200), ("utime", 2 ** 63), ("state_utime", 1.5)):
        setattr(msg, field, bad)
        with pytest.raises(struct.error):
            msg.encode()
        with pytest.raises(struct.error):
            encode_fields(encoder, msg, np.array)
        msg = random_command(rng)
