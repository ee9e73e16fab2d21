"""`quickster-hil controller`: the Quickster walking controller as its own process."""

from __future__ import annotations

import argparse
import signal
import sys

from controller.config import ControllerConfig, load_config
from controller.node import SOURCES, ControllerNode
from quickster_hil.bus import Bus
from quickster_hil.cli_common import add_common, parse_overrides
from quickster_hil.config import ConfigError, dump_toml
from quickster_hil.model import load_model


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common(parser)
    parser.add_argument("--state-source", choices=sorted(SOURCES), default="estimate",
                        help="read STATE_ESTIMATE (default) or SIM_TRUTH (sim only: separates "
                             "controller bugs from estimator bugs)")
    parser.add_argument("--config", default=None, help="controller TOML (unknown keys are rejected)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one config value, e.g. walking.alip.lam=0.3")
    parser.add_argument("--write-config", default=None, metavar="PATH",
                        help="write the resolved config as TOML and continue")


def resolve_config(args) -> ControllerConfig:
    """The resolved config (the launcher writes it next to a run's outputs)."""
    return load_config(args.config, parse_overrides(args.set))


def main(args) -> int:
    try:
        config = resolve_config(args)
        robot = load_model(args.model)
    except (ConfigError, ValueError) as exc:
        print(f"[controller] error: {exc}", file=sys.stderr)
        return 2
    if args.write_config:
        with open(args.write_config, "w") as f:
            f.write(dump_toml(config))
    node = ControllerNode(Bus(args.lcm_url), robot, config, args.state_source)

    def request_stop(*_):
        node.stop_requested = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    print(f"[controller] up on {args.lcm_url}, state source {args.state_source}", file=sys.stderr, flush=True)
    node.run()
    return 0
