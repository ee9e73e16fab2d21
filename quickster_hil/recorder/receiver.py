"""The recorder's receiving child process: subscribe to every channel, store raw bytes, forward.

It does nothing else, so it drains the socket far faster than the bus can fill it, whatever the
converting parent is doing (a thread in the parent would wait for the GIL on every message).
Its main thread only reads the socket into batches (LCM's per-subscription queue, 30 messages
by default, is raised so bursts are kept); a writer thread pushes the batches down the stdout
pipe (a slow parent backs up into this process's memory, never into the socket) and, with
--lcm-log, into an LCM log in lcm-logger's format: the archive of exactly what was recorded.

Frames on stdout: header FRAME (receive time [s, time.monotonic], channel length, data length),
then the channel name and the data. A frame with an empty channel is the "subscribed" marker.
On SIGINT/SIGTERM, or when the parent goes away, it drains the socket, flushes and exits.

    python -m quickster_hil.recorder.receiver --lcm-url URL [--nice N] [--lcm-log LOG.lcm]
"""

from __future__ import annotations

import argparse
import os
import queue
import select
import signal
import struct
import sys
import threading
import time

import lcm

FRAME = struct.Struct("<dHI")
RECV_BUF_SIZE = 4194304  # bytes; rmem_max here is 4 MiB, the 208 KiB default drops bursts
QUEUE_CAPACITY = 1_000_000  # messages LCM may queue for us (its default, 30, drops bursts)
BATCH_MESSAGES = 256
BATCH_PERIOD_S = 0.005


def with_recv_buf(url: str, size: int = RECV_BUF_SIZE) -> str:
    """The udpm URL with a large socket receive buffer (unless it already sets one)."""
    if not url.startswith("udpm://") or "recv_buf_size=" in url:
        return url
    return f"{url}{'&' if '?' in url else '?'}recv_buf_size={size}"


def encode_frame(channel: str, data: bytes, receive_time: float) -> bytes:
    name = channel.encode()
    return FRAME.pack(receive_time, len(name), len(data)) + name + data


class FrameReader:
    """Parses frames out of arbitrary chunks of the byte stream (the parent's side)."""

    def __init__(self):
        self.buffer = bytearray()

    def feed(self, chunk: bytes) -> list[tuple[str, bytes, float]]:
        self.buffer += chunk
        events, offset, view = [], 0, memoryview(self.buffer)
        while len(self.buffer) - offset >= FRAME.size:
            receive_time, name_len, data_len = FRAME.unpack_from(self.buffer, offset)
            end = offset + FRAME.size + name_len + data_len
            if end > len(self.buffer):
                break
            start = offset + FRAME.size
            events.append((bytes(view[start:start + name_len]).decode(), bytes(view[start + name_len:end]),
                           receive_time))
            offset = end
        view.release()
        del self.buffer[:offset]
        return events


class Writer(threading.Thread):
    """Sends batches of (channel, data, monotonic s, wall us) down the pipe, and into an LCM
    log (lcm-logger's format) when one is given. Runs off the socket-draining thread."""

    def __init__(self, out_fd: int, log_path: str | None):
        super().__init__(daemon=True)
        self.out_fd, self.batches = out_fd, queue.Queue()
        self.log = lcm.EventLog(log_path, "w", overwrite=True) if log_path else None

    def run(self) -> None:
        try:
            while (batch := self.batches.get()) is not None:
                self._write(batch)
        except BrokenPipeError:
            pass  # the parent is gone; the main loop notices through getppid()
        finally:
            if self.log is not None:
                self.log.close()

    def _write(self, batch: list[tuple[str, bytes, float, int]]) -> None:
        data = memoryview(b"".join(encode_frame(c, d, t) for c, d, t, _ in batch))
        if self.log is not None:
            for channel, payload, _, wall_utime in batch:
                if channel:
                    self.log.write_event(wall_utime, channel, payload)
        while data:
            data = data[os.write(self.out_fd, data):]


def receive(url: str, out_fd: int, stop: threading.Event, log_path: str | None = None) -> int:
    """Forward every message on `url` to `out_fd` (and `log_path`) until `stop` is set.

    Returns the number of messages forwarded.
    """
    lc = lcm.LCM(with_recv_buf(url))
    pending: list[tuple[str, bytes, float, int]] = []

    def on_message(channel: str, data: bytes) -> None:
        pending.append((channel, data, time.monotonic(), time.time_ns() // 1000))

    lc.subscribe(".*", on_message).set_queue_capacity(QUEUE_CAPACITY)
    writer = Writer(out_fd, log_path)
    writer.start()
    writer.batches.put([("", b"", time.monotonic(), 0)])  # the "subscribed" marker
    parent, count, fd, last_send = os.getppid(), 0, lc.fileno(), time.monotonic()
    while not stop.is_set() and os.getppid() == parent:
        readable = select.select([fd], [], [], BATCH_PERIOD_S)[0]
        while readable and len(pending) < BATCH_MESSAGES:
            lc.handle()
            readable = select.select([fd], [], [], 0.0)[0]
        if pending and (len(pending) >= BATCH_MESSAGES or time.monotonic() - last_send >= BATCH_PERIOD_S):
            count += len(pending)
            writer.batches.put(pending)
            pending, last_send = [], time.monotonic()  # on_message's closure sees the new list
    while select.select([fd], [], [], 0.0)[0]:  # what already arrived is part of the run
        lc.handle()
    count += len(pending)
    writer.batches.put(pending)
    writer.batches.put(None)
    writer.join()
    return count


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lcm-url", required=True)
    parser.add_argument("--nice", type=int, default=0, help="niceness increment for this process")
    parser.add_argument("--lcm-log", default=None, help="also write every message to this LCM log")
    args = parser.parse_args(argv)
    if args.nice:
        os.nice(args.nice)
    stop = threading.Event()

    def on_signal(*_args) -> None:
        stop.set()
        for sig in (signal.SIGINT, signal.SIGTERM):  # Ctrl-C reaches us, then the parent asks too:
            signal.signal(sig, signal.SIG_IGN)  # the second must not kill us while we finish

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    out_fd = sys.stdout.fileno()
    try:
        import fcntl

        fcntl.fcntl(out_fd, fcntl.F_SETPIPE_SZ, 1 << 20)  # 1 MiB pipe (pipe-max-size here)
    except (ImportError, AttributeError, OSError):
        pass  # not a pipe, or not Linux: the default size only means more, smaller writes
    try:
        receive(args.lcm_url, out_fd, stop, args.lcm_log)
    except BrokenPipeError:
        return 1  # the parent is gone
    return 0


if __name__ == "__main__":
    sys.exit(main())
