"""LCM bus helpers shared by every node: seal, check, decode, validate, gate, count, and wait
with deadlines.

Every message sent carries this bus's publisher id, a per-channel sequence number and a CRC-32
(quickster_hil.integrity). A received message that is malformed, corrupted, unsigned, invalid
(its validator), a replay, or not of the consumer's state stream (quickster_hil.streams) is
counted per channel and reason and dropped; the handler only ever sees good messages. Counts
feed CONTROLLER_STATUS, heartbeats and summary.json.
"""

from __future__ import annotations

import os
import select
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from collections import Counter

import lcm

import lcmtypes
from quickster_hil import channels, integrity
from quickster_hil.codec import Codec, codec_for
from quickster_hil.integrity import Reason, ReplayGuard, Sealer
from quickster_hil.streams import ACCEPT, StreamGate
from quickster_hil.lcm_url import DEFAULT_URL, URL_ENV, default_url, url_with_port  # noqa: F401 (re-exported)

# LCM drops messages silently when a reader lags: its per-subscription queue holds 30 messages by
# default and the socket buffer ~212 kB (~140 messages of the whole bus). Measured: a burst of
# 2000 x 1.5 kB messages arrives whole only with both raised (30 / 650 / 1750 of 2000 otherwise).
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024  # this machine's rmem_max; a local socket option only
QUEUE_CAPACITY = 10_000  # messages per subscription: 10 s of a 1 kHz channel


class MessageRejected(ValueError):
    """A decoded message is not acceptable (raised by validators)."""


class BusTimeout(TimeoutError):
    """A wait on the bus passed its deadline."""


def with_receive_buffer(url: str, size: int = RECEIVE_BUFFER_BYTES) -> str:
    """The same LCM URL with a larger socket receive buffer (unless it sets one already)."""
    if "recv_buf_size=" in url or not url.startswith("udpm://"):
        return url
    return f"{url}{'&' if '?' in url else '?'}recv_buf_size={size}"


@dataclass
class ChannelStats:
    received: int = 0  # good messages handed to the handler
    rejected: Counter = field(default_factory=Counter)  # integrity.Reason -> messages dropped
    last_error: str = ""
    last_receive_wall: float = 0.0  # time.monotonic() of the last good message
    last_arrival_perf: float = 0.0  # time.perf_counter() when the last message (good or bad) arrived

    @property
    def decode_errors(self) -> int:
        """Dropped as malformed, corrupted, invalid or unsigned (summary.json `decode_errors`)."""
        return sum(self.rejected[r] for r in (*Reason.INTEGRITY, Reason.UNSIGNED))


@dataclass
class Subscription:
    """What Bus.subscribe wires for one channel (see there)."""

    channel: str
    handler: Callable[[Any], None]
    codec: Codec
    validate: Callable[[Any], None] | None
    gate: StreamGate | None
    on_repeat: Callable[[Any], None] | None
    on_rejected: Callable[[str, Any], None] | None
    plausible: Callable[[Any, Any], str] | None
    utime_of: Callable[[Any], int] | None
    publishers: Callable[[int], bool] | None
    stats: ChannelStats
    replays: ReplayGuard = field(default_factory=ReplayGuard)
    last_accepted: Any = None


@dataclass
class Bus:
    """One LCM instance, this publisher's id and sequence numbers, and per-channel statistics."""

    url: str = field(default_factory=default_url)
    lc: Any = None
    stats: dict[str, ChannelStats] = field(default_factory=dict)
    log_errors: bool | Callable[[str, str], None] = True  # or where to report: (kind, text)
    sealer: Sealer = field(default_factory=Sealer)  # this bus's publisher id and seq per channel

    def __post_init__(self) -> None:
        if self.lc is None:
            url = with_receive_buffer(self.url)
            try:
                self.lc = lcm.LCM(url)
            except RuntimeError as exc:  # lcm raises "Couldn't create LCM"
                raise OSError(f"LCM could not open {url}: {exc}") from exc

    def subscribe(self, channel: str, handler: Callable[[Any], None],
                  validate: Callable[[Any], None] | None = None, msg_type=None,
                  gate: StreamGate | None = None, on_repeat: Callable[[Any], None] | None = None,
                  on_rejected: Callable[[str, Any], None] | None = None,
                  plausible: Callable[[Any, Any], str] | None = None,
                  utime_of: Callable[[Any], int] | None = None,
                  publishers: Callable[[int], bool] | None = None):
        """Call handler(msg) for each good message on `channel` (type from channels.TYPES).

        In order, a message is dropped and counted by Reason when it is malformed or fails its
        CRC, is unsigned (publisher_id 0), fails `validate` (which raises MessageRejected), or
        repeats a (publisher, seq) already seen, or comes from a publisher `publishers(id)` refuses.
        With a StreamGate, only the states of its stream reach the handler: a repeated utime goes
        to `on_repeat`, any other refusal to `on_rejected(reason, msg)` (if given), and
        `plausible(last, msg)` may refuse a state against the last one accepted ('' = fine).
        `utime_of(msg)` is the clock the gate orders by (default: msg.utime)."""
        msg_type = msg_type or channels.TYPES[channel]
        stats = self.stats.setdefault(channel, ChannelStats())
        sub = Subscription(channel, handler, codec_for(msg_type), validate, gate, on_repeat, on_rejected,
                           plausible, utime_of, publishers, stats)
        subscription = self.lc.subscribe(channel, lambda _ch, data: self._receive(sub, data))
        subscription.set_queue_capacity(QUEUE_CAPACITY)
        return subscription

    def _receive(self, sub: Subscription, data: bytes) -> None:
        stats = sub.stats
        stats.last_arrival_perf = time.perf_counter()
        reason = integrity.check(data, sub.codec.fingerprint)
        if reason:
            return self._reject(sub, reason, "bytes do not match their CRC-32" if reason == Reason.CRC
                                else "too short or wrong fingerprint")
        _, publisher_id, seq = integrity.header(data)
        if publisher_id == 0:
            return self._reject(sub, Reason.UNSIGNED, "publisher_id is 0")
        if sub.publishers is not None and not sub.publishers(publisher_id):
            sub.stats.rejected[Reason.FOREIGN] += 1
            return None
        try:
            msg = sub.codec.decode(data)
        except Exception as exc:  # noqa: BLE001 - any decode failure is a bad message
            return self._reject(sub, Reason.MALFORMED, f"{type(exc).__name__}: {exc}")
        if sub.validate is not None:
            try:
                sub.validate(msg)
            except Exception as exc:  # noqa: BLE001 - a validator refusing (or failing on) a value
                return self._reject(sub, Reason.INVALID, f"{type(exc).__name__}: {exc}")
        if not sub.replays.fresh(publisher_id, seq):
            return self._reject(sub, Reason.REPLAY, f"seq {seq} of publisher {publisher_id:#x} already seen")
        if sub.gate is not None and not self._through_gate(sub, msg, publisher_id):
            return
        stats.received += 1
        stats.last_receive_wall = time.monotonic()
        sub.handler(msg)

    def _through_gate(self, sub: Subscription, msg, publisher_id: int) -> bool:
        utime = sub.utime_of(msg) if sub.utime_of else msg.utime
        if sub.plausible is not None and sub.last_accepted is not None and publisher_id == sub.gate.publisher_id \
                and utime > sub.gate.utime:
            why = sub.plausible(sub.last_accepted, msg)
            if why:
                self._reject(sub, Reason.IMPLAUSIBLE, why)
                return False
        verdict = sub.gate.offer(publisher_id, utime, time.monotonic())
        if verdict == ACCEPT:
            sub.last_accepted = msg
            return True
        sub.stats.rejected[verdict] += 1
        if verdict == Reason.REPEAT:
            if sub.on_repeat is not None:
                sub.on_repeat(msg)
        elif sub.on_rejected is not None:
            sub.on_rejected(verdict, msg)
        return False

    def _reject(self, sub: Subscription, reason: str, detail: str) -> None:
        stats = sub.stats
        stats.rejected[reason] += 1
        stats.last_error = f"{reason}: {detail}"[:200]
        if self.log_errors and _is_power_of_two(stats.rejected[reason]):
            text = f"[bus] {sub.channel}: dropped message #{stats.rejected[reason]} ({stats.last_error})"
            if callable(self.log_errors):
                self.log_errors(f"{sub.channel} {reason}", text)
            else:
                print(text, file=sys.stderr, flush=True)

    def publish(self, channel: str, msg) -> None:
        """Encode msg (its publisher_id, seq and crc32 are filled in here) and send it."""
        self.publish_bytes(channel, codec_for(type(msg)).encode(msg))

    def publish_bytes(self, channel: str, data: bytes) -> None:
        """Send an encoded message of ours, sealed with this bus's publisher id and the next seq."""
        self.lc.publish(channel, self.sealer.seal(channel, data))

    @property
    def publisher_id(self) -> int:
        return self.sealer.publisher_id

    def handle(self, timeout_s: float) -> bool:
        """Handle at most one message, waiting up to timeout_s. True if one was handled."""
        return self.lc.handle_timeout(max(0, int(timeout_s * 1000))) > 0

    def handle_until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Handle messages until predicate() holds; raise BusTimeout after timeout_s (wall)."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise BusTimeout(f"timed out after {timeout_s:.3f} s waiting for {what}")
            self.wait_readable(remaining)
            self.drain()

    def wait_readable(self, timeout_s: float) -> bool:
        """Block until a message is waiting (sub-millisecond resolution, unlike handle_timeout)."""
        ready, _, _ = select.select([self.lc.fileno()], [], [], max(0.0, timeout_s))
        return bool(ready)

    def drain(self) -> int:
        """Handle every message already waiting, without blocking. Returns how many."""
        count = 0
        while self.wait_readable(0.0):
            self.lc.handle()
            count += 1
        return count

    def counts(self) -> dict[str, dict[str, int]]:
        """{CHANNEL: {count, decode_errors}} as in summary.json `messages`."""
        return {ch: {"count": s.received, "decode_errors": s.decode_errors} for ch, s in self.stats.items()}

    def rejections(self) -> dict[str, dict[str, int]]:
        """{CHANNEL: {reason: count}} of every channel with a message dropped (summary.json)."""
        return {ch: dict(sorted(s.rejected.items())) for ch, s in sorted(self.stats.items()) if s.rejected}

    def close(self) -> None:
        self.lc = None


def _is_power_of_two(n: int) -> bool:
    return n & (n - 1) == 0


def stats_fields(stats: dict[str, ChannelStats]) -> tuple[int, list[str], list[int], list[int]]:
    """(num_channels, channel, received, decode_errors) for status/heartbeat messages."""
    names = sorted(stats)
    return (len(names), names, [stats[n].received for n in names], [stats[n].decode_errors for n in names])


def rejection_fields(stats: dict[str, ChannelStats]) -> tuple[int, list[str], list[str], list[int]]:
    """(num_rejections, rejection_channel, rejection_reason, rejection_count) for heartbeats."""
    rows = [(ch, reason, n) for ch in sorted(stats) for reason, n in sorted(stats[ch].rejected.items()) if n]
    return len(rows), [r[0] for r in rows], [r[1] for r in rows], [r[2] for r in rows]


class Heartbeat:
    """Publishes HEARTBEAT at `rate_hz` (wall clock) when `maybe_send` is called from a loop."""

    def __init__(self, bus: Bus, process: str, rate_hz: float = 10.0):
        self.bus, self.process, self.period = bus, process, 1.0 / rate_hz
        self.next_wall = 0.0
        self.faults = 0  # exceptions the process caught in its loop (it sets this)

    def maybe_send(self, utime: int, status: str = "ok", force: bool = False) -> None:
        now = time.monotonic()
        if not force and now < self.next_wall:
            return
        self.next_wall = now + self.period
        msg = lcmtypes.heartbeat_t()
        msg.utime, msg.wall_utime = int(utime), int(now * 1e6)
        msg.process, msg.pid, msg.status = self.process, os.getpid(), status
        msg.num_channels, msg.channel, msg.received, msg.decode_errors = stats_fields(self.bus.stats)
        msg.num_rejections, msg.rejection_channel, msg.rejection_reason, msg.rejection_count = \
            rejection_fields(self.bus.stats)
        msg.faults = self.faults
        self.bus.publish(channels.HEARTBEAT, msg)
