"""Benchmark the recorder process on a live 1 kHz bus of every channel.

    python tools/bench_recorder.py [--seconds 20] [--speed 1] [--log LOG.lcm]

Starts `quickster-hil recorder` on a fresh port and a publisher (the synthetic stream of every
channel, tests/recorder/synthetic_publisher.py, paced at --speed sim s per wall s; or --log
replays a real run's log paced by its ROBOT_STATE utimes). Prints the recorder's CPU seconds per
simulated second (converter and receiver processes), its lag behind the bus (latest ROBOT_STATE
utime on the bus minus the utime the recorder's heartbeat reports as converted), the time it
needs to drain after the stream ends, and whether it keeps up (p99 lag < 0.5 s wall, drained
within 1 s). The recorder runs niced (+10 converter, +5 receiver), so other load slows it first.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lcm
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import lcmtypes  # noqa: E402
from quickster_hil.recorder.log_analysis import read_events  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")
UTIME = struct.Struct(">q")  # every message starts with its 8-byte fingerprint, then int64 utime


def fresh_url() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("", 0))
        return f"udpm://239.255.76.67:{sock.getsockname()[1]}?ttl=0"


def cpu_seconds(pid: int) -> np.ndarray:
    """[converter, receiver] CPU seconds (utime + stime) of the recorder and its child."""
    children = [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    out = []
    for p in [pid, *children[:1]]:
        fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
        out.append((int(fields[11]) + int(fields[12])) / CLK_TCK)
    return np.array(out)


class Watch:
    """Bus time (latest ROBOT_STATE utime) and the recorder's converted utime, with lag samples."""

    def __init__(self, url: str):
        self.lc = lcm.LCM(url)
        self.bus_utime = self.recorder_utime = 0
        self.recorder_seen = False
        self.lags_s: list[float] = []
        self.lc.subscribe("ROBOT_STATE", lambda _c, d: setattr(self, "bus_utime", UTIME.unpack_from(d, 8)[0]))
        self.lc.subscribe("HEARTBEAT", self._on_heartbeat)

    def _on_heartbeat(self, _channel: str, data: bytes) -> None:
        msg = lcmtypes.heartbeat_t.decode(data)
        if msg.process == "recorder":
            self.recorder_seen, self.recorder_utime = True, msg.utime
            if self.bus_utime and msg.utime:
                self.lags_s.append((self.bus_utime - msg.utime) * 1e-6)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.lc.handle_timeout(20)


def replay(url: str, log: Path, speed: float) -> None:
    """Publish a log's events paced by ROBOT_STATE utime (sim s per wall s = speed)."""
    lc, start, t0 = lcm.LCM(url), time.monotonic(), None
    for channel, data, _ in read_events(log):
        if channel == "ROBOT_STATE":
            utime = UTIME.unpack_from(data, 8)[0]
            t0 = utime if t0 is None else t0
            delay = start + (utime - t0) * 1e-6 / speed - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        lc.publish(channel, data)


def start_publisher(url: str, args) -> subprocess.Popen:
    if args.log:
        code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); from tools.bench_recorder import replay; "
                f"from pathlib import Path; replay({url!r}, Path({args.log!r}), {args.speed})")
        return subprocess.Popen([sys.executable, "-c", code], cwd=ROOT)
    publisher = ROOT / "tests" / "recorder" / "synthetic_publisher.py"
    return subprocess.Popen([sys.executable, str(publisher), "--lcm-url", url, "--duration-s", str(args.seconds),
                             "--speed", str(args.speed)], cwd=ROOT, stdout=subprocess.DEVNULL)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="sim seconds of synthetic stream")
    parser.add_argument("--speed", type=float, default=1.0, help="sim seconds per wall second (1 = real time)")
    parser.add_argument("--log", help="replay this LCM log instead of the synthetic stream")
    parser.add_argument("--keep", action="store_true", help="keep the .rrd (default: deleted)")
    args = parser.parse_args()
    os.environ["RERUN_TELEMETRY_ENABLED"] = "false"
    url, out = fresh_url(), Path(tempfile.mkdtemp(prefix="bench_recorder_")) / "bench.rrd"
    watch = Watch(url)
    recorder = subprocess.Popen([sys.executable, "-m", "quickster_hil", "recorder", "--lcm-url", url,
                                 "--out", str(out)], cwd=ROOT, start_new_session=True)
    try:
        while not watch.recorder_seen:
            watch.spin(0.1)
        cpu_start, wall_start = cpu_seconds(recorder.pid), time.monotonic()
        publisher = start_publisher(url, args)
        while publisher.poll() is None:
            watch.spin(0.1)
        wall_stream = time.monotonic() - wall_start
        last_utime, stream_end = watch.bus_utime, time.monotonic()
        while watch.recorder_utime < last_utime and time.monotonic() - stream_end < 120:
            watch.spin(0.02)
        drain_s = time.monotonic() - stream_end
        cpu = cpu_seconds(recorder.pid) - cpu_start
    finally:
        os.killpg(recorder.pid, signal.SIGINT)
        recorder.wait(timeout=60)
    report(args, last_utime * 1e-6, wall_stream, cpu, drain_s, np.asarray(watch.lags_s), out)
    if args.keep:
        print(f"kept {out}")
    else:
        out.unlink()
        out.parent.rmdir()
    return 0


def report(args, sim_s: float, wall_s: float, cpu_s: np.ndarray, drain_s: float, lags: np.ndarray, out: Path) -> None:
    per_sim = cpu_s.sum() / sim_s
    print(f"stream: {sim_s:.1f} s of sim time at 1 kHz, all channels, in {wall_s:.1f} s wall (speed {args.speed})")
    print(f"recorder CPU: {cpu_s.sum():.2f} s = {per_sim:.3f} CPU s per simulated second "
          f"(converter {cpu_s[0] / sim_s:.3f}, receiver {cpu_s[1:].sum() / sim_s:.3f}); "
          f"{per_sim * args.speed:.0%} of one core at this speed")
    p50, p99, worst = np.percentile(lags, [50, 99, 100]) if len(lags) else (np.inf,) * 3
    print(f"lag behind the bus, sim time (from {len(lags)} heartbeats): p50 {p50 * 1e3:.0f} ms  p99 {p99 * 1e3:.0f} ms"
          f"  max {worst * 1e3:.0f} ms  (wall: divide by the speed)")
    print(f"drain after the stream ended: {drain_s:.2f} s")
    keeps_up = p99 / args.speed < 0.5 and drain_s < 1.0
    print(f"keeps up in real time at speed {args.speed}: {'yes' if keeps_up else 'NO'}  ({os.cpu_count()} cores; "
          f"recording {out.stat().st_size / 1e6:.0f} MB{'' if args.keep else ', deleted (--keep keeps it)'})")


if __name__ == "__main__":
    sys.exit(main())
