"""`quickster-hil estimator`: the live LCM node, or `--replay LOG --out OUT` offline.

    quickster-hil estimator --lcm-url URL [--model M.xml] [--config E.toml] [--set K=V ...]
    quickster-hil estimator --replay LOG.lcm --out OUT.lcm
    quickster-hil estimator --print-config          # the resolved config as TOML
"""

from __future__ import annotations

import argparse
import json
import sys

from quickster_hil.cli_common import add_common, parse_overrides
from quickster_hil.config import ConfigError, dump_toml


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common(parser)
    parser.add_argument("--config", default=None, help="estimator TOML (default: built-in defaults)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. --set noise.gyro_std=0.004 (repeatable)")
    parser.add_argument("--replay", default=None, metavar="LOG.lcm",
                        help="run offline over a recorded LCM log instead of the bus")
    parser.add_argument("--out", default=None, metavar="OUT.lcm",
                        help="with --replay: where to write the STATE_ESTIMATE events")
    parser.add_argument("--summary-json", default=None, metavar="PATH",
                        help="with --replay: also write the summary as JSON")
    parser.add_argument("--duration", type=float, default=None,
                        help="live node: exit after this many wall seconds (default: until signalled)")
    parser.add_argument("--print-config", action="store_true", help="print the resolved config and exit")


def resolve_config(args: argparse.Namespace):
    """The resolved config (the launcher writes it next to a run's outputs)."""
    from estimator.config import load_config

    return load_config(args.config, parse_overrides(args.set))


def main(args: argparse.Namespace) -> int:
    try:
        config = resolve_config(args)
    except ConfigError as exc:
        print(f"estimator: {exc}", file=sys.stderr)
        return 2
    if args.print_config:
        print(dump_toml(config), end="")
        return 0
    if args.replay and not args.out:
        print("estimator: --replay needs --out OUT.lcm", file=sys.stderr)
        return 2

    from estimator.core import Estimator
    from quickster_hil.model import load_model

    robot = load_model(args.model)
    estimator = Estimator(config, robot)
    if args.replay:
        return _replay(args, estimator)
    from estimator.node import run
    from quickster_hil.bus import Bus
    from quickster_hil.validate import JointLimits

    return run(Bus(args.lcm_url), estimator, args.duration, config.watchdog, JointLimits.of(robot))


def _replay(args: argparse.Namespace, estimator) -> int:
    from estimator.replay import format_summary, replay

    try:
        summary = replay(args.replay, args.out, estimator)
    except OSError as exc:
        print(f"estimator: cannot replay {args.replay}: {exc}", file=sys.stderr)
        return 1
    print(format_summary(summary, args.out))
    if args.summary_json:
        with open(args.summary_json, "w") as f:
            json.dump(summary, f, indent=2)
    return 0
