"""Message integrity: every type's header layout, sealing and CRC checks, replays, and the Bus
dropping each kind of bad message with its reason (an in-process LCM, no sockets)."""

from __future__ import annotations

import numpy as np
import pytest

import lcmtypes
from quickster_hil import channels, integrity
from quickster_hil.bus import Bus, MessageRejected
from quickster_hil.integrity import Reason, ReplayGuard, Sealer
from quickster_hil.streams import StreamGate

TYPES = [getattr(lcmtypes, n) for n in sorted(dir(lcmtypes)) if n.endswith("_t")]


@pytest.mark.parametrize("msg_type", TYPES, ids=lambda t: t.__name__)
def test_every_type_starts_with_the_header_and_ends_with_the_crc(msg_type):
    assert msg_type.__slots__[:3] == ["utime", "publisher_id", "seq"]
    assert msg_type.__typenames__[:3] == ["int64_t"] * 3
    assert msg_type.__slots__[-1] == "crc32" and msg_type.__typenames__[-1] == "int32_t"
    msg = msg_type()
    msg.utime = 123
    data = integrity.seal(msg.encode(), 0x1234, 7)
    assert integrity.header(data) == (123, 0x1234, 7)
    decoded = msg_type.decode(data)
    assert (decoded.publisher_id, decoded.seq) == (0x1234, 7)
    assert integrity.check(data, msg_type._get_packed_fingerprint()) == ""


def test_any_flipped_or_missing_byte_fails_the_crc():
    msg = lcmtypes.robot_state_t()
    msg.num_joints, msg.joint_name, msg.q, msg.qd, msg.tau_measured = 2, ["a", "b"], [1.0, 2.0], [0.0, 0.0], [0.0, 0.0]
    data = integrity.seal(msg.encode(), 99, 1)
    fingerprint = lcmtypes.robot_state_t._get_packed_fingerprint()
    rng = np.random.default_rng(0)
    for i in range(8, len(data)):  # every byte after the fingerprint, one bit each
        bad = bytearray(data)
        bad[i] ^= 1 << int(rng.integers(8))
        assert integrity.check(bytes(bad), fingerprint) == Reason.CRC, i
    assert integrity.check(data[:-1], fingerprint) == Reason.CRC
    assert integrity.check(data[:20], fingerprint) == Reason.MALFORMED
    assert integrity.check(b"\0" * 8 + data[8:], fingerprint) == Reason.MALFORMED


def test_our_publisher_ids_carry_the_pid():
    import os

    ids = {integrity.new_publisher_id() for _ in range(100)}
    assert len(ids) == 100 and all(i > 0 for i in ids)
    assert {integrity.pid_of(i) for i in ids} == {os.getpid()}


def test_a_seq_seen_or_older_is_a_replay_per_publisher():
    guard = ReplayGuard(capacity=2)
    assert guard.fresh(1, 1) and guard.fresh(1, 2) and not guard.fresh(1, 2) and not guard.fresh(1, 1)
    assert guard.fresh(2, 1) and guard.fresh(1, 3)
    assert guard.fresh(3, 5)  # publisher 2 falls out (capacity 2) and is new again
    assert guard.fresh(2, 1)


class LoopbackLcm:
    """lcm.LCM's subscribe/publish in one process: publish calls the handlers at once."""

    def __init__(self):
        self.handlers: dict[str, list] = {}

    def subscribe(self, channel, handler):
        self.handlers.setdefault(channel, []).append(handler)

        class Subscription:
            def set_queue_capacity(self, _n):
                pass
        return Subscription()

    def publish(self, channel, data):
        for handler in self.handlers.get(channel, []):
            handler(channel, data)


def walking(vx: float) -> lcmtypes.walking_command_t:
    msg = lcmtypes.walking_command_t()
    msg.walk, msg.vx = True, vx
    return msg


def refuse_fast(msg) -> None:
    if msg.vx > 3:
        raise MessageRejected("too fast")


def test_the_bus_drops_each_kind_of_bad_message_with_its_reason():
    lc = LoopbackLcm()
    bus, got = Bus("memq://", lc=lc, log_errors=False), []
    bus.subscribe(channels.WALKING_COMMAND, got.append, refuse_fast)
    sender = Sealer()
    good = sender.encode(channels.WALKING_COMMAND, walking(0.5))
    lc.publish(channels.WALKING_COMMAND, good)
    lc.publish(channels.WALKING_COMMAND, good)  # an exact replay
    flipped = bytearray(sender.encode(channels.WALKING_COMMAND, walking(0.6)))
    flipped[40] ^= 0x10
    lc.publish(channels.WALKING_COMMAND, bytes(flipped))
    lc.publish(channels.WALKING_COMMAND, good[:30])
    lc.publish(channels.WALKING_COMMAND, walking(0.7).encode())  # never sealed: CRC 0
    lc.publish(channels.WALKING_COMMAND, integrity.seal(walking(0.7).encode(), 0, 1))  # unsigned
    lc.publish(channels.WALKING_COMMAND, sender.encode(channels.WALKING_COMMAND, walking(9.0)))  # invalid
    lc.publish(channels.WALKING_COMMAND, sender.encode(channels.WALKING_COMMAND, walking(0.8)))
    stats = bus.stats[channels.WALKING_COMMAND]
    assert [m.vx for m in got] == [0.5, 0.8]
    assert dict(stats.rejected) == {Reason.REPLAY: 1, Reason.CRC: 2, Reason.MALFORMED: 1, Reason.UNSIGNED: 1,
                                    Reason.INVALID: 1}
    assert stats.received == 2 and stats.decode_errors == 5


def test_published_messages_are_sealed_and_numbered_per_channel():
    lc = LoopbackLcm()
    bus, seen = Bus("memq://", lc=lc), []
    lc.subscribe(channels.WALKING_COMMAND, lambda _c, d: seen.append(d))
    for vx in (0.1, 0.2):
        bus.publish(channels.WALKING_COMMAND, walking(vx))
    fingerprint = lcmtypes.walking_command_t._get_packed_fingerprint()
    assert [integrity.check(d, fingerprint) for d in seen] == ["", ""]
    assert [integrity.header(d)[1:] for d in seen] == [(bus.publisher_id, 1), (bus.publisher_id, 2)]


def test_a_gated_channel_hands_on_only_newer_states_of_its_stream():
    lc = LoopbackLcm()
    bus, got, repeats, others = Bus("memq://", lc=lc, log_errors=False), [], [], []
    bus.subscribe(channels.WALKING_COMMAND, got.append, gate=StreamGate(), on_repeat=repeats.append,
                  on_rejected=lambda reason, m: others.append(reason))
    ours, theirs = Sealer(), Sealer()

    def send(sealer, utime):
        msg = walking(0.1)
        msg.utime = utime
        lc.publish(channels.WALKING_COMMAND, sealer.encode(channels.WALKING_COMMAND, msg))
    for utime in (1000, 2000, 2000, 1500, 3000):
        send(ours, utime)
    send(theirs, 4000)
    assert [m.utime for m in got] == [1000, 2000, 3000]
    assert [m.utime for m in repeats] == [2000]
    assert others == [Reason.PENDING, Reason.FOREIGN]
