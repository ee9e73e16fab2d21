"""`quickster-hil`: the user's entry point.

Each subcommand lives in the module that implements it; that module exposes
`add_arguments(parser)` and `main(args) -> int`. Modules are imported only when their
subcommand runs, so `quickster-hil sim` never imports pinocchio and `controller` never mujoco.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# name -> (module, one-line help)
SUBCOMMANDS = {
    "demo": ("quickster_hil.launcher", "scripted tour (stand, walk, turn, side-step, back, stop) in lockstep"),
    "run": ("quickster_hil.launcher", "run a scenario as separate processes and write DIR/summary.json"),
    "sim": ("sim_server.cli", "MuJoCo sim server (speaks the robot's LCM channels)"),
    "estimator": ("estimator.cli", "Kalman-filter state estimator (ROBOT_STATE -> STATE_ESTIMATE)"),
    "controller": ("controller.cli", "Quickster walking controller (STATE_ESTIMATE -> JOINT_COMMAND)"),
    "recorder": ("quickster_hil.recorder.cli", "record every channel of the bus to a Rerun .rrd"),
    "record": ("quickster_hil.recorder.rebuild", "rebuild a Rerun .rrd from an LCM log"),
    "inspect": ("quickster_hil.inspect", "summarise a run folder or an LCM log; --plot writes PNGs"),
    "bus-check": ("quickster_hil.bus_check", "check a live robot bus before connecting the controller"),
    "sweep": ("quickster_hil.sweep.cli", "run many full-stack runs (grid, bisection) on Ray; results.csv, report.md"),
}


def version() -> str:
    from importlib.metadata import PackageNotFoundError, version as installed

    try:
        return installed("quickster-hil")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown (not installed)"


def build_parser(argv: list[str]) -> tuple[argparse.ArgumentParser, str | None]:
    parser = argparse.ArgumentParser(prog="quickster-hil", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"quickster-hil {version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            mod = importlib.import_module(module)
            if name == "demo":
                mod.add_demo_arguments(p)
            else:
                mod.add_arguments(p)
            p.set_defaults(_main=mod.demo_main if name == "demo" else mod.main)
    return parser, chosen


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")  # never send traffic off this machine
    parser, chosen = build_parser(argv)
    if chosen not in SUBCOMMANDS:
        if chosen is None:
            parser.parse_args(argv)  # --version and --help end here
        parser.print_help()
        return 0 if chosen is None else 2
    args = parser.parse_args(argv)
    return int(args._main(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
