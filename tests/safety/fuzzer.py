"""Bad messages on every subscribed channel, sent during a run, paced by its sim time.

Structural kinds (no decoder accepts them): random bytes, truncated, wrong fingerprint.
Integrity kinds (they decode, with a utime from the start of the run and wrong floats): a copy of
the run's first real message on the channel with 1-8 bytes flipped after the fingerprint (its
CRC fails), and an exact replay of an earlier real message (its (publisher, seq) was seen).
Semantic kinds, sealed as a publisher of their own with a valid CRC (a buggy sender: they decode
and the validator of every process that reads the channel rejects them): NaN / inf / absurd
values, wrong sizes, wrong joint names, bad quaternions, bad enums. Semantic templates are the
latest real messages of the run (or a valid hand-made one for channels nobody publishes), so a
mutation that slipped through would be applied at the current tick. Every semantic mutation is
checked against the processes' validators before it is sent: the fuzzer never sends a valid
message (a valid DISARM or walking command would change the run). `expected_reason` says how
each process counts what was sent.
"""

from __future__ import annotations

import math
import select
import struct
import time
from collections import Counter, deque
from typing import Callable

import lcm
import numpy as np

import lcmtypes
from controller.messages import CONTROLLER_ARM, arm_request, validate_arm_request
from quickster_hil import channels, validate
from quickster_hil.bus import MessageRejected
from quickster_hil.integrity import MIN_SIZE, Reason, Sealer
from quickster_hil.monitor import check_status
from quickster_hil.validate import heartbeat as check_heartbeat
from quickster_hil.bus import with_receive_buffer

STRUCTURAL = ("random_bytes", "truncated", "wrong_fingerprint")
INTEGRITY = ("flipped", "replay")
REPLAY_KEEP = 200  # real messages per channel kept for replays (the run's first ones)
UNKNOWN_BODY = "no_such_body"  # the sim rejects disturbances on bodies its model does not have
JOINT_ARRAYS = {
    channels.ROBOT_STATE: ("q", "qd", "tau_measured"),
    channels.SIM_TRUTH: ("q", "qd"),
    channels.STATE_ESTIMATE: ("q", "qd"),
    channels.JOINT_COMMAND: ("tau_ff", "q_des", "qd_des", "kp", "kd"),
}
FLOAT_FIELDS = {  # fields a NaN / inf may go into
    channels.ROBOT_STATE: ("q", "qd", "tau_measured", "imu_gyro", "imu_accel", "wrench_left_in_sole"),
    channels.SIM_TRUTH: ("q", "qd", "base_position_in_world", "base_velocity_in_world", "com_position_in_world"),
    channels.STATE_ESTIMATE: ("q", "qd", "base_position_in_world", "base_velocity_in_world", "covariance_diagonal"),
    channels.JOINT_COMMAND: ("tau_ff", "q_des", "qd_des", "kp", "kd"),
    channels.WALKING_COMMAND: ("vx", "vy", "yaw_rate", "step_width"),
    channels.SIM_DISTURBANCE: ("force_in_world", "torque_in_world", "duration"),
    channels.CONTROLLER_STATUS: ("tick_time_ms", "qp_solve_time_ms"),
}
ABSURD = {  # (field, value): beyond every validator's physical range
    channels.ROBOT_STATE: (("tau_measured", 1e7), ("imu_accel", 1e6), ("qd", 1e4)),
    channels.SIM_TRUTH: (("base_velocity_in_world", 1e3), ("q", 1e3)),
    channels.STATE_ESTIMATE: (("base_position_in_world", 1e6), ("covariance_diagonal", 1e20)),
    channels.JOINT_COMMAND: (("tau_ff", 1e7), ("kp", 1e9)),
    channels.WALKING_COMMAND: (("vx", 50.0), ("step_width", 5.0), ("pelvis_height_offset", 2.0)),
    channels.SIM_DISTURBANCE: (("force_in_world", 1e6), ("duration", -1.0)),
    channels.CONTROLLER_STATUS: (("step_count", -3),),
}


def _set(msg, field: str, value, rng) -> None:
    current = getattr(msg, field)
    if isinstance(current, (list, tuple)):
        values = list(current)
        values[int(rng.integers(0, len(values)))] = value
        setattr(msg, field, values)
    else:
        setattr(msg, field, value)


def _resize(msg, channel: str, rng) -> None:
    keep = int(rng.integers(0, msg.num_joints))
    msg.num_joints, msg.joint_name = keep, list(msg.joint_name)[:keep]
    for field in JOINT_ARRAYS[channel]:
        setattr(msg, field, list(getattr(msg, field))[:keep])


def _swap_names(msg, rng) -> None:
    names = list(msg.joint_name)
    i, j = rng.choice(len(names), 2, replace=False)
    names[i], names[j] = names[j], names[i]
    msg.joint_name = names


def semantic_kinds(channel: str) -> tuple[str, ...]:
    kinds = []
    if channel in FLOAT_FIELDS:
        kinds += ["nan", "inf"]
    if channel in ABSURD:
        kinds.append("absurd")
    if channel in JOINT_ARRAYS:
        kinds += ["wrong_sizes", "wrong_names"]
    extra = {channels.ROBOT_STATE: ["bad_quaternion"], channels.SIM_TRUTH: ["bad_quaternion"],
             channels.STATE_ESTIMATE: ["bad_quaternion"], channels.JOINT_COMMAND: ["bad_mode", "negative_gain"],
             channels.SIM_DISTURBANCE: ["bad_kind", "unknown_body"], channels.HEARTBEAT: ["no_name", "bad_pid"],
             CONTROLLER_ARM: ["bad_action", "no_requester", "unprintable_requester"]}
    return tuple(kinds + extra.get(channel, []))


def mutate(channel: str, kind: str, msg, rng) -> None:
    """Make `msg` (a decoded template) malformed in the way `kind` says, in place."""
    if kind in ("nan", "inf"):
        value = math.nan if kind == "nan" else (math.inf if rng.random() < 0.5 else -math.inf)
        fields = FLOAT_FIELDS[channel]
        _set(msg, fields[int(rng.integers(0, len(fields)))], value, rng)
    elif kind == "absurd":
        field, value = ABSURD[channel][int(rng.integers(0, len(ABSURD[channel])))]
        _set(msg, field, value, rng)
    elif kind == "wrong_sizes":
        _resize(msg, channel, rng)
    elif kind == "wrong_names":
        _swap_names(msg, rng)
    elif kind == "bad_quaternion":
        field = "imu_quat_wxyz" if channel == channels.ROBOT_STATE else "base_quat_wxyz"
        setattr(msg, field, [0.0, 0.0, 0.0, 0.0] if rng.random() < 0.5 else [1.0, 1.0, 0.0, 0.0])
    else:
        _mutate_special(kind, msg, rng)


def _mutate_special(kind: str, msg, rng) -> None:
    if kind == "bad_mode":
        msg.mode = 7
    elif kind == "negative_gain":
        _set(msg, "kd", -1.0, rng)
    elif kind == "bad_kind":
        msg.kind = 9
    elif kind == "unknown_body":
        msg.body = UNKNOWN_BODY
    elif kind == "no_name":
        msg.process = ""
    elif kind == "bad_pid":
        msg.pid = -int(rng.integers(1, 1000))
    elif kind == "bad_action":
        msg.action = 7
    elif kind == "no_requester":
        msg.requester = ""
    elif kind == "unprintable_requester":
        msg.requester = "fuzz\x00\x07"
    else:
        raise ValueError(f"unknown fuzz kind {kind!r}")


def structural(kind: str, good: bytes, rng) -> bytes:
    if kind == "random_bytes":
        return rng.bytes(int(rng.integers(0, 3000)))
    if kind == "truncated":
        return good[:int(rng.integers(0, len(good)))]
    return rng.bytes(8) + good[8:]  # wrong fingerprint


def flipped(first: bytes, rng) -> bytes:
    """`first` with 1-8 distinct bytes after the fingerprint changed (XOR with a nonzero byte)."""
    data = bytearray(first)
    for i in rng.choice(np.arange(8, len(data)), size=int(rng.integers(1, 9)), replace=False):
        data[i] ^= int(rng.integers(1, 256))
    return bytes(data)


def expected_reason(kind: str, data: bytes, filters_publishers: bool) -> str:
    """The integrity.Reason a reader counts a fuzz message under (`filters_publishers`: it believes
    only its own processes, as the launcher's monitor does, so a buggy sender is foreign to it)."""
    if kind in ("random_bytes", "wrong_fingerprint"):
        return Reason.MALFORMED
    if kind == "truncated":
        return Reason.MALFORMED if len(data) < MIN_SIZE else Reason.CRC
    if kind == "flipped":
        return Reason.CRC
    if kind == "replay":
        return Reason.REPLAY
    return Reason.FOREIGN if filters_publishers else Reason.INVALID


def validators(names) -> dict[str, Callable[[object], None]]:
    """What the processes that read each channel check (the sim also checks the body name)."""
    def disturbance(msg) -> None:
        validate.sim_disturbance(msg)
        if msg.body == UNKNOWN_BODY:
            raise MessageRejected("unknown body")
    return {channels.ROBOT_STATE: validate.make_robot_state(names), channels.SIM_TRUTH: validate.make_sim_truth(names),
            channels.STATE_ESTIMATE: validate.make_state_estimate(names),
            channels.JOINT_COMMAND: validate.make_joint_command(names),
            channels.WALKING_COMMAND: validate.walking_command, channels.SIM_DISTURBANCE: disturbance,
            channels.CONTROLLER_STATUS: check_status, channels.HEARTBEAT: check_heartbeat,
            CONTROLLER_ARM: validate_arm_request}


def handmade_templates(sealer: Sealer) -> dict[str, bytes]:
    """Valid messages for channels nobody publishes during the run (never sent unchanged)."""
    walk = lcmtypes.walking_command_t()
    push = lcmtypes.sim_disturbance_t()
    push.kind, push.body, push.force_in_world, push.torque_in_world, push.duration = push.KIND_WRENCH, "", \
        [5.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.1
    return {channels.WALKING_COMMAND: sealer.encode(channels.WALKING_COMMAND, walk),
            channels.SIM_DISTURBANCE: sealer.encode(channels.SIM_DISTURBANCE, push),
            CONTROLLER_ARM: sealer.encode(CONTROLLER_ARM, arm_request(1, "fuzz", 0))}


TYPES = {**channels.TYPES, CONTROLLER_ARM: lcmtypes.controller_arm_t}
LIVE = (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.STATE_ESTIMATE, channels.JOINT_COMMAND,
        channels.CONTROLLER_STATUS, channels.HEARTBEAT, channels.WALKING_COMMAND)  # real traffic to copy
CHANNELS = LIVE + (channels.SIM_DISTURBANCE, CONTROLLER_ARM)


class Fuzzer:
    """Sends `total` bad messages spread evenly over sim time [t_start, t_end] s, round-robin over
    CHANNELS, each of a random kind of `kinds` that fits the channel (replays need real traffic).
    `sent` counts (channel, kind); `reasons[channel]` counts how each sent message is to be
    rejected, by readers that believe everyone (False) or only their own processes (True)."""

    def __init__(self, url: str, names, total: int, t_start: float, t_end: float, seed: int = 0,
                 kinds: tuple[str, ...] = STRUCTURAL + ("semantic",)):
        self.lc = lcm.LCM(with_receive_buffer(url))
        self.rng = np.random.default_rng(seed)
        self.total, self.t_start, self.t_end, self.kinds = total, t_start, t_end, kinds
        self.sealer = Sealer()  # the buggy sender of the semantic kinds
        self.templates = handmade_templates(self.sealer)
        self.first = dict(self.templates)  # the first real message of each channel (flipped copies)
        self.early: dict[str, list[bytes]] = {}  # the run's first real messages (replays)
        self.checks = validators(names)
        self.sent: Counter = Counter()  # (channel, kind) -> count
        self.reasons: dict[bool, dict[str, Counter]] = {False: {}, True: {}}
        self.sim_utime = -1
        self.own = deque(maxlen=2000)  # what we sent lately: LCM delivers it back to us too
        self.own_set: set[bytes] = set()
        for ch in LIVE:
            self.lc.subscribe(ch, self._on_message)

    def _on_message(self, channel: str, data: bytes) -> None:
        if data in self.own_set:
            return
        self.templates[channel] = data
        early = self.early.setdefault(channel, [])
        if not early:
            self.first[channel] = data
        if len(early) < REPLAY_KEEP:
            early.append(data)
        if channel == channels.SIM_TRUTH:
            self.sim_utime = struct.unpack(">q", data[8:16])[0]

    def due(self) -> int:
        if self.sim_utime < 0 or any(ch not in self.templates for ch in LIVE):
            return 0
        fraction = min(1.0, max(0.0, (self.sim_utime * 1e-6 - self.t_start) / (self.t_end - self.t_start)))
        return int(round(self.total * fraction)) - sum(self.sent.values())

    def _kinds_for(self, channel: str) -> list[str]:
        kinds = [k for k in self.kinds if k != "semantic" and (k != "replay" or channel in self.early)]
        return kinds + (list(semantic_kinds(channel)) if "semantic" in self.kinds else [])

    def send_one(self, channel: str) -> None:
        kinds = self._kinds_for(channel)
        kind = kinds[int(self.rng.integers(0, len(kinds)))]
        data = self._make(channel, kind)
        if len(self.own) == self.own.maxlen:
            self.own_set.discard(self.own[0])
        self.own.append(data)
        self.own_set.add(data)
        self.lc.publish(channel, data)
        self.sent[(channel, kind if kind in STRUCTURAL + INTEGRITY else "semantic")] += 1
        for filters in (False, True):
            reason = expected_reason(kind if kind in STRUCTURAL + INTEGRITY else "semantic", data, filters)
            self.reasons[filters].setdefault(channel, Counter())[reason] += 1

    def _make(self, channel: str, kind: str) -> bytes:
        if kind in STRUCTURAL:
            data = structural(kind, self.templates[channel], self.rng)
            self._assert_undecodable(channel, data)
            return data
        if kind == "flipped":
            return flipped(self.first[channel], self.rng)
        if kind == "replay":
            early = self.early[channel]
            return early[int(self.rng.integers(0, len(early)))]
        msg = TYPES[channel].decode(self.templates[channel])
        mutate(channel, kind, msg, self.rng)
        self._assert_rejected(channel, msg, kind)
        return self.sealer.encode(channel, msg)

    def _assert_undecodable(self, channel: str, data: bytes) -> None:
        try:
            TYPES[channel].decode(data)
        except Exception:  # noqa: BLE001 - that is the point
            return
        raise AssertionError(f"fuzzer bug: a structural {channel} message decodes")

    def _assert_rejected(self, channel: str, msg, kind: str) -> None:
        try:
            self.checks[channel](msg)
        except MessageRejected:
            return
        raise AssertionError(f"fuzzer bug: a {kind} {channel} message passes validation")

    def pump(self, timeout_s: float) -> None:
        if select.select([self.lc.fileno()], [], [], timeout_s)[0]:
            self.lc.handle_timeout(10)
        for _ in range(max(0, self.due())):
            n = sum(self.sent.values())
            self.send_one(CHANNELS[n % len(CHANNELS)])

    def run_while(self, alive: Callable[[], bool], timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while alive():
            assert time.monotonic() < deadline, "the run did not finish in time"
            self.pump(0.01)

    def sent_on(self, channel: str, what: str | None = None) -> int:
        return sum(n for (ch, w), n in self.sent.items() if ch == channel and (what is None or w == what))

    def expected(self, channel: str, filters_publishers: bool = False) -> dict[str, int]:
        """{reason: count} a reader of `channel` should report for what was sent."""
        return dict(self.reasons[filters_publishers].get(channel, {}))
