"""`quickster-hil sweep SPEC.toml --out DIR [--workers N] [--address ADDR] [--no-record]
[--retries K] [--strict]` (DESIGN §8.1).

Runs every point of the spec (spec.py) as a real `quickster-hil run` on Ray: on this machine by
default (N points at once, one per CPU), or on the cluster at ADDR (`auto`: the one `ray start`
started here; `HOST:PORT`: its head), with this source tree shipped to its nodes by `--ship`.
Writes DIR/points/*/ (each point's run folder and point.json), DIR/results.csv, DIR/bisect.csv
(with a [bisect] axis), DIR/report.md and its figures. The same --out again skips finished points.

Exit code: 0 (every point ran; failed points are in results.csv), 1 (--strict and a point
failed), 2 (a bad spec or option: nothing ran), 130 (interrupted; finished points are kept).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from quickster_hil.config import ConfigError
from quickster_hil.sweep.spec import load_spec


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", help="sweep spec .toml, or a shipped spec's name (push_map, push_phases, "
                                     "terrain_drops, top_speed, energy)")
    parser.add_argument("--out", required=True, type=Path, help="sweep folder (the same again resumes)")
    parser.add_argument("--workers", type=_positive_int, default=len(os.sched_getaffinity(0)),
                        help="points at once on this machine (default: its CPUs; a lockstep stack is one core's work)")
    parser.add_argument("--address", help="join a Ray cluster instead: 'auto' or HOST:PORT of its head")
    parser.add_argument("--ship", action="store_true",
                        help="with --address: send this source tree to the nodes (Ray runtime_env working_dir)")
    parser.add_argument("--ship-pip", action="store_true",
                        help="with --address: also install the pinned dependencies on the nodes (runtime_env pip)")
    parser.add_argument("--no-record", action="store_true",
                        help="no recording.rrd, and log.lcm deleted once the point's metrics are taken")
    parser.add_argument("--retries", type=int, default=1, help="attempts after a failed one (default 1)")
    parser.add_argument("--strict", action="store_true", help="exit 1 if any point failed")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def main(args: argparse.Namespace) -> int:
    from quickster_hil.sweep.backends import RayBackend
    from quickster_hil.sweep.engine import Sweep
    from quickster_hil.sweep.progress import Progress
    from quickster_hil.sweep.report import write_report

    if (args.ship or args.ship_pip) and not args.address:
        return _fail("--ship and --ship-pip need --address (a local sweep runs this tree as it is)")
    if args.retries < 0:
        return _fail(f"--retries must be >= 0, got {args.retries}")
    start = time.monotonic()
    try:
        spec = load_spec(args.spec)
        record = "none" if args.no_record else spec.record
        backend = RayBackend(args.workers, args.address, args.ship, args.ship_pip)
        sweep = Sweep(spec, args.out, backend, record, args.retries, Progress(quiet=args.quiet))
    except (ConfigError, ValueError) as exc:
        return _fail(str(exc))
    result = sweep.run()
    report = write_report(spec, sweep.out_dir, result)
    if not args.quiet:
        print(f"sweep {spec.name}: {len(result.records)} points ({result.ran} run, {result.skipped} finished "
              f"before, {result.failed} failed) in {time.monotonic() - start:.0f} s"
              + (", interrupted" if result.interrupted else ""))
        print(f"results: {sweep.out_dir / 'results.csv'}\nreport:  {report}")
    if result.interrupted:
        return 130
    return 1 if args.strict and result.failed else 0


def _fail(message: str) -> int:
    print(f"quickster-hil sweep: {message}", file=sys.stderr)
    return 2
