"""`quickster-hil inspect PATH`: a human summary of a run folder or an LCM log.

PATH is a .lcm log, or a run folder holding log.lcm (and maybe summary.json). Prints duration,
channels with counts and rates, decode errors, distance and mean speeds, steps, falls, pushes
and timing percentiles; `--plot DIR` also writes PNG plots. The analysis itself is
quickster_hil.recorder.log_analysis (pure functions the launcher can reuse).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from quickster_hil.recorder.log_analysis import LogSummary, analyze, read_events
from quickster_hil.robot import DEFAULT_MODEL, load_robot

LOG_NAME = "log.lcm"
SUMMARY_NAME = "summary.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", metavar="PATH", help="a .lcm log, or a run folder with log.lcm")
    parser.add_argument("--plot", metavar="DIR", help="write PNG plots into DIR")
    parser.add_argument("--model", default=str(DEFAULT_MODEL),
                        help="robot MJCF file (its standing height sets the fall threshold)")


def resolve(path: str | Path) -> tuple[Path, dict | None]:
    """(log path, run summary.json or None) for a log file or a run folder."""
    path = Path(path)
    if path.is_dir():
        log, summary = path / LOG_NAME, path / SUMMARY_NAME
        if not log.is_file():
            raise FileNotFoundError(f"{path}: no {LOG_NAME} in this folder")
        return log, json.loads(summary.read_text()) if summary.is_file() else None
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file or folder")
    return path, None


def _fmt_timing(stats: dict | None) -> str:
    if stats is None:
        return "n/a"
    return f"p50 {stats['p50']:.3f}  p99 {stats['p99']:.3f}  max {stats['max']:.3f} ms"


def format_summary(s: LogSummary, run: dict | None = None) -> str:
    lines = []
    if run:
        lines.append(f"run: scenario {run.get('scenario')}  fell {run.get('fell')}  "
                     f"real-time factor {run.get('real_time_factor')}  state source {run.get('state_source')}")
    lines.append(f"duration: {s.sim_duration_s:.3f} s sim time, {s.wall_duration_s:.3f} s wall")
    lines.append("channels:")
    for name, c in sorted(s.channels.items()):
        rate = c.count / s.sim_duration_s if s.sim_duration_s > 0 else 0.0
        lines.append(f"  {name:<22} {c.count:>9} msgs  {rate:>8.1f} Hz sim  {c.wall_rate_hz():>8.1f} Hz wall"
                     f"  {c.decode_errors:>4} undecodable")
    reported = [f"{p}/{ch}: {n}" for p, chans in sorted(s.reported_decode_errors.items())
                for ch, n in sorted(chans.items()) if n]
    lines.append(f"decode errors: {sum(c.decode_errors for c in s.channels.values())} undecodable in the log; "
                 f"reported by heartbeats: {', '.join(reported) or 'none'}")
    if s.motion_source:
        v = s.mean_velocity
        lines.append(f"motion ({s.motion_source}): distance {s.distance_m:.3f} m, displacement "
                     f"{s.displacement_m:.3f} m, mean vx {v['vx']:.3f} m/s, vy {v['vy']:.3f} m/s, "
                     f"yaw rate {v['yaw_rate']:.3f} rad/s")
    else:
        lines.append("motion: no SIM_TRUTH or STATE_ESTIMATE in the log")
    if s.mean_commanded:
        c = s.mean_commanded
        lines.append(f"commanded (mean): vx {c['vx']:.3f} m/s, vy {c['vy']:.3f} m/s, "
                     f"yaw rate {c['yaw_rate']:.3f} rad/s")
    lines.append(f"steps: {s.steps if s.steps is not None else 'n/a (no CONTROLLER_STATUS)'}")
    lines.append(f"falls: {len(s.falls_s)}" + "".join(f"  at {t:.3f} s" for t in s.falls_s))
    lines.append(f"pushes: {len(s.pushes)}")
    for p in s.pushes:
        lines.append(f"  at {p['t_s']:.3f} s: {p['force_n']:.1f} N toward {p['direction_deg']:.0f} deg "
                     f"for {p['duration_s']:.3f} s on {p['body']}")
    for name, stats in s.timing_ms.items():
        lines.append(f"timing {name:<16} {_fmt_timing(stats)}")
    for process, statuses in sorted(s.statuses.items()):
        lines.append(f"{process} status changes: {' -> '.join(statuses)}")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    try:
        log, run = resolve(args.path)
    except FileNotFoundError as exc:
        print(f"inspect: {exc}", file=sys.stderr)
        return 2
    summary = analyze(read_events(log), load_robot(args.model).config.standing_base_height)
    print(f"log: {log}")
    print(format_summary(summary, run))
    if args.plot:
        from quickster_hil.recorder.plots import write_plots

        for path in write_plots(summary, args.plot):
            print(f"wrote {path}")
    return 0
