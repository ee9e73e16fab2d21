"""`quickster-hil sim`: the MuJoCo sim server process (DESIGN §1, §3).

Exit codes: 0 after --duration or SIGINT/SIGTERM, 1 when no controller answered within
lockstep.startup_timeout, 2 for bad options or configuration.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path


from quickster_hil import cli_common
from quickster_hil.bus import Bus
from quickster_hil.config import ConfigError, dump_toml, load
from quickster_hil.robot import load_robot
from sim_server.config import SimConfig
from sim_server.mujoco_backend import MujocoBackend
from sim_server.node import RunOptions, SimNode, StartupTimeout


def add_arguments(parser: argparse.ArgumentParser) -> None:
    cli_common.add_common(parser)
    parser.add_argument("--config", default=None, help="sim TOML ([noise], [command], "
                        "[lockstep], [realtime], [damping]); default: built-in values")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config key, e.g. --set command.timeout=0.05")
    parser.add_argument("--realtime", action="store_true",
                        help="pace by the wall clock and use the latest command (default: lockstep)")
    parser.add_argument("--duration", type=float, default=None,
                        help="sim seconds to run, then exit (default: until SIGINT/SIGTERM)")
    parser.add_argument("--seed", type=int, default=None,
                        help="noise seed (overrides config 'seed')")
    parser.add_argument("--no-noise", action="store_true",
                        help="exact sensors (noise.enabled = false)")
    parser.add_argument("--viewer", action="store_true",
                        help="open MuJoCo's passive viewer (needs a display)")
    parser.add_argument("--write-config", default=None, metavar="PATH",
                        help="write the resolved sim config (TOML) to PATH (e.g. a run folder)")
    parser.add_argument("--quiet", action="store_true", help="no start-up banner")


def resolve_config(args: argparse.Namespace) -> SimConfig:
    """SimConfig from --config, --set, --seed and --no-noise (CLI flags win)."""
    overrides = cli_common.parse_overrides(args.set)
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.no_noise:
        overrides["noise.enabled"] = False
    return load(SimConfig, args.config, overrides)


def check_options(args: argparse.Namespace) -> None:
    if args.duration is not None and not (0.0 < args.duration <= 1e6):
        raise ConfigError(f"'--duration' must be in (0, 1e6] s, got {args.duration}")
    if args.viewer and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError("'--viewer' needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                          "run without --viewer, or record with `quickster-hil recorder`")


def main(args: argparse.Namespace) -> int:
    try:
        check_options(args)
        cfg = resolve_config(args)
        if args.write_config:
            Path(args.write_config).write_text(dump_toml(cfg))
        robot = load_robot(args.model)
        backend = MujocoBackend(robot, cfg)  # a bad MJCF raises ValueError
        bus = Bus(args.lcm_url)
    except (ConfigError, OSError, ValueError, SystemExit) as exc:  # TOMLDecodeError too
        print(f"[sim] error: {exc}", file=sys.stderr)
        return 2
    try:
        return _serve(args, cfg, robot, backend, bus)
    finally:
        backend.close()


def _serve(args, cfg: SimConfig, robot, backend: MujocoBackend, bus: Bus) -> int:
    options = RunOptions(realtime=args.realtime, duration=args.duration)
    node = SimNode(backend, bus, cfg, options, robot.config.base_body)

    def stop(_signum, _frame) -> None:
        node.stop_requested = True

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    if args.viewer:
        backend.open_viewer()
    if not args.quiet:
        print(_banner(args, cfg, robot, backend), file=sys.stderr, flush=True)
    code = 0
    try:
        node.run()
    except StartupTimeout as exc:
        print(f"[sim] error: {exc}", file=sys.stderr)
        code = 1
    node.heartbeat.maybe_send(backend.utime, "exiting" if code == 0 else "error: startup timeout",
                              force=True)
    print(node.summary(), file=sys.stderr, flush=True)
    return code



def _banner(args, cfg: SimConfig, robot, backend: MujocoBackend) -> str:
    mode = "real time" if args.realtime else "lockstep"
    noise = f"noise on (seed {cfg.seed})" if cfg.noise.enabled else "noise off"
    source = f", config {args.config}" if args.config else ""
    faults = cfg.faults
    extras = [f"faults: drop {faults.state_drop_fraction:.1%} of ROBOT_STATE, command latency "
              f"0-{faults.command_latency_max * 1e3:g} ms"] if (faults.state_drop_fraction or faults.command_latency_max) else []
    if backend.mismatch is not None:
        extras.append(backend.mismatch.describe())
    return "".join([f"[sim] {robot.config.name}: {mode}, {noise}, {args.lcm_url}{source}; "
                    f"waiting for JOINT_COMMAND"] + [f"\n[sim] {e}" for e in extras])
