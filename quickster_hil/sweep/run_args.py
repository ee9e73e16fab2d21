"""Spec argument names -> `quickster-hil run` command-line arguments, checked before anything runs.

Names (a spec's [args], [grid] and [bisect] keys):
- the run CLI's own options by their dest name: `vx`, `duration`, `state_source`, `seed`,
  `realtime`, `no_recorder`, `fall_height`, ... (`out`, `quiet`, `lcm_url`, `process_cmd` are the
  sweep's, and each point has a private bus of its own);
- one push: `push_time_s`, `push_force_n` or `push_impulse_ns` (N s = force x duration),
  `push_direction_deg` (default 0 = forward), `push_duration_s` (default 0.1 s);
- one terrain change: `terrain_time_s` and `terrain_height_m` or `terrain_drop_m` (a drop of
  that many metres: height = -drop, so "the largest that survives" is a bisection on it);
- any config key of a process, dotted: `controller.walking.alip.lam`, `sim.noise.enabled`,
  `estimator.contact.track_cop` become `--controller-set walking.alip.lam=VALUE` etc.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
from functools import lru_cache
from typing import Any

from quickster_hil.config import ConfigError
from quickster_hil.process_plan import CONFIG_HOOK, PROCESS_MODULES

PUSH_KEYS = ("push_time_s", "push_force_n", "push_impulse_ns", "push_direction_deg", "push_duration_s")
TERRAIN_KEYS = ("terrain_time_s", "terrain_height_m", "terrain_drop_m")
DEFAULT_PUSH_DURATION_S = 0.1  # s, as tools/push_recovery.py and the README's push tables
NOT_FROM_SPECS = {"help", "scenario", "out", "quiet", "lcm_url", "process_cmd", "push", "terrain",
                  "sim_set", "estimator_set", "controller_set"}


@lru_cache(maxsize=1)
def run_parser() -> argparse.ArgumentParser:
    """The `quickster-hil run` parser itself (so a spec takes exactly what `run` takes)."""
    from quickster_hil import launcher

    parser = argparse.ArgumentParser(prog="quickster-hil run", exit_on_error=False, add_help=False)
    launcher.add_arguments(parser)
    return parser


@lru_cache(maxsize=1)
def run_options() -> dict[str, argparse.Action]:
    """dest -> action of every run option a spec may set."""
    return {a.dest: a for a in run_parser()._actions if a.dest not in NOT_FROM_SPECS}


def known_names() -> list[str]:
    return sorted(run_options()) + list(PUSH_KEYS) + list(TERRAIN_KEYS) + [f"{p}.KEY" for p in PROCESS_MODULES]


def check_name(name: str) -> None:
    """Raise ConfigError unless `name` is a run option, an event key or a known config key."""
    process, dot, key = name.partition(".")
    if dot:
        if process not in PROCESS_MODULES:
            raise ConfigError(f"'{name}': config keys start with {', '.join(PROCESS_MODULES)}")
        check_config_key(process, key)
    elif name not in run_options() and name not in PUSH_KEYS + TERRAIN_KEYS:
        raise ConfigError(f"unknown run argument '{name}' (known: {', '.join(known_names())})")


@lru_cache(maxsize=None)
def default_config(process: str):
    """The process's resolved default config, as its own CLI module resolves it."""
    module = importlib.import_module(PROCESS_MODULES[process])
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return getattr(module, CONFIG_HOOK)(parser.parse_args([]))


def check_config_key(process: str, dotted: str) -> None:
    """Raise ConfigError unless `dotted` names a value of the process's config dataclass (a key of a
    table field is any name: such tables are open, e.g. per-joint gains)."""
    node: Any = default_config(process)
    path: list[str] = []
    for part in dotted.split("."):
        if dataclasses.is_dataclass(node):
            names = [f.name for f in dataclasses.fields(node)]
            if part not in names:
                where = ".".join(path) or "the top level"
                raise ConfigError(f"unknown {process} config key '{dotted}' (known under {where}: "
                                  f"{', '.join(names)})")
            node = getattr(node, part)
        elif isinstance(node, dict):
            node = node.get(part)
        else:
            raise ConfigError(f"unknown {process} config key '{dotted}': '{'.'.join(path)}' is a value, not a table")
        path.append(part)
    if dataclasses.is_dataclass(node):
        raise ConfigError(f"{process} config key '{dotted}' is a table, not a value")


def toml_value(value: Any) -> str:
    """A value as the --set parser reads it (TOML): strings quoted, booleans lower case."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def _option_args(name: str, value: Any) -> list[str]:
    action = run_options()[name]
    flag = action.option_strings[0]
    if isinstance(action, argparse._StoreTrueAction):
        if not isinstance(value, bool):
            raise ConfigError(f"'{name}' must be true or false, got {value!r}")
        return [flag] if value else []
    if isinstance(action, argparse._AppendAction):
        values = value if isinstance(value, list) else [value]
        return [a for v in values for a in (flag, str(v))]
    return [flag, str(value)]


def push_argument(args: dict[str, Any]) -> str | None:
    """`--push T,FORCE_N,DIRECTION_DEG,DURATION_S` from the push_* keys (None if there are none)."""
    given = {k: args[k] for k in PUSH_KEYS if k in args}
    if not given:
        return None
    if "push_time_s" not in given:
        raise ConfigError(f"a push needs 'push_time_s' (given: {', '.join(given)})")
    if ("push_force_n" in given) == ("push_impulse_ns" in given):
        raise ConfigError("a push needs exactly one of 'push_force_n' and 'push_impulse_ns'")
    duration = float(given.get("push_duration_s", DEFAULT_PUSH_DURATION_S))
    force = given["push_force_n"] if "push_force_n" in given else float(given["push_impulse_ns"]) / duration
    return f"{given['push_time_s']},{force!r},{given.get('push_direction_deg', 0.0)},{duration!r}"


def terrain_argument(args: dict[str, Any]) -> str | None:
    """`--terrain T,HEIGHT_M` from the terrain_* keys (None if there are none)."""
    given = {k: args[k] for k in TERRAIN_KEYS if k in args}
    if not given:
        return None
    if "terrain_time_s" not in given:
        raise ConfigError(f"a terrain change needs 'terrain_time_s' (given: {', '.join(given)})")
    if ("terrain_height_m" in given) == ("terrain_drop_m" in given):
        raise ConfigError("a terrain change needs exactly one of 'terrain_height_m' and 'terrain_drop_m'")
    height = given["terrain_height_m"] if "terrain_height_m" in given else -float(given["terrain_drop_m"])
    return f"{given['terrain_time_s']},{height!r}"


def run_argv(scenario: str, args: dict[str, Any]) -> list[str]:
    """`run SCENARIO ...` arguments (without --out, --quiet and the recorder flag) for one point."""
    argv = ["run", scenario]
    for name, value in sorted(args.items()):
        process, dot, key = name.partition(".")
        if dot:
            argv += [f"--{process}-set", f"{key}={toml_value(value)}"]
        elif name in run_options():
            argv += _option_args(name, value)
    for flag, text in (("--push", push_argument(args)), ("--terrain", terrain_argument(args))):
        if text is not None:
            argv += [flag, text]
    return argv


def parse_run_argv(argv: list[str]) -> argparse.Namespace:
    """Parse `run ...` arguments as `run` would (with a placeholder --out); ConfigError if it refuses."""
    try:
        return run_parser().parse_args(argv[1:] + ["--out", "unused"])
    except (argparse.ArgumentError, argparse.ArgumentTypeError) as exc:
        raise ConfigError(str(exc)) from None
