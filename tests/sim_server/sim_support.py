"""Helpers for the sim integration tests: argv of the real processes and a raw bus listener."""

from __future__ import annotations

import select
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import lcm

import lcmtypes
from quickster_hil.bus import QUEUE_CAPACITY, with_receive_buffer
from helpers.procs import quickster
from quickster_hil import channels

PD_RESPONDER = Path(__file__).resolve().parents[1] / "helpers" / "pd_responder.py"
# Tests wait long per tick so that a loaded machine never turns a slow answer into a
# held command: every lockstep run below is then exactly the same computation.
PATIENT = ("--set", "lockstep.tick_wait=2.0", "--set", "lockstep.startup_timeout=30.0")


def sim_argv(url: str, *args: str) -> list[str]:
    return quickster("sim", "--lcm-url", url, "--quiet", *args)


def responder_argv(url: str, *args: str) -> list[str]:
    return [sys.executable, str(PD_RESPONDER), "--lcm-url", url, *args]


class Listener:
    """Keeps every raw message of some channels, with the perf_counter time it arrived."""

    def __init__(self, url: str, channel_names: tuple[str, ...]):
        self.lc = lcm.LCM(with_receive_buffer(url))
        self.messages: dict[str, list[tuple[float, bytes]]] = {ch: [] for ch in channel_names}
        for ch in channel_names:
            self.lc.subscribe(ch, self._on_message).set_queue_capacity(QUEUE_CAPACITY)
        self.hooks: list[Callable[[str, bytes], None]] = []

    def _on_message(self, channel: str, data: bytes) -> None:
        self.messages[channel].append((time.perf_counter(), data))
        for hook in self.hooks:
            hook(channel, data)

    def pump(self, timeout_s: float) -> None:
        """Handle everything that arrives within timeout_s."""
        deadline = time.perf_counter() + timeout_s
        while True:
            remaining = deadline - time.perf_counter()
            ready, _, _ = select.select([self.lc.fileno()], [], [], max(0.0, remaining))
            if ready:
                self._handle_one()
            elif remaining <= 0:
                return

    def _handle_one(self) -> None:
        # The fd is readable only when a subscribed message is queued; the timeout merely
        # bounds the call should that ever not hold (handle() would block until one came).
        self.lc.handle_timeout(10)

    def pump_until(self, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.perf_counter() + timeout_s
        while not predicate():
            if time.perf_counter() > deadline:
                raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
            self.pump(0.01)

    def pump_until_exit(self, proc: subprocess.Popen, timeout_s: float) -> int:
        """Handle messages until the process exits (then the ones still queued)."""
        self.pump_until(lambda: proc.poll() is not None, timeout_s, "the sim to exit")
        self.pump(0.2)
        return proc.returncode

    def decoded(self, channel: str) -> list:
        msg_type = channels.TYPES[channel]
        return [msg_type.decode(data) for _, data in self.messages[channel]]

    def raw_at(self, channel: str, utime: int) -> bytes:
        """The last message of `channel` with this utime, for exact comparison: its raw bytes
        without the seal (publisher id, seq and CRC differ from run to run by design)."""
        found = [data for _, data in self.messages[channel] if utime_of(data) == utime]
        assert found, f"no {channel} message at utime {utime}"
        return unsealed(found[-1])

    def sim_heartbeats(self) -> list[lcmtypes.heartbeat_t]:
        return [hb for hb in self.decoded(channels.HEARTBEAT) if hb.process == "sim"]


def unsealed(data: bytes) -> bytes:
    """An encoded message with its publisher id, seq and CRC zeroed (quickster_hil.integrity)."""
    return data[:16] + bytes(16) + data[32:-4] + bytes(4)


def utime_of(data: bytes) -> int:
    """utime of an encoded message: every type starts with int64 utime after its fingerprint."""
    return struct.unpack(">q", data[8:16])[0]


def channel_counts(heartbeat: lcmtypes.heartbeat_t, channel: str) -> tuple[int, int]:
    """(received, decode_errors) of one channel in a heartbeat."""
    i = list(heartbeat.channel).index(channel)
    return heartbeat.received[i], heartbeat.decode_errors[i]
