"""Malformed JOINT_COMMAND payloads, every one of which the sim must count and drop: structural
ones, and semantic ones sealed with a valid CRC by a publisher of their own (a buggy sender)."""

from __future__ import annotations

import math

import numpy as np

from helpers.pd_responder import make_command
from quickster_hil.integrity import Sealer

SENDER = Sealer()

KINDS = ("random_bytes", "truncated", "wrong_fingerprint", "wrong_joint_count", "nan", "inf",
         "wrong_names", "absurd_torque", "negative_gain", "bad_mode")
ARRAYS = ("tau_ff", "q_des", "qd_des", "kp", "kd")


def malformed(kind: str, names, posture, state_utime: int, rng: np.random.Generator) -> bytes:
    """One bad message of `kind` answering `state_utime` (so it would be applied if accepted)."""
    cmd = make_command(names, posture, 300.0, 10.0)
    cmd.utime = cmd.state_utime = state_utime
    if kind == "random_bytes":
        return rng.bytes(int(rng.integers(0, 3000)))
    good = SENDER.encode("JOINT_COMMAND", cmd)
    if kind == "truncated":
        return good[:int(rng.integers(0, len(good)))]
    if kind == "wrong_fingerprint":
        return bytes(rng.bytes(8)) + good[8:]
    if kind == "wrong_joint_count":
        keep = int(rng.integers(0, len(names)))
        cmd.num_joints, cmd.joint_name = keep, list(names[:keep])
        for field in ARRAYS:
            setattr(cmd, field, list(getattr(cmd, field))[:keep])
    elif kind in ("nan", "inf"):
        field = ARRAYS[int(rng.integers(0, len(ARRAYS)))]
        values = list(getattr(cmd, field))
        values[int(rng.integers(0, len(names)))] = math.nan if kind == "nan" else -math.inf
        setattr(cmd, field, values)
    elif kind == "wrong_names":
        i, j = rng.choice(len(names), 2, replace=False)
        cmd.joint_name[i], cmd.joint_name[j] = cmd.joint_name[j], cmd.joint_name[i]
    elif kind == "absurd_torque":
        cmd.tau_ff[int(rng.integers(0, len(names)))] = 1e7
    elif kind == "negative_gain":
        cmd.kd[int(rng.integers(0, len(names)))] = -1.0
    elif kind == "bad_mode":
        cmd.mode = 7
    return SENDER.encode("JOINT_COMMAND", cmd)
