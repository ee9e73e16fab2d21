"""The launcher's process plan: which children `quickster-hil run` starts, in which order, with
which command lines, and the resolved configuration it writes next to the outputs.

Default plan (start stage / stop order):
    logger      lcm-logger -> DIR/log.lcm              0 / 3  (first up, last down: misses nothing)
    recorder    quickster-hil recorder -> .rrd        1 / 2  (unless --no-recorder)
    estimator   quickster-hil estimator               1 / 1  (always, even with --state-source truth)
    sim         quickster-hil sim                     2 / 1  (with the controller: the sim gives up
    controller  quickster-hil controller              2 / 0   if no command comes in time; the
                                                              controller stops first: it sends
                                                              damping while the sim still answers)

Developer override: `--process-cmd NAME=COMMAND` replaces one child's command line (split
like a shell would, not run through one) with placeholders {python} {lcm_url} {model} {out}
{state_source}; e.g. the PD-hold test responder as the controller:
    --process-cmd 'controller={python} tests/helpers/pd_responder.py --lcm-url {lcm_url}'
The command must exec the process itself (its heartbeat pid must be the child's pid).

Priorities: in a real-time run the robot side (sim, estimator, controller) starts at niceness
REALTIME_NICE (privileged users only, as the sim's own `realtime.nice`; otherwise each child's log
says so). The logger always starts under SCHED_RR (LOGGER_RR_PRIORITY; LOGGER_NICE where that is
refused): lcm-logger takes each message from LCM's receive queue, which holds 30 messages (not
settable from its command line) and drops the rest, so a logger that waits ~10 ms for a busy CPU
loses messages. Measured, 1 s lockstep runs: 4 of 6 lost 3-18 estimates at the launcher's
niceness, 1 of 6 at niceness -5, 0 of 8 under SCHED_RR. (The kernel's RT throttling keeps 5 % of
the CPU for everything else; lcm-logger needs ~7 % of one core and never spins.)
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import re
import shlex
import shutil
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import lcm

from quickster_hil.bus import with_receive_buffer
from quickster_hil.cli_common import parse_overrides
from quickster_hil.config import ConfigError, dump_toml
from quickster_hil.processes import ProcessSpec

PROCESS_NAMES = ("logger", "recorder", "sim", "estimator", "controller")
# Children `--restart` may restart: they keep no run output of their own (a restarted logger or
# recorder would truncate log.lcm / the .rrd; a restarted sim would restart sim time).
RESTARTABLE = ("estimator", "controller")
# A process CLI module that exposes `resolve_config(args) -> config dataclass` (args parsed by
# its own add_arguments) gets its resolved config written to DIR/NAME.toml by the launcher.
CONFIG_HOOK = "resolve_config"
PROCESS_MODULES = {"sim": "sim_server.cli", "estimator": "estimator.cli", "controller": "controller.cli"}
PLACEHOLDER = re.compile(r"\{(\w+)\}")
REALTIME_NICE = -10  # the robot side in a real-time run (the sim's realtime.nice default)
LOGGER_RR_PRIORITY = 1  # lcm-logger, always (the lowest real-time priority)
LOGGER_NICE = -5  # and its niceness, which counts where SCHED_RR is refused


@dataclass(frozen=True)
class RunOptions:
    """Everything `run` was asked for besides the scenario (written to DIR/run.toml)."""

    lcm_url: str
    model: str
    state_source: str = "estimate"  # "estimate" | "truth"
    realtime: bool = False
    seed: int | None = None
    sim_set: tuple[str, ...] = ()  # KEY=VALUE overrides passed to the sim
    estimator_set: tuple[str, ...] = ()
    controller_set: tuple[str, ...] = ()
    recorder: bool = True
    process_cmd: dict[str, str] = field(default_factory=dict)  # developer overrides, NAME -> command
    startup_timeout_s: float = 90.0  # s, per start stage
    stall_timeout_s: float = 20.0  # s of wall time without sim progress or a heartbeat -> error
    fall_grace_s: float = 1.0  # s of sim time to keep running after a fall
    fall_height_m: float | None = None  # m, None: a fraction of the robot's standing base height
    restart: tuple[str, ...] = ()  # children restarted when they die (RESTARTABLE), the run goes on
    max_restarts: int = 3  # per child and run; one more death ends the run
    heartbeat_timeout_s: float = 0.4  # s without a heartbeat before a child is reported silent

    def __post_init__(self) -> None:
        bad = sorted(set(self.restart) - set(RESTARTABLE))
        if bad:
            raise ConfigError(f"--restart: {bad[0]!r} cannot be restarted (only {', '.join(RESTARTABLE)})")
        if not 0.15 <= self.heartbeat_timeout_s <= 60.0:
            raise ConfigError(f"--heartbeat-timeout must be in [0.15, 60] s (heartbeats come at 10 Hz), "
                              f"got {self.heartbeat_timeout_s}")
        if self.state_source not in ("estimate", "truth"):
            raise ConfigError(f"'state_source' must be 'estimate' or 'truth', got {self.state_source!r}")
        unknown = sorted(set(self.process_cmd) - set(PROCESS_NAMES))
        if unknown:
            raise ConfigError(f"--process-cmd: unknown process {unknown[0]!r} (known: {', '.join(PROCESS_NAMES)})")
        for option in ("sim_set", "estimator_set", "controller_set"):
            try:  # KEY=VALUE with a TOML value, checked up front
                parse_overrides(list(getattr(self, option)))
            except (SystemExit, ValueError) as exc:
                raise ConfigError(f"--{option.replace('_', '-')}: {exc}") from None


def parse_process_cmd(items: list[str] | None) -> dict[str, str]:
    out = {}
    for item in items or []:
        name, sep, command = item.partition("=")
        if not sep or not command.strip():
            raise ConfigError(f"--process-cmd expects NAME=COMMAND, got {item!r}")
        out[name.strip()] = command
    return out


def expand(command: str, fields: dict[str, str]) -> tuple[str, ...]:
    """Split a command line like a shell and fill in its {placeholders}."""
    def fill(match: re.Match) -> str:
        if match.group(1) not in fields:
            raise ConfigError(f"--process-cmd: unknown placeholder {{{match.group(1)}}} "
                              f"(known: {', '.join('{' + k + '}' for k in fields)})")
        return fields[match.group(1)]
    return tuple(PLACEHOLDER.sub(fill, token) for token in shlex.split(command))




def lcm_logger_executable() -> str:
    """The lcm wheel's lcm-logger binary itself. Its console script on PATH is a Python wrapper
    that runs the binary as a grandchild: that would escape the parent-death signal, and the
    pid would not be the one that owns the LCM socket."""
    binary = (Path(lcm.LCM_BIN_DIR) / "lcm-logger").resolve()
    return str(binary) if binary.exists() else (shutil.which("lcm-logger") or "lcm-logger")



def _quickster(*args: str) -> tuple[str, ...]:
    return (sys.executable, "-m", "quickster_hil", *args)


def _settings(options: tuple[str, ...], config_path: Path | None) -> tuple[str, ...]:
    if config_path is not None:
        return ("--config", str(config_path))
    return tuple(arg for item in options for arg in ("--set", item))


def process_specs(o: RunOptions, out_dir: Path) -> list[ProcessSpec]:
    """The robot-side children (sim, estimator, controller), --process-cmd applied."""
    common = ("--lcm-url", o.lcm_url, "--model", o.model)
    sim_flags = (("--realtime",) if o.realtime else ()) + (("--seed", str(o.seed)) if o.seed is not None else ())
    nice = REALTIME_NICE if o.realtime else None
    specs = [
        ProcessSpec("estimator", _quickster("estimator", *common, *_sets(o.estimator_set)), "heartbeat", 1, 1, 5.0,
                    nice),
        ProcessSpec("sim", _quickster("sim", *common, *sim_flags, *_sets(o.sim_set)), "heartbeat", 2, 1, 5.0, nice),
        ProcessSpec("controller", _quickster("controller", *common, "--state-source", o.state_source,
                                             *_sets(o.controller_set)), "heartbeat", 2, 0, 5.0, nice),
    ]
    return _overridden(specs, o, out_dir)


def full_plan(o: RunOptions, out_dir: Path, specs: list[ProcessSpec], config_files: list[Path]) -> list[ProcessSpec]:
    """Logger and recorder around the robot-side children; the recorder embeds config_files."""
    logger = ProcessSpec("logger", (lcm_logger_executable(), f"--lcm-url={with_receive_buffer(o.lcm_url)}", "--force",
                                    str(out_dir / "log.lcm")), "lcm_socket", 0, 3, 5.0, LOGGER_NICE, LOGGER_RR_PRIORITY)
    recorder = ProcessSpec("recorder", _quickster("recorder", "--out", str(out_dir / "recording.rrd"),
                                                  "--lcm-url", o.lcm_url, "--model", o.model,
                                                  *(a for f in config_files for a in ("--config-file", str(f)))),
                           "heartbeat", 1, 2, 30.0)
    return _overridden([logger] + ([recorder] if o.recorder else []), o, out_dir) + specs


def _sets(items: tuple[str, ...]) -> tuple[str, ...]:
    return tuple(arg for item in items for arg in ("--set", item))


def _overridden(specs: list[ProcessSpec], o: RunOptions, out_dir: Path) -> list[ProcessSpec]:
    fields = {"python": sys.executable, "lcm_url": o.lcm_url, "model": o.model, "out": str(out_dir),
              "state_source": o.state_source}
    return [replace(spec, argv=expand(o.process_cmd[spec.name], fields)) if spec.name in o.process_cmd
            else spec for spec in specs]


def write_process_configs(specs: list[ProcessSpec], out_dir: Path,
                          modules: dict[str, str] = PROCESS_MODULES) -> list[Path]:
    """DIR/NAME.toml for each standard child whose CLI module has `resolve_config(args)`: its
    own parser reads the child's own arguments, so the file is exactly what the child runs."""
    written = []
    for spec in specs:
        module = _cli_module(modules.get(spec.name)) if spec.argv[1:4] == ("-m", "quickster_hil", spec.name) else None
        hook = getattr(module, CONFIG_HOOK, None)
        if hook is None:
            continue
        parser = argparse.ArgumentParser(prog=f"quickster-hil {spec.name}", exit_on_error=False)
        module.add_arguments(parser)
        try:
            args = parser.parse_args(list(spec.argv[4:]))
        except (argparse.ArgumentError, SystemExit) as exc:
            raise ConfigError(f"{spec.name}: cannot parse its arguments {list(spec.argv[4:])}: {exc}") from None
        try:
            resolved = hook(args)
        except ConfigError as exc:
            raise ConfigError(f"{spec.name} config: {exc}") from None
        path = out_dir / f"{spec.name}.toml"
        path.write_text(dump_toml(resolved))
        written.append(path)
    return written


def _cli_module(module_name: str | None):
    """The process's CLI module, None if it does not exist (yet). One that fails to import is
    left to fail in its own process, where the launcher reports it with its log."""
    if module_name is None:
        return None
    try:
        if importlib.util.find_spec(module_name) is None:
            return None
        return importlib.import_module(module_name)
    except Exception as exc:  # noqa: BLE001 - reported; the child will show the details
        print(f"[launcher] cannot import {module_name} ({type(exc).__name__}: {exc}); "
              f"its resolved config is not written", file=sys.stderr)
        return None
