"""Message integrity on the bus: who sent a message, in which order, and whether its bytes are
the ones that were sent.

Every LCM type of the project starts with `int64_t utime; int64_t publisher_id; int64_t seq;`
and ends with `int32_t crc32` (lcmtypes/*.lcm), so in the encoded bytes

    [0:8) fingerprint  [8:16) utime  [16:24) publisher_id  [24:32) seq  ...  [-4:) crc32

`seal` writes publisher_id, seq and the CRC-32 (zlib) of every byte before the CRC into an
encoded message; `check` tells a receiver whether the bytes are whole. A corrupted copy of a
real message (flipped bytes that still decode) or a truncated one fails the CRC; an exact replay
passes it but repeats a (publisher, seq) already seen (`ReplayGuard`).

publisher_id is any nonzero id unique to one publishing process. Ours hold the process id in
the high bits (`pid_of`), so a receiver can name the process that sent a message.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections import Counter, OrderedDict

HEADER = struct.Struct(">qqq")  # utime, publisher_id, seq
HEADER_OFFSET = 8  # after the fingerprint
IDS_OFFSET = 16  # publisher_id, seq
IDS = struct.Struct(">qq")
CRC = struct.Struct(">I")
MIN_SIZE = HEADER_OFFSET + HEADER.size + CRC.size
PID_SHIFT = 31


class Reason:
    """Why a message was dropped (the counters in heartbeats and summary.json)."""

    MALFORMED = "malformed"  # too short, unknown fingerprint, or not decodable
    CRC = "crc"  # its CRC-32 does not match its bytes: corrupted or truncated
    INVALID = "invalid"  # decodes, but a validator refused a value (sizes, NaN, ranges, limits)
    UNSIGNED = "unsigned"  # publisher_id 0: the sender did not identify itself
    REPLAY = "replay"  # a (publisher, seq) already seen, or older: a duplicate or out of order
    STALE = "stale"  # a state whose utime is not newer than the last one acted on
    REPEAT = "repeat"  # the same state again (a lockstep sim re-sending its tick): answered, not acted on
    FOREIGN = "foreign"  # another publisher than the stream's, while the stream's own is alive
    PENDING = "pending"  # part of a new stream (a restarted clock) not yet confirmed
    IMPLAUSIBLE = "implausible"  # a jump no joint can make in the time since the last state

    INTEGRITY = (MALFORMED, CRC, INVALID)  # the messages counted as `decode_errors`


def new_publisher_id() -> int:
    """A fresh id for this process: its pid in the high bits, 31 random bits below (nonzero)."""
    low = int.from_bytes(os.urandom(4), "big") & ((1 << PID_SHIFT) - 1)
    return ((os.getpid() & 0xFFFFFFFF) << PID_SHIFT) | low | 1


def pid_of(publisher_id: int) -> int:
    """The process id a publisher id of ours carries (meaningless for ids of other senders)."""
    return (publisher_id >> PID_SHIFT) & 0xFFFFFFFF


def describe_publisher(publisher_id: int, names: dict[int, str] | None = None) -> str:
    """'sim (pid 4242, publisher 0x…)' when the process is known from its heartbeat, else the pid."""
    known = (names or {}).get(publisher_id)
    who = known or f"pid {pid_of(publisher_id)}"
    return f"{who} (publisher {publisher_id:#x})"


def seal(data: bytes, publisher_id: int, seq: int) -> bytes:
    """`data` (an encoded message of ours) with publisher_id, seq and its CRC-32 filled in."""
    buf = bytearray(data)
    IDS.pack_into(buf, IDS_OFFSET, publisher_id, seq)
    CRC.pack_into(buf, len(buf) - CRC.size, zlib.crc32(memoryview(buf)[:-CRC.size]))
    return bytes(buf)


class Sealer:
    """Sealed bytes of the messages of one publisher: its id, and a seq per channel."""

    def __init__(self, publisher_id: int | None = None):
        self.publisher_id = publisher_id or new_publisher_id()
        self.seqs: Counter = Counter()

    def seal(self, channel: str, data: bytes) -> bytes:
        self.seqs[channel] += 1
        return seal(data, self.publisher_id, self.seqs[channel])

    def encode(self, channel: str, msg) -> bytes:
        """msg encoded (quickster_hil.codec) and sealed as the next message on `channel`."""
        from quickster_hil.codec import codec_for

        return self.seal(channel, codec_for(type(msg)).encode(msg))


def crc_ok(data: bytes) -> bool:
    return len(data) >= MIN_SIZE and zlib.crc32(memoryview(data)[:-CRC.size]) == CRC.unpack_from(data, len(data) - CRC.size)[0]


def check(data: bytes, fingerprint: bytes) -> str:
    """'' if the bytes are a whole message of this type, else the Reason they are not."""
    if len(data) < MIN_SIZE or data[:8] != fingerprint:
        return Reason.MALFORMED
    return "" if crc_ok(data) else Reason.CRC


def header(data: bytes) -> tuple[int, int, int]:
    """(utime, publisher_id, seq) of an encoded message of ours."""
    return HEADER.unpack_from(data, HEADER_OFFSET)


class ReplayGuard:
    """Per channel: the last seq seen from each publisher (the most recent `capacity` publishers).
    A message whose seq is not above its publisher's last one is a replay or out of order."""

    def __init__(self, capacity: int = 64):
        self.capacity = capacity
        self.last: OrderedDict[int, int] = OrderedDict()

    def fresh(self, publisher_id: int, seq: int) -> bool:
        last = self.last.get(publisher_id)
        if last is not None and seq <= last:
            return False
        self.last[publisher_id] = seq
        self.last.move_to_end(publisher_id)
        if len(self.last) > self.capacity:
            self.last.popitem(last=False)
        return True
