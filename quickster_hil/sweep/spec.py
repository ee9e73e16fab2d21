"""A sweep spec, loaded strictly from TOML: every error names the file and the key.

    scenario = "walk"          # any scenario `run` takes (a .toml path: relative to the spec)
    description = "..."        # optional, shown in report.md
    record = "full"            # "full" (recording.rrd + log.lcm), "lcm" (the log only), "none"
    timeout_s = 600            # optional, wall s per point (default 120 + 10 x the sim duration)
    [args]                     # fixed run arguments (run_args.py names them)
    vx = 0.5
    [grid]                     # axes: every combination, in file order
    push_direction_deg = [0, 90, 180, 270]
    [bisect]                   # at most one axis: the largest value that survives
    push_impulse_ns = { low = 10, high = 120, resolution = 5 }

A grid or bisection axis may also appear in [args] (the axis wins there), not in both [grid]
and [bisect]. A shipped spec is found by its name: `quickster-hil sweep push_map`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quickster_hil.config import ConfigError
from quickster_hil.sweep import run_args

SHIPPED = Path(__file__).resolve().parents[1] / "sweeps"  # quickster_hil/sweeps/*.toml
TOP_KEYS = ("scenario", "description", "record", "timeout_s", "args", "grid", "bisect")
RECORD_MODES = ("full", "lcm", "none")
BISECT_KEYS = ("low", "high", "resolution")


class SpecError(ConfigError):
    """A sweep spec that cannot run; the message names the file and key."""


@dataclass(frozen=True)
class BisectAxis:
    """Search [low, high] for the largest value that survives, until the bracket is <= resolution."""

    name: str
    low: float
    high: float
    resolution: float  # same unit as the axis


@dataclass(frozen=True)
class SweepSpec:
    path: Path  # the file it was read from
    scenario: str  # a built-in name or an absolute .toml path
    args: tuple[tuple[str, Any], ...]  # fixed run arguments, (name, value)
    grid: tuple[tuple[str, tuple[Any, ...]], ...]  # (axis, values), in file order
    bisect: BisectAxis | None = None
    record: str = "full"  # RECORD_MODES
    timeout_s: float | None = None  # wall s per point; None: from the point's duration
    description: str = ""

    @property
    def name(self) -> str:
        return self.path.stem

    @property
    def axes(self) -> list[str]:
        """Grid axes, then the bisection axis: the columns that tell the points apart."""
        return [a for a, _ in self.grid] + ([self.bisect.name] if self.bisect else [])


def resolve_path(name_or_path: str | Path) -> Path:
    """A spec file, or a shipped spec by name (push_map -> quickster_hil/sweeps/push_map.toml)."""
    path = Path(name_or_path)
    if path.is_file():
        return path.resolve()
    shipped = SHIPPED / f"{path.name.removesuffix('.toml')}.toml"
    if not path.suffix and shipped.is_file():
        return shipped
    known = ", ".join(sorted(p.stem for p in SHIPPED.glob("*.toml")))
    raise SpecError(f"{name_or_path}: no such spec file (shipped specs: {known})")


def load_spec(name_or_path: str | Path) -> SweepSpec:
    path = resolve_path(name_or_path)
    where = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{where}: invalid TOML: {exc}") from None
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise SpecError(f"{where}: unknown key '{unknown[0]}' (known: {', '.join(TOP_KEYS)})")
    spec = SweepSpec(path=path, scenario=_scenario(data, path), args=_args(data, where),
                     grid=_grid(data, where), bisect=_bisect(data, where), record=_record(data, where),
                     timeout_s=_timeout(data, where), description=_string(data, "description", where, ""))
    _check_axes(spec, where)
    return spec


def _string(data: dict, key: str, where: str, default: str | None = None) -> str:
    if key not in data:
        if default is None:
            raise SpecError(f"{where}: missing key '{key}'")
        return default
    if not isinstance(data[key], str):
        raise SpecError(f"{where}: '{key}' must be a string, got {data[key]!r}")
    return data[key]


def _scenario(data: dict, path: Path) -> str:
    scenario = _string(data, "scenario", str(path))
    beside = path.parent / scenario
    return str(beside.resolve()) if scenario.endswith(".toml") and beside.is_file() else scenario


def _record(data: dict, where: str) -> str:
    record = _string(data, "record", where, "full")
    if record not in RECORD_MODES:
        raise SpecError(f"{where}: 'record' must be one of {', '.join(RECORD_MODES)}, got {record!r}")
    return record


def _timeout(data: dict, where: str) -> float | None:
    value = data.get("timeout_s")
    if value is not None and (not _is_number(value) or value <= 0):
        raise SpecError(f"{where}: 'timeout_s' must be a number > 0, got {value!r}")
    return None if value is None else float(value)


def _table(data: dict, key: str, where: str) -> dict:
    table = data.get(key, {})
    if not isinstance(table, dict):
        raise SpecError(f"{where}: '{key}' must be a table ([{key}])")
    return table


def _check_name(name: str, section: str, where: str) -> None:
    try:
        run_args.check_name(name)
    except ConfigError as exc:
        raise SpecError(f"{where}: [{section}] {exc}") from None


def _args(data: dict, where: str) -> tuple[tuple[str, Any], ...]:
    table = _table(data, "args", where)
    for name, value in table.items():
        _check_name(name, "args", where)
        if isinstance(value, dict):
            raise SpecError(f"{where}: [args] '{name}' must be a value, not a table")
    return tuple(table.items())


def _grid(data: dict, where: str) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    axes = []
    for name, values in _table(data, "grid", where).items():
        _check_name(name, "grid", where)
        if not isinstance(values, list):
            raise SpecError(f"{where}: [grid] '{name}' must be an array of values, got {values!r}")
        if not values:
            raise SpecError(f"{where}: [grid] '{name}' has no values")
        if any(isinstance(v, (dict, list)) for v in values):
            raise SpecError(f"{where}: [grid] '{name}' values must be numbers, strings or booleans")
        if len(set(map(repr, values))) != len(values):
            raise SpecError(f"{where}: [grid] '{name}' repeats a value: {values}")
        axes.append((name, tuple(values)))
    return tuple(axes)


def _bisect(data: dict, where: str) -> BisectAxis | None:
    table = _table(data, "bisect", where)
    if not table:
        return None
    if len(table) > 1:
        raise SpecError(f"{where}: [bisect] holds one axis, got {', '.join(table)}")
    (name, bounds), = table.items()
    _check_name(name, "bisect", where)
    if not isinstance(bounds, dict):
        raise SpecError(f"{where}: [bisect] '{name}' must be {{ low = ..., high = ..., resolution = ... }}")
    unknown = sorted(set(bounds) - set(BISECT_KEYS))
    missing = [k for k in BISECT_KEYS if k not in bounds]
    if unknown or missing:
        problem = f"unknown key '{unknown[0]}'" if unknown else f"missing '{missing[0]}'"
        raise SpecError(f"{where}: [bisect] '{name}': {problem} (keys: {', '.join(BISECT_KEYS)})")
    for key in BISECT_KEYS:
        if not _is_number(bounds[key]):
            raise SpecError(f"{where}: [bisect] '{name}.{key}' must be a finite number, got {bounds[key]!r}")
    low, high, resolution = (float(bounds[k]) for k in BISECT_KEYS)
    if low >= high:
        raise SpecError(f"{where}: [bisect] '{name}': low ({low:g}) must be < high ({high:g})")
    if resolution <= 0:
        raise SpecError(f"{where}: [bisect] '{name}.resolution' must be > 0, got {resolution:g}")
    return BisectAxis(name, low, high, resolution)


def _check_axes(spec: SweepSpec, where: str) -> None:
    if spec.bisect and spec.bisect.name in dict(spec.grid):
        raise SpecError(f"{where}: '{spec.bisect.name}' is both a [grid] and the [bisect] axis")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
