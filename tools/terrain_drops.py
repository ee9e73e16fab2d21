#!/usr/bin/env python3
"""Largest blind terrain drop survived while walking, by bisection, at several points of the
step (real stack).

    python tools/terrain_drops.py [--vx 0.7] [--drop-time 9.0] [--offsets 0,0.15,0.3,0.45]
                                  [--iterations 4] [--max-drop 0.3] [--state-source estimate]
                                  [--controller-set KEY=VALUE ...]

Each trial is `quickster-hil run walk --terrain T,-DROP`: at sim time T the floor under the
robot falls by DROP metres at once (the sim moves its floor body), with no warning to the
controller or estimator; the robot survives if it has not fallen 3 s later. The paper walked
over such drops at 0.7 m/s. One bisection per drop time T = --drop-time + offset, since where
the drop lands in the step matters; the table gives each time's gait phase at the drop (support
side and time into it, from CONTROLLER_STATUS in the trial's LCM log). A benchmark: it asserts
nothing, and takes a while (two trials at a time, ~75 s each here).
"""

from __future__ import annotations

import argparse
import concurrent.futures as futures
import tempfile
from pathlib import Path

import lcm

import lcmtypes
import trials

SURVIVAL_S = 3.0  # s after the drop
SUPPORT = {-1: "none", 0: "double", 1: "left", 2: "right"}


def trial(args, t_drop: float, drop: float, tmp: Path) -> dict:
    out = tmp / f"t{t_drop:g}_d{drop:.4f}"
    return trials.walk(out, args.vx, t_drop + SURVIVAL_S, args.state_source, "--terrain", f"{t_drop},{-drop}",
                       *trials.overrides(args.controller_set))


def phase_at(log_path: str, t_s: float) -> str:
    """'<support side> +<time in that gait state> s' of the first controller tick at or after t_s."""
    for event in lcm.EventLog(log_path, "r"):
        if event.channel == "CONTROLLER_STATUS":
            msg = lcmtypes.controller_status_t.decode(event.data)
            if msg.utime >= t_s * 1e6:
                return f"{SUPPORT.get(msg.support_side, '?')} +{msg.time_in_state:.2f} s"
    return "?"


def largest_drop(args, t_drop: float, tmp: Path) -> tuple[float, float, str]:
    """(largest survived, smallest failed) drop [m] at t_drop, and the gait phase there."""
    phases: list[str] = []

    def survives(drop: float) -> bool:
        summary = trial(args, t_drop, drop, tmp)
        if not phases and summary.get("lcm_log"):
            phases.append(phase_at(summary["lcm_log"], t_drop))
        return not summary["fell"]

    lo, hi = trials.bisect(survives, args.max_drop, args.iterations)
    return lo, hi, phases[0] if phases else "?"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vx", type=float, default=0.7)
    parser.add_argument("--drop-time", type=float, default=9.0,
                        help="s of sim time of the first drop time (a 0.7 m/s walk is steady from ~8.5 s)")
    parser.add_argument("--offsets", default="0,0.15,0.3,0.45", help="s after --drop-time, comma-separated")
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--max-drop", type=float, default=0.3, help="m")
    trials.add_trial_arguments(parser, state_source="estimate")
    args = parser.parse_args()
    times = [args.drop_time + float(o) for o in args.offsets.split(",")]
    with tempfile.TemporaryDirectory() as tmp, futures.ThreadPoolExecutor(args.jobs) as pool:
        results = dict(zip(times, pool.map(lambda t: largest_drop(args, t, Path(tmp)), times)))
    print(f"largest survived blind terrain drop while walking at {args.vx} m/s ({args.state_source}"
          + "".join(f", {o}" for o in args.controller_set) + "):")
    print(f"  {'drop at':>8s}  {'gait phase':>16s} {'survived m':>11s} {'failed m':>9s}")
    for t, (lo, hi, phase) in results.items():
        print(f"  {t:7.2f} s  {phase:>16s} {lo:11.3f} {hi:9.3f}")
    print(f"  all times: {min(lo for lo, _, _ in results.values()):.3f} m survived")


if __name__ == "__main__":
    main()
