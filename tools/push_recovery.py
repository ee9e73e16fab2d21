#!/usr/bin/env python3
"""Largest survived 0.1 s push from 8 directions while walking, by bisection (real stack).

    python tools/push_recovery.py [--vx 0.5] [--iterations 5] [--max-impulse 80] [--state-source truth]

Each trial is `quickster-hil run walk` with one push at --push-time (direction 0 = forward,
90 = left, relative to the heading); it survives if the robot has not fallen 3 s after the
push ends. Bisection between the largest survived and the smallest failed impulse [N s]. Prints
a table. A benchmark: it asserts nothing, and takes a while (two trials at a time).
"""

from __future__ import annotations

import argparse
import concurrent.futures as futures
import json
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 0.1  # s, push duration
SURVIVAL_S = 3.0  # s after the push


def free_url() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("", 0))
        return f"udpm://239.255.76.67:{s.getsockname()[1]}?ttl=0"


def survives(args, direction: float, impulse: float, tmp: Path) -> bool:
    out = tmp / f"d{direction:g}_j{impulse:.2f}"
    force = impulse / DURATION_S
    cmd = [sys.executable, "-m", "quickster_hil", "run", "walk", "--vx", str(args.vx), "--out", str(out),
           "--duration", str(args.push_time + DURATION_S + SURVIVAL_S + 0.5), "--lcm-url", free_url(),
           "--push", f"{args.push_time},{force},{direction},{DURATION_S}", "--quiet", "--no-recorder",
           "--state-source", args.state_source]
    subprocess.run(cmd, cwd=ROOT, timeout=1800, check=False)
    summary = json.loads((out / "summary.json").read_text())
    return not summary["fell"]


def bisect(args, direction: float, tmp: Path) -> tuple[float, float]:
    """(largest survived, smallest failed) impulse [N s]."""
    lo, hi = 0.0, args.max_impulse
    if survives(args, direction, hi, tmp):
        return hi, float("inf")
    for _ in range(args.iterations):
        mid = 0.5 * (lo + hi)
        if survives(args, direction, mid, tmp):
            lo = mid
        else:
            hi = mid
    return lo, hi


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vx", type=float, default=0.5)
    parser.add_argument("--push-time", type=float, default=8.0)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--max-impulse", type=float, default=80.0)
    parser.add_argument("--state-source", choices=("truth", "estimate"), default="truth")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    directions = [0, 45, 90, 135, 180, 225, 270, 315]
    with tempfile.TemporaryDirectory() as tmp, futures.ThreadPoolExecutor(args.jobs) as pool:
        results = dict(zip(directions, pool.map(lambda d: bisect(args, d, Path(tmp)), directions)))
    print(f"largest survived 0.1 s push while walking at {args.vx} m/s ({args.state_source}):")
    print(f"  {'direction':>10s} {'survived N s':>13s} {'failed N s':>11s}")
    for d, (lo, hi) in results.items():
        print(f"  {d:>8d}°  {lo:13.1f} {hi:11.1f}")


if __name__ == "__main__":
    main()
