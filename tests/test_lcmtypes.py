"""LCM types: the committed Python matches a fresh lcm-gen run, and every type round-trips."""

import filecmp
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lcmtypes
from quickster_hil import channels

ROOT = Path(__file__).resolve().parents[1]


def test_generated_types_are_fresh(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "tools" / "gen_lcm.py"), "--out", str(tmp_path)], check=True)
    fresh = tmp_path / "lcmtypes"
    generated = sorted(p.name for p in fresh.glob("*.py"))
    committed = sorted(p.name for p in (ROOT / "lcmtypes").glob("*.py"))
    assert generated == committed
    _, mismatch, errors = filecmp.cmpfiles(fresh, ROOT / "lcmtypes", generated, shallow=False)
    assert not mismatch and not errors, f"stale generated LCM types: {mismatch + errors}; run tools/gen_lcm.py"


def fields(msg):
    """Field values with arrays as nested lists (decode returns tuples)."""
    def plain(v):
        return [plain(x) for x in v] if isinstance(v, (list, tuple)) else v
    return {name: plain(getattr(msg, name)) for name in msg.__slots__}


def random_scalar(typename, rng):
    if typename == "boolean":
        return bool(rng.integers(2))
    if typename.startswith("int"):
        return int(rng.integers(-100, 100))
    if typename == "string":
        return f"s{rng.integers(1000)}"
    return float(rng.normal())


def filled(msg_type, rng):
    """An instance with every field random, variable arrays sized by their num_* field."""
    msg = msg_type()
    sizes = {}
    for name, typename, dims in zip(msg.__slots__, msg.__typenames__, msg.__dimensions__):
        if dims is None:
            value = random_scalar(typename, rng)
            if name.startswith("num_"):
                value = int(rng.integers(0, 5))
                sizes[name] = value
            setattr(msg, name, value)
            continue
        shape = [sizes[d] if isinstance(d, str) else d for d in dims]
        setattr(msg, name, random_array(typename, shape, rng))
    return msg


def random_array(typename, shape, rng):
    if len(shape) == 1:
        return [random_scalar(typename, rng) for _ in range(shape[0])]
    return [random_array(typename, shape[1:], rng) for _ in range(shape[0])]


@pytest.mark.parametrize("channel", channels.ALL)
def test_round_trip(channel):
    msg_type = channels.TYPES[channel]
    rng = np.random.default_rng(0)
    for _ in range(20):
        msg = filled(msg_type, rng)
        decoded = msg_type.decode(msg.encode())
        assert fields(decoded) == fields(msg)


def test_every_message_starts_with_utime():
    for msg_type in channels.TYPES.values():
        assert msg_type.__slots__[0] == "utime"


def test_wrong_fingerprint_is_refused():
    data = lcmtypes.walking_command_t().encode()
    with pytest.raises(ValueError):
        lcmtypes.joint_command_t.decode(data)
