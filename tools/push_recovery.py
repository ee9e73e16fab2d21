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
import tempfile
from pathlib import Path

import trials

DURATION_S = 0.1  # s, push duration
SURVIVAL_S = 3.0  # s after the push


def survives(args, direction: float, impulse: float, tmp: Path) -> bool:
    push = f"{args.push_time},{impulse / DURATION_S},{direction},{DURATION_S}"
    summary = trials.walk(tmp / f"d{direction:g}_j{impulse:.2f}", args.vx,
                          args.push_time + DURATION_S + SURVIVAL_S + 0.5, args.state_source, "--push", push,
                          *trials.overrides(args.controller_set))
    return not summary["fell"]


def bisect(args, direction: float, tmp: Path) -> tuple[float, float]:
    """(largest survived, smallest failed) impulse [N s]."""
    return trials.bisect(lambda impulse: survives(args, direction, impulse, tmp), args.max_impulse, args.iterations)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vx", type=float, default=0.5)
    parser.add_argument("--push-time", type=float, default=8.0)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--max-impulse", type=float, default=80.0)
    trials.add_trial_arguments(parser, state_source="truth")
    args = parser.parse_args()
    directions = [0, 45, 90, 135, 180, 225, 270, 315]
    with tempfile.TemporaryDirectory() as tmp, futures.ThreadPoolExecutor(args.jobs) as pool:
        results = dict(zip(directions, pool.map(lambda d: bisect(args, d, Path(tmp)), directions)))
    print(f"largest survived 0.1 s push while walking at {args.vx} m/s ({args.state_source}"
          + "".join(f", {o}" for o in args.controller_set) + "):")
    print(f"  {'direction':>10s} {'survived N s':>13s} {'failed N s':>11s}")
    for d, (lo, hi) in results.items():
        print(f"  {d:>8d}°  {lo:13.1f} {hi:11.1f}")


if __name__ == "__main__":
    main()
