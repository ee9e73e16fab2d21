"""`quickster-hil controller`: the Quickster walking controller as its own process.

    quickster-hil controller --lcm-url URL [--arm]        # run it (starts DISARMED on a robot bus)
    quickster-hil controller --lcm-url URL --request arm  # ask the running one to arm / disarm

Exit codes: 0 (stopped by SIGINT/SIGTERM; or the request was confirmed), 1 (request refused or
not answered in time), 2 (bad options or configuration).
"""

from __future__ import annotations

import argparse
import getpass
import signal
import socket
import sys
import time

from controller import messages
from controller.config import ControllerConfig, load_config
from quickster_hil import channels
from quickster_hil.bus import Bus, BusTimeout
from quickster_hil.cli_common import add_common, parse_overrides
from quickster_hil.config import ConfigError, dump_toml

REQUEST_TIMEOUT_S = 2.0  # s for the running controller to confirm a --request


class ArmRefused(RuntimeError):
    """The controller answered an ARM request with a refusal (its checks failed)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_common(parser)
    parser.add_argument("--state-source", choices=("estimate", "truth"), default="estimate",
                        help="read STATE_ESTIMATE (default) or SIM_TRUTH (sim only: separates "
                             "controller bugs from estimator bugs)")
    parser.add_argument("--config", default=None, help="controller TOML (unknown keys are rejected)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override one config value, e.g. walking.alip.lam=0.3")
    parser.add_argument("--write-config", default=None, metavar="PATH",
                        help="write the resolved config as TOML and continue")
    parser.add_argument("--arm", action="store_true",
                        help="on a robot bus, arm as soon as the bus checks pass (a sim bus, seen by "
                             "its SIM_TRUTH, arms by itself); otherwise wait for an ARM request")
    parser.add_argument("--request", choices=("arm", "disarm"), default=None,
                        help="do not run a controller: ask the one running on --lcm-url to arm or "
                             "disarm, and wait for its answer")


def resolve_config(args) -> ControllerConfig:
    """The resolved config (the launcher writes it next to a run's outputs)."""
    return load_config(args.config, parse_overrides(args.set))


def main(args) -> int:
    if args.request:
        return request(args.lcm_url, args.request)
    try:
        config = resolve_config(args)
        from quickster_hil.model import load_model

        robot = load_model(args.model)
    except (ConfigError, ValueError) as exc:
        print(f"[controller] error: {exc}", file=sys.stderr)
        return 2
    if args.write_config:
        with open(args.write_config, "w") as f:
            f.write(dump_toml(config))
    from controller.node import ControllerNode

    bus = Bus(args.lcm_url)
    node = ControllerNode(bus, robot, config, args.state_source, arm=args.arm)

    def request_stop(*_):
        node.stop_requested = True

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    print(f"[controller] up on {args.lcm_url}, state source {args.state_source}, disarmed "
          f"({'--arm' if args.arm else 'arms on a sim bus or an ARM request'})", file=sys.stderr, flush=True)
    node.run()
    return 0


def request(url: str, action: str) -> int:
    """Send CONTROLLER_ARM and wait for the controller's heartbeat that answers it."""
    bus = Bus(url)
    answer = {"status": None}

    def on_heartbeat(msg) -> None:
        if msg.process == "controller" and "[arm request from" in msg.status:
            answer["status"] = msg.status

    bus.subscribe(channels.HEARTBEAT, on_heartbeat)
    who = f"{getpass.getuser()}@{socket.gethostname()}"
    code = messages.arm_request(1 if action == "arm" else 0, who, int(time.monotonic() * 1e6))
    bus.publish(messages.CONTROLLER_ARM, code)
    try:
        bus.handle_until(lambda: answer["status"] is not None, REQUEST_TIMEOUT_S,
                         f"a controller on {url} to answer the {action} request")
        if "refused:" in answer["status"]:
            raise ArmRefused(answer["status"])
    except (BusTimeout, ArmRefused) as exc:
        print(f"controller --request {action}: {exc}", file=sys.stderr)
        return 1
    print(f"controller: {answer['status']}")
    return 0
