#!/usr/bin/env python3
"""Which gait phases survive one push? A sweep of the push time over a stride (real stack).

    python tools/push_phases.py [--vx 0.5] [--impulse 30] [--directions 90,270]
                                [--start 12.0] [--step 0.1] [--count 12] [--state-source truth]
                                [--controller-set KEY=VALUE ...]

Each trial is `quickster-hil run walk` with one 0.1 s push of --impulse N s from one direction
(0 = forward, 90 = left, relative to the heading) at t = start + k·step, k < count; it survives
if the robot has not fallen 3 s after the push ends. The bisections of push_recovery.py and
the integration tests push at fixed times, i.e. at whatever phase the gait is in then, and a
change to the gait's timing moves that phase: a 30 N s push toward the side of the foot that
is about to land, or has just landed, fells this controller where the same push elsewhere in
the stride does not (docs/notation.md departure 12). Prints, per direction, the survived count
and one row per push time with the gait phase there (support side and time into it, from
CONTROLLER_STATUS). A benchmark: it asserts nothing (two trials at a time, ~75 s a pair here).
"""

from __future__ import annotations

import argparse
import concurrent.futures as futures
import tempfile
from pathlib import Path

import trials
from terrain_drops import phase_at

DURATION_S = 0.1  # s, push duration
SURVIVAL_S = 3.0  # s after the push


def trial(args, direction: float, t_push: float, tmp: Path) -> tuple[bool, str]:
    """(survived, gait phase at t_push) of one push."""
    push = f"{t_push:.3f},{args.impulse / DURATION_S},{direction:g},{DURATION_S}"
    summary = trials.walk(tmp / f"d{direction:g}_t{t_push:.3f}", args.vx, t_push + DURATION_S + SURVIVAL_S,
                          args.state_source, "--push", push, *trials.overrides(args.controller_set))
    phase = phase_at(summary["lcm_log"], t_push) if summary.get("lcm_log") else "?"
    return not summary["fell"], phase


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vx", type=float, default=0.5)
    parser.add_argument("--impulse", type=float, default=30.0, help="N s, over 0.1 s")
    parser.add_argument("--directions", default="90,270", help="comma-separated, degrees")
    parser.add_argument("--start", type=float, default=12.0, help="s, first push time")
    parser.add_argument("--step", type=float, default=0.1, help="s between push times")
    parser.add_argument("--count", type=int, default=12, help="push times (12 x 0.1 s: one stride at 0.5 m/s)")
    trials.add_trial_arguments(parser, state_source="truth")
    args = parser.parse_args()
    directions = [float(d) for d in args.directions.split(",")]
    times = [args.start + k * args.step for k in range(args.count)]
    cases = [(d, t) for d in directions for t in times]
    with tempfile.TemporaryDirectory() as tmp, futures.ThreadPoolExecutor(args.jobs) as pool:
        results = dict(zip(cases, pool.map(lambda c: trial(args, *c, Path(tmp)), cases)))
    print(f"one {args.impulse:g} N s, 0.1 s push while walking at {args.vx} m/s ({args.state_source}"
          + "".join(f", {o}" for o in args.controller_set) + "):")
    for d in directions:
        survived = sum(results[(d, t)][0] for t in times)
        print(f"  {d:g}°: survived {survived} of {len(times)}")
        for t in times:
            ok, phase = results[(d, t)]
            print(f"    t = {t:6.2f} s  {phase:>16s}  {'survived' if ok else 'fell'}")


if __name__ == "__main__":
    main()
