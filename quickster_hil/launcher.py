"""`quickster-hil run SCENARIO --out DIR` and `quickster-hil demo` (DESIGN §8).

Starts the processes of the plan (process_plan.py) as separate OS processes on one LCM URL,
waits until each is ready, plays the scenario (WALKING_COMMAND timeline, pushes, terrain) paced
by the sim time seen on SIM_TRUTH, stops everything in order and writes DIR/summary.json.
Exit code: 0 done (a fall is a result, not an error), 1 a process failed or the run stalled,
2 bad arguments, 130 interrupted by SIGINT/SIGTERM/SIGHUP (the summary is still written).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from datetime import datetime
from pathlib import Path

from quickster_hil import channels, scenarios
from quickster_hil.bus import Bus
from quickster_hil.cli_common import add_common
from quickster_hil.config import ConfigError, dump_toml
from quickster_hil.lcm_url import URL_ENV, BadUrl, PrivateBus, require_local, reserve_private_bus
from quickster_hil.launch_session import Interrupted, RunFailed, Session
from quickster_hil.process_plan import (RESTARTABLE, RunOptions, full_plan, parse_process_cmd,
                                        process_specs, write_process_configs)
from quickster_hil.processes import ProcessSpec
from quickster_hil.robot import load_robot
from quickster_hil.summary import human_summary

RESEND_PERIOD_S = 0.1  # s of sim time between repeats of the current WALKING_COMMAND (UDP)
# s of sim time a push or terrain change is sent before it starts: margin for the launcher lagging
# behind a fast lockstep sim; its heading is extrapolated over it (summary: pushes[].applied_at_s)
EVENT_LEAD_S = 0.5
# s listened for on a bus given by --lcm-url before anything starts: heartbeats come at 10 Hz,
# a waiting lockstep sim re-sends its first tick every 50 ms, a robot driver sends at 1 kHz
PROBE_S = 0.5


class Dispatcher:
    """Sends the scenario to the bus, paced by sim time: each WALKING_COMMAND ahead of time with
    utime = its start (repeated while it is the latest), each push/terrain change once, a little
    ahead. A push's world direction uses the heading predicted for its start time."""

    def __init__(self, bus: Bus, scenario: scenarios.Scenario):
        self.bus = bus
        self.timeline = scenario.timeline
        self.lead_s = scenarios.command_lead_s(self.timeline)
        self.pushes = scenario.push_list
        self.terrain = scenario.terrain_list
        self.sent: scenarios.CommandSegment | None = None
        self.next_resend_s = -math.inf
        self.push_angles_rad: dict[float, float] = {}  # push t_s -> world direction sent

    def update(self, t_s: float | None, heading: float, heading_rate: float) -> None:
        now = 0.0 if t_s is None else t_s
        segment = scenarios.command_to_send(self.timeline, now, self.lead_s)
        if segment is not self.sent or now >= self.next_resend_s:
            self.bus.publish(channels.WALKING_COMMAND, scenarios.walking_command(segment))
            self.sent, self.next_resend_s = segment, now + RESEND_PERIOD_S
        if t_s is None:
            return  # the robot's heading is unknown until the first SIM_TRUTH
        while self.pushes and self.pushes[0].t_s - EVENT_LEAD_S <= t_s:
            push = self.pushes.pop(0)
            predicted = heading + heading_rate * max(0.0, push.t_s - t_s)
            self.bus.publish(channels.SIM_DISTURBANCE, scenarios.push_disturbance(push, predicted))
            self.push_angles_rad[push.t_s] = scenarios.push_direction_in_world(push, predicted)
        while self.terrain and self.terrain[0].t_s - EVENT_LEAD_S <= t_s:
            self.bus.publish(channels.SIM_DISTURBANCE, scenarios.terrain_disturbance(self.terrain.pop(0)))


# --- arguments -------------------------------------------------------------------------------

def _add_scenario_options(parser: argparse.ArgumentParser, speeds: bool) -> None:
    parser.add_argument("--duration", type=float, help="s of sim time (default: the scenario's)")
    if speeds:
        parser.add_argument("--vx", type=float, help=f"m/s forward (walk; default {scenarios.WALK_DEFAULT_VX})")
        parser.add_argument("--vy", type=float, help="m/s to the left (walk)")
        parser.add_argument("--yaw-rate", type=float, help="rad/s counter-clockwise (walk)")
    parser.add_argument("--step-width", type=float, help="m, lateral foot spacing (default: the controller's)")
    parser.add_argument("--push", action="append", type=scenarios.parse_push, default=[],
                        metavar="T,FORCE_N,DIRECTION_DEG,DURATION_S",
                        help="push at the pelvis at sim time T; direction 0 = forward, 90 = left of the "
                             "heading at push time (repeatable)")
    parser.add_argument("--terrain", action="append", type=scenarios.parse_terrain, default=[],
                        metavar="T,HEIGHT_M", help="floor height under the robot from sim time T (repeatable)")


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    add_common(parser, private_bus=True)
    parser.add_argument("--state-source", choices=("estimate", "truth"), default="estimate",
                        help="what the controller reads (the estimator runs either way)")
    parser.add_argument("--realtime", action="store_true", help="pace the sim by the wall clock (default: lockstep)")
    parser.add_argument("--seed", type=int, help="sim random seed")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    for name in ("sim", "estimator", "controller"):
        parser.add_argument(f"--{name}-set", action="append", default=[], metavar="KEY=VALUE",
                            help=f"config override passed to the {name} (repeatable)")
    parser.add_argument("--no-recorder", action="store_true", help="skip the Rerun recorder (fast tests)")
    parser.add_argument("--fall-grace", type=float, default=1.0, help="s of sim time to keep running after a fall")
    parser.add_argument("--fall-height", type=float,
                        help="m, base height above the floor below which the robot has fallen "
                             "(default: 0.55 x the robot's standing base height)")
    parser.add_argument("--startup-timeout", type=float, default=90.0, help="s to wait for each start stage")
    parser.add_argument("--stall-timeout", type=float, default=20.0,
                        help="s of wall time without sim progress or a process heartbeat before giving up")
    parser.add_argument("--heartbeat-timeout", type=float, default=0.4,
                        help="s without a heartbeat before a process is reported silent (a warning; "
                             "--stall-timeout ends the run)")
    parser.add_argument("--restart", action="append", default=[], choices=RESTARTABLE, metavar="NAME",
                        help="restart this process (estimator, controller) when it dies and keep the run "
                             "going; deaths and returns are reported and listed in summary.json "
                             "process_events (repeatable)")
    parser.add_argument("--process-cmd", action="append", default=[], metavar="NAME=COMMAND",
                        help="developer override: run COMMAND as process NAME (logger, recorder, sim, "
                             "estimator, controller); placeholders {python} {lcm_url} {model} {out} "
                             "{state_source}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help="stand | walk | demo | a scenario .toml (e.g. an earlier DIR/scenario.toml)")
    parser.add_argument("--out", required=True, type=Path, help="output folder")
    _add_scenario_options(parser, speeds=True)
    _add_run_options(parser)


def add_demo_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, help="output folder (default: a fresh runs/demo-TIMESTAMP)")
    _add_scenario_options(parser, speeds=False)
    _add_run_options(parser)


def run_options(args: argparse.Namespace, url: str) -> RunOptions:
    return RunOptions(
        lcm_url=url, model=str(Path(args.model).resolve()), state_source=args.state_source,
        realtime=args.realtime, seed=args.seed, sim_set=tuple(args.sim_set),
        estimator_set=tuple(args.estimator_set), controller_set=tuple(args.controller_set),
        recorder=not args.no_recorder, process_cmd=parse_process_cmd(args.process_cmd),
        startup_timeout_s=args.startup_timeout, stall_timeout_s=args.stall_timeout,
        fall_grace_s=args.fall_grace, fall_height_m=args.fall_height, restart=tuple(args.restart),
        heartbeat_timeout_s=args.heartbeat_timeout)


def scenario_from(args: argparse.Namespace, name: str) -> scenarios.Scenario:
    return scenarios.build(name, duration_s=args.duration, vx=getattr(args, "vx", None),
                           vy=getattr(args, "vy", None), yaw_rate=getattr(args, "yaw_rate", None),
                           step_width=args.step_width, pushes=tuple(args.push), terrain=tuple(args.terrain))


# --- running ---------------------------------------------------------------------------------

def prepare(scenario: scenarios.Scenario, options: RunOptions, out_dir: Path) -> list[ProcessSpec]:
    """Create DIR, write the resolved configs of this run into it, return the process plan
    (the recorder embeds the configs). Raises ConfigError for a configuration that cannot run."""
    (out_dir / "logs").mkdir(parents=True, exist_ok=True)
    robot = load_robot(options.model)
    files = {"scenario.toml": scenario, "run.toml": options, "robot.toml": robot.config}
    for name, value in files.items():
        (out_dir / name).write_text(dump_toml(value))
    specs = process_specs(options, out_dir)
    config_files = [out_dir / name for name in files] + write_process_configs(specs, out_dir)
    return full_plan(options, out_dir, specs, config_files)


def run(scenario: scenarios.Scenario, options: RunOptions, out_dir: Path, plan: list[ProcessSpec],
        quiet: bool = False, probe_s: float = 0.0) -> int:
    """Run `scenario` with the children of `plan` (see prepare) into out_dir; first listen for
    probe_s seconds and start nothing if the bus is in use."""
    session = Session(scenario, options, out_dir, plan)
    session.progress_stream = None if quiet or not sys.stdout.isatty() else sys.stdout
    dispatcher = Dispatcher(session.bus, scenario)
    previous = _catch_signals(session)
    outcome, error = "error", None
    if not quiet:
        print(f"quickster-hil: {scenario.name} on {options.lcm_url}, writing to {out_dir}", flush=True)
    try:
        if probe_s > 0:
            session.probe(probe_s)
        session.start()
        outcome = session.play(dispatcher.update)
    except Interrupted:
        outcome = "interrupted"
    except RunFailed as exc:
        error = exc
    finally:
        session.stop()
        _restore_signals(previous)
    summary = session.summary(outcome, error, dispatcher.push_angles_rad)
    summary["warnings"] = dict(session.warnings.counts)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if error is not None:
        print(f"quickster-hil run: {error}", file=sys.stderr)
    if not quiet:
        print(human_summary(summary, out_dir))
        if session.warnings.counts:
            print(session.warnings.summary())
    return {"completed": 0, "fell": 0, "interrupted": 130}.get(outcome, 1)


def choose_bus(url: str | None) -> tuple[str, PrivateBus | None]:
    """(URL, its reservation): --lcm-url, else $QUICKSTER_LCM_URL, else a private bus held by
    this process (released when it exits). Raises BadUrl for a URL a run cannot use."""
    url = url or os.environ.get(URL_ENV)
    if url:
        return str(require_local(url)), None
    bus = reserve_private_bus()
    return bus.url, bus


def _run_cli(args: argparse.Namespace, name: str, out_dir: Path) -> int:
    out_dir = out_dir.resolve()
    command = getattr(args, "command", "run")
    try:
        url, reservation = choose_bus(args.lcm_url)
    except (BadUrl, OSError) as exc:
        print(f"quickster-hil {command}: {exc}", file=sys.stderr)
        return 2
    try:
        scenario = scenario_from(args, name)
        options = run_options(args, url)
        plan = prepare(scenario, options, out_dir)
    except ConfigError as exc:
        print(f"quickster-hil {command}: {exc}", file=sys.stderr)
        return 2
    try:
        return run(scenario, options, out_dir, plan, quiet=args.quiet,
                   probe_s=0.0 if reservation is not None else PROBE_S)
    finally:
        if reservation is not None:
            reservation.release()


def _catch_signals(session: Session):
    handler = lambda *_: session.interrupt()  # noqa: E731
    return {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}


def _restore_signals(previous) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def main(args: argparse.Namespace) -> int:
    return _run_cli(args, args.scenario, args.out)


def fresh_demo_dir(root: Path = Path("runs")) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    path, n = root / f"demo-{stamp}", 1
    while path.exists():
        n += 1
        path = root / f"demo-{stamp}-{n}"
    return path


def demo_main(args: argparse.Namespace) -> int:
    """The scripted tour in lockstep (unless --realtime), into a fresh folder."""
    out_dir = (args.out or fresh_demo_dir()).resolve()
    code = _run_cli(args, "demo", out_dir)
    if not args.quiet and code == 0:
        print(f"\ndemo written to {out_dir}")
        if not args.no_recorder:
            print(f"open it with:  rerun {out_dir / 'recording.rrd'}")
    return code
