"""`quickster-hil recorder`: record every channel of the bus into a Rerun .rrd.

    quickster-hil recorder --out REC.rrd [--lcm-url URL] [--model M] [--spawn | --connect ADDR]
                           [--config-file F ...] [--lcm-log LOG.lcm]

Two processes: a receiving child (quickster_hil.recorder.receiver) that only stores raw bytes
from a socket with a 4 MiB buffer, and this one, which converts them in batches at a lower
priority (os.nice) and publishes Heartbeat(bus, "recorder") with its per-channel counts and the
latest robot-clock utime it has converted (bus time minus that utime = how far behind it is).
SIGINT/SIGTERM: the child drains the socket and exits, this process converts the rest, flushes
and closes the file, so a stopped recording is always readable.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import subprocess
import sys
import time

from quickster_hil.bus import Bus, Heartbeat
from quickster_hil.cli_common import add_common
from quickster_hil.model import load_model
from quickster_hil.recorder.core import Converter
from quickster_hil.recorder.output import close_recording, open_recording
from quickster_hil.recorder.receiver import FrameReader

READ_SIZE = 1 << 20  # bytes per read from the receiver's pipe
RECEIVER_NICE = 5  # the receiver stays ahead of the converter, still behind the control loop


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common(parser)
    parser.add_argument("--out", required=True, help="the .rrd file to write")
    viewer = parser.add_mutually_exclusive_group()
    viewer.add_argument("--spawn", action="store_true", help="also stream to a newly started viewer")
    viewer.add_argument("--connect", metavar="ADDR",
                        help="also stream to a running viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    parser.add_argument("--config-file", action="append", default=[], metavar="F",
                        help="a resolved config file of the run, shown as a document (repeatable)")
    parser.add_argument("--lcm-log", metavar="LOG.lcm",
                        help="also archive every received message in an LCM log (lcm-logger's format)")
    parser.add_argument("--nice", type=int, default=10, help="niceness increment of the converter")
    parser.add_argument("--flush-period", type=float, default=None,
                        help="also flush buffered rows every this many wall seconds (default: 1 with a live "
                             "viewer, else never: rows are flushed every second of sim time, so the file's "
                             "chunks match a rebuild from the log exactly)")


def start_receiver(lcm_url: str, lcm_log: str | None) -> subprocess.Popen:
    argv = [sys.executable, "-m", "quickster_hil.recorder.receiver", "--lcm-url", lcm_url,
            "--nice", str(RECEIVER_NICE)] + (["--lcm-log", lcm_log] if lcm_log else [])
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stdin=subprocess.DEVNULL)


class StopFlag:
    def __init__(self):
        self.requested = False
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._request)

    def _request(self, *_args) -> None:
        self.requested = True


class LiveRecorder:
    """The converting side: reads the receiver's frames, converts them, publishes heartbeats."""

    def __init__(self, args: argparse.Namespace, receiver: subprocess.Popen):
        self.rec = open_recording(args.out, spawn=args.spawn, connect=args.connect)
        self.converter = Converter(self.rec, load_model(args.model))
        for path in args.config_file:
            self.converter.log_config_file(path)
        bus = Bus(args.lcm_url)
        bus.stats = self.converter.stats  # the heartbeat reports what the recorder converted
        self.heartbeat = Heartbeat(bus, "recorder")
        self.receiver, self.reader, self.subscribed = receiver, FrameReader(), False
        viewer = args.spawn or args.connect
        self.flush_period = args.flush_period if args.flush_period is not None else (1.0 if viewer else 0.0)
        self.last_flush = time.monotonic()

    def pump(self, timeout_s: float = 0.05) -> bool:
        """Convert whatever the receiver sent; False once it has finished (pipe closed)."""
        fd = self.receiver.stdout.fileno()
        if select.select([fd], [], [], timeout_s)[0]:
            chunk = os.read(fd, READ_SIZE)
            if not chunk:
                return False
            for channel, data, receive_time in self.reader.feed(chunk):
                if channel:
                    self.converter.feed(channel, data, receive_time)
                else:
                    self.subscribed = True
        if self.subscribed:
            self.heartbeat.maybe_send(self.converter.bus_utime)
        if self.flush_period > 0 and time.monotonic() - self.last_flush >= self.flush_period:
            self.converter.flush()
            self.last_flush = time.monotonic()
        return True

    def run(self, stop: StopFlag) -> Converter:
        signalled = False
        while self.pump():
            if stop.requested and not signalled:
                self.receiver.send_signal(signal.SIGTERM)  # it drains the socket, then closes the pipe
                signalled = True
        self.converter.close()
        close_recording(self.rec)
        self.heartbeat.maybe_send(self.converter.bus_utime, status="exiting", force=True)
        return self.converter


def main(args: argparse.Namespace) -> int:
    stop = StopFlag()  # first: a Ctrl-C during start-up still ends with a readable file
    receiver = start_receiver(args.lcm_url, args.lcm_log)
    os.nice(args.nice)
    try:
        converter = LiveRecorder(args, receiver).run(stop)
    except BaseException:
        receiver.terminate()
        raise
    finally:
        try:
            receiver.wait(timeout=10)  # after its pipe closes it may still be exiting: not a failure
        except subprocess.TimeoutExpired:
            receiver.kill()
            receiver.wait()
    total = sum(s.received for s in converter.stats.values())
    errors = sum(s.decode_errors for s in converter.stats.values())
    print(f"[recorder] wrote {args.out}: {total} messages on {len(converter.stats)} channels, "
          f"{errors} undecodable (receiver exit code {receiver.returncode})", file=sys.stderr)
    stopped_by_signal = stop.requested and receiver.returncode in (-signal.SIGINT, -signal.SIGTERM)
    return 0 if receiver.returncode == 0 or stopped_by_signal else 1
