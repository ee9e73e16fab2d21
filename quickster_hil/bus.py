"""LCM bus helpers shared by every node: decode, validate, count, and wait with deadlines.

A malformed message (random bytes, truncated, wrong fingerprint) or one that fails its
validator (wrong sizes, NaN, absurd values) is counted per channel and dropped; the handler
only ever sees good messages. Counts feed CONTROLLER_STATUS, heartbeats and summary.json.
"""

from __future__ import annotations

import os
import select
import sys
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import lcm

import lcmtypes
from quickster_hil import channels, wire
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
    decode_errors: int = 0  # dropped: undecodable or rejected by the validator
    last_error: str = ""
    last_receive_wall: float = 0.0  # time.monotonic() of the last good message
    last_arrival_perf: float = 0.0  # time.perf_counter() when the last message (good or bad) arrived


@dataclass
class Bus:
    """One LCM instance plus per-channel statistics."""

    url: str = field(default_factory=default_url)
    lc: Any = None
    stats: dict[str, ChannelStats] = field(default_factory=dict)
    log_errors: bool = True

    def __post_init__(self) -> None:
        if self.lc is None:
            url = with_receive_buffer(self.url)
            try:
                self.lc = lcm.LCM(url)
            except RuntimeError as exc:  # lcm raises "Couldn't create LCM"
                raise OSError(f"LCM could not open {url}: {exc}") from exc

    def subscribe(self, channel: str, handler: Callable[[Any], None],
                  validate: Callable[[Any], None] | None = None, msg_type=None,
                  decode: Callable[[bytes], Any] | None = None):
        """Call handler(msg) for each good message on `channel` (type from channels.TYPES).

        `decode` replaces `msg_type.decode`; like it, it must raise on malformed data. By default
        it is quickster_hil.wire's fast decoder for the type where there is one (the same messages
        and errors as the generated decoder), else the generated one."""
        decode = decode or wire.decoder_for(msg_type or channels.TYPES[channel])
        stats = self.stats.setdefault(channel, ChannelStats())

        def on_message(_channel: str, data: bytes) -> None:
            stats.last_arrival_perf = time.perf_counter()
            try:
                msg = decode(data)
                if validate is not None:
                    validate(msg)
            except Exception as exc:  # noqa: BLE001 - any decode failure is a bad message
                stats.decode_errors += 1
                stats.last_error = f"{type(exc).__name__}: {exc}"[:200]
                if self.log_errors and _is_power_of_two(stats.decode_errors):
                    print(f"[bus] {channel}: dropped bad message #{stats.decode_errors}: "
                          f"{stats.last_error}", file=sys.stderr, flush=True)
                return
            stats.received += 1
            stats.last_receive_wall = time.monotonic()
            handler(msg)

        subscription = self.lc.subscribe(channel, on_message)
        subscription.set_queue_capacity(QUEUE_CAPACITY)
        return subscription

    def publish(self, channel: str, msg) -> None:
        self.lc.publish(channel, msg.encode())

    def publish_bytes(self, channel: str, data: bytes) -> None:
        """Publish a message already encoded (e.g. by an encoder of quickster_hil.wire_encode)."""
        self.lc.publish(channel, data)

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

    def close(self) -> None:
        self.lc = None


def _is_power_of_two(n: int) -> bool:
    return n & (n - 1) == 0


def stats_fields(stats: dict[str, ChannelStats]) -> tuple[int, list[str], list[int], list[int]]:
    """(num_channels, channel, received, decode_errors) for status/heartbeat messages."""
    names = sorted(stats)
    return (len(names), names, [stats[n].received for n in names], [stats[n].decode_errors for n in names])


class Heartbeat:
    """Publishes HEARTBEAT at `rate_hz` (wall clock) when `maybe_send` is called from a loop."""

    def __init__(self, bus: Bus, process: str, rate_hz: float = 10.0):
        self.bus, self.process, self.period = bus, process, 1.0 / rate_hz
        self.seq = 0
        self.next_wall = 0.0

    def maybe_send(self, utime: int, status: str = "ok", force: bool = False) -> None:
        now = time.monotonic()
        if not force and now < self.next_wall:
            return
        self.next_wall = now + self.period
        msg = lcmtypes.heartbeat_t()
        msg.utime, msg.wall_utime = int(utime), int(now * 1e6)
        msg.process, msg.pid, msg.seq, msg.status = self.process, os.getpid(), self.seq, status
        msg.num_channels, msg.channel, msg.received, msg.decode_errors = stats_fields(self.bus.stats)
        self.seq += 1
        self.bus.publish(channels.HEARTBEAT, msg)
