"""quickster_hil.codec: for every LCM type of the project, the compiled codec gives lcm-gen's own
bytes, messages and errors, on random messages with awkward values, names, sizes and corruption,
and its fast path is the one that runs on a steady stream."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

import lcmtypes
from quickster_hil import codec as codec_module
from quickster_hil.codec import Codec
from quickster_hil.robot import load_robot

NAMES = list(load_robot().config.joint_names)
TYPES = [getattr(lcmtypes, n) for n in sorted(dir(lcmtypes)) if n.endswith("_t")]
NAN_PAYLOAD = struct.unpack(">d", bytes.fromhex("7ff8000000001234"))[0]
SPECIAL = (math.nan, -math.nan, NAN_PAYLOAD, math.inf, -math.inf, -0.0, 0.0, 5e-324, 1.7976931348623157e308, 1e5)
TEXTS = ("", "ok", "stale: no ROBOT_STATE for 250 ms", "ünïcødé ✓ 歩行", "a\0b", "x" * 300)
INTS = {"int8_t": (-128, 127), "int16_t": (-2 ** 15, 2 ** 15 - 1), "int32_t": (-2 ** 31, 2 ** 31 - 1),
        "int64_t": (-2 ** 63, 2 ** 63 - 1)}


def scalar(typename: str, rng, name: str = ""):
    if typename in ("double", "float"):
        return SPECIAL[rng.integers(len(SPECIAL))] if rng.random() < 0.2 else float(rng.normal() * 10.0 ** rng.integers(-8, 9))
    if typename == "boolean":
        return bool(rng.integers(2))
    if typename == "string":
        return TEXTS[rng.integers(len(TEXTS))]
    lo, hi = INTS[typename]
    return int(rng.choice([0, 1, -1, lo, hi, int(rng.integers(lo // 2, hi // 2))]))


def filled(msg_type, rng, sizes: dict | None = None, names: dict | None = None):
    """A message with every field random; num_* sizes and string arrays from `sizes`/`names`
    (the same layout again) where given."""
    msg, sizes, names = msg_type(), dict(sizes or {}), dict(names or {})
    for name, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
        if dims is None:
            value = scalar(typename, rng)
            if name.startswith("num_"):
                value = sizes.setdefault(name, len(NAMES) if name == "num_joints" else int(rng.integers(0, 6)))
            setattr(msg, name, value)
            continue
        shape = [sizes[d] if isinstance(d, str) else d for d in dims]
        if typename == "string":
            value = names.setdefault(name, NAMES[:shape[0]] if name == "joint_name" else
                                     [f"{name}{i}" for i in range(shape[0])])
        elif len(shape) == 1:
            value = [scalar(typename, rng) for _ in range(shape[0])]
        else:
            value = [[scalar(typename, rng) for _ in range(shape[1])] for _ in range(shape[0])]
        setattr(msg, name, value)
    return msg, sizes, names


def canonical(value):
    """A field value as nested (type, value) pairs, floats as their bits (NaN equals itself)."""
    if isinstance(value, (list, tuple)):
        return type(value).__name__, tuple(canonical(v) for v in value)
    if isinstance(value, float):
        return "float", struct.pack(">d", value)
    return type(value).__name__, value


def outcome(decode, data):
    """What decode(data) gives: the message's fields, or the exception's type."""
    try:
        msg = decode(data)
    except Exception as exc:  # noqa: BLE001 - the error is the result compared
        return type(exc)
    return {name: canonical(getattr(msg, name)) for name in msg.__slots__}


@pytest.mark.parametrize("msg_type", TYPES, ids=lambda t: t.__name__)
def test_encoding_is_lcm_gen_bytes_for_lists_tuples_and_arrays(msg_type):
    codec, rng = Codec(msg_type), np.random.default_rng(1)
    assert codec.fast
    for k in range(40):
        msg, _, _ = filled(msg_type, rng)
        assert codec.encode(msg) == msg.encode()
        for name, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
            if typename == "double" and dims is not None and len(dims) == 1:
                value = getattr(msg, name)
                setattr(msg, name, (np.array(value, dtype=float) if k % 2 else tuple(value)))
        assert codec.encode(msg) == msg.encode()


@pytest.mark.parametrize("msg_type", TYPES, ids=lambda t: t.__name__)
def test_decoding_gives_lcm_gen_messages_on_a_steady_stream_and_when_the_layout_changes(msg_type):
    codec, rng = Codec(msg_type), np.random.default_rng(2)
    for layout in range(6):
        sizes = names = None
        for _ in range(15):
            msg, sizes, names = filled(msg_type, rng, sizes, names)
            data = msg.encode()
            assert outcome(codec.decode, data) == outcome(msg_type.decode, data), layout


@pytest.mark.parametrize("msg_type", TYPES, ids=lambda t: t.__name__)
def test_corrupted_data_decodes_or_fails_as_lcm_gen_does(msg_type):
    codec, rng = Codec(msg_type), np.random.default_rng(3)
    msg, sizes, names = filled(msg_type, rng)
    codec.decode(msg.encode())  # the fast path knows this layout
    for _ in range(300):
        msg, sizes, names = filled(msg_type, rng, sizes, names)
        data = bytearray(msg.encode())
        kind = rng.integers(3)
        if kind == 0:
            data = data[:int(rng.integers(0, len(data)))]
        elif kind == 1:
            for i in rng.integers(0, len(data), size=int(rng.integers(1, 9))):
                data[i] = int(rng.integers(256))
        else:
            data += bytes(rng.integers(0, 256, size=int(rng.integers(1, 40)), dtype=np.uint8))
        data = bytes(data)
        assert outcome(codec.decode, data) == outcome(msg_type.decode, data)


def test_the_fast_path_runs_on_a_steady_stream(monkeypatch):
    codec, rng = Codec(lcmtypes.state_estimate_t), np.random.default_rng(4)
    msg, sizes, names = filled(lcmtypes.state_estimate_t, rng)
    codec.decode(msg.encode())
    calls = []
    real = lcmtypes.state_estimate_t.decode
    monkeypatch.setattr(lcmtypes.state_estimate_t, "decode", staticmethod(lambda d: calls.append(1) or real(d)))
    for _ in range(50):
        msg, sizes, names = filled(lcmtypes.state_estimate_t, rng, sizes, names)
        codec.decode(msg.encode())
    assert calls == []
    msg, _, _ = filled(lcmtypes.state_estimate_t, rng, {"num_joints": 3})  # another layout: generated once
    codec.decode(msg.encode())
    assert calls == [1]


def test_an_array_shorter_than_its_size_raises_as_lcm_gen_does():
    rng = np.random.default_rng(5)
    msg, _, _ = filled(lcmtypes.joint_command_t, rng)
    msg.tau_ff = msg.tau_ff[:-1]
    with pytest.raises(struct.error):
        msg.encode()
    with pytest.raises(struct.error):
        Codec(lcmtypes.joint_command_t).encode(msg)


def test_strings_are_encoded_once_and_cached():
    assert codec_module.encode_string("ok") is codec_module.encode_string("ok")
    assert codec_module.string_block(("a", "bc")) == b"\0\0\0\x02a\0\0\0\0\x03bc\0"
