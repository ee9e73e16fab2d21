"""Survival trials on the real stack, shared by the bisection benchmarks (push_recovery.py,
terrain_drops.py): one `quickster-hil run walk` per trial, in its own LCM port and folder, and
the bisection on the largest survived disturbance."""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parents[1]


def free_url() -> str:
    """An LCM URL on a free local UDP port (loopback multicast, ttl 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("", 0))
        return f"udpm://239.255.76.67:{s.getsockname()[1]}?ttl=0"


def walk(out: Path, vx: float, duration_s: float, state_source: str, *extra: str) -> dict:
    """Run `quickster-hil run walk` (no recorder, quiet) into `out`; returns its summary.json."""
    cmd = [sys.executable, "-m", "quickster_hil", "run", "walk", "--vx", str(vx), "--out", str(out),
           "--duration", str(duration_s), "--lcm-url", free_url(), "--quiet", "--no-recorder",
           "--state-source", state_source, *extra]
    subprocess.run(cmd, cwd=ROOT, timeout=1800, check=False)
    return json.loads((out / "summary.json").read_text())


def overrides(controller_set: list[str]) -> list[str]:
    """`--controller-set KEY=VALUE` arguments for `quickster-hil run`."""
    return [a for kv in controller_set for a in ("--controller-set", kv)]


def bisect(survives: Callable[[float], bool], largest: float, iterations: int) -> tuple[float, float]:
    """(largest survived, smallest failed) magnitude in [0, largest], by `iterations` halvings;
    (largest, inf) if `largest` itself is survived."""
    lo, hi = 0.0, largest
    if survives(hi):
        return hi, float("inf")
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if survives(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def add_trial_arguments(parser: argparse.ArgumentParser, state_source: str) -> None:
    """--state-source, --jobs and --controller-set, as every survival benchmark takes them."""
    parser.add_argument("--state-source", choices=("truth", "estimate"), default=state_source)
    parser.add_argument("--jobs", type=int, default=2, help="trials at a time")
    parser.add_argument("--controller-set", action="append", default=[], metavar="KEY=VALUE",
                        help="controller config override for every trial (repeatable), e.g. an ablation")
