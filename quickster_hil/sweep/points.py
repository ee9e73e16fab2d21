"""Points of a sweep: the grid's combinations, each bisection's probes, and their keys.

A point is one `quickster-hil run`; its key is a hash of its run arguments (scenario, options,
push, terrain, config overrides; not the recording flags), so a later sweep into the same
folder recognises a finished point whatever spec it came from.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from typing import Any

from quickster_hil import scenarios
from quickster_hil.config import ConfigError
from quickster_hil.sweep import run_args
from quickster_hil.sweep.spec import BisectAxis, SpecError, SweepSpec

SLUG_LENGTH = 80  # characters of axis=value text in a point's folder name, before its key


@dataclass(frozen=True)
class Point:
    values: tuple[tuple[str, Any], ...]  # (axis, value): the grid's, then the bisection's
    argv: tuple[str, ...]  # `run SCENARIO ...`, without --out, --quiet and recorder flags
    duration_s: float  # s of sim time
    event_s: float | None  # s, sim time of the push or terrain change (None: neither)

    @property
    def key(self) -> str:
        return hashlib.sha1(json.dumps(self.argv).encode()).hexdigest()[:12]

    @property
    def folder(self) -> str:
        """The point's folder under DIR/points: readable axis=value text, then its key."""
        text = "_".join(f"{name.rsplit('.', 1)[-1]}={_short(v)}" for name, v in self.values)
        slug = re.sub(r"[^A-Za-z0-9=.+-]+", "-", text)[:SLUG_LENGTH] or "point"
        return f"{slug}-{self.key}"


def _short(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def make_point(spec: SweepSpec, values: dict[str, Any]) -> Point:
    """The point of `values` (axis -> value) with the spec's fixed args; SpecError (naming the
    spec file and the axes) if `run` would refuse its arguments or its scenario."""
    merged = {**dict(spec.args), **values}
    try:
        argv = run_args.run_argv(spec.scenario, merged)
        parsed = run_args.parse_run_argv(argv)
        from quickster_hil.launcher import scenario_from

        scenario = scenario_from(parsed, spec.scenario)
    except ConfigError as exc:
        at = ", ".join(f"{k} = {v!r}" for k, v in values.items())
        fixed = ", ".join(f"{k} = {v!r}" for k, v in spec.args if k not in values)
        where = f"at {at}" + (f" (with [args] {fixed})" if fixed else "") if at else f"[args] {fixed}"
        raise SpecError(f"{spec.path}: {where}: {exc}") from None
    return Point(tuple(values.items()), tuple(argv), scenario.duration_s, _event_time(scenario))


def _event_time(scenario: scenarios.Scenario) -> float | None:
    times = [p.t_s for p in scenario.push_list] + [c.t_s for c in scenario.terrain_list]
    return min(times) if times else None


def grid_values(spec: SweepSpec) -> list[dict[str, Any]]:
    """Every combination of the grid axes (one empty combination without a grid)."""
    names = [name for name, _ in spec.grid]
    return [dict(zip(names, combo)) for combo in itertools.product(*(values for _, values in spec.grid))]


def expand(spec: SweepSpec) -> list[dict[str, Any]]:
    """The grid's combinations, each checked by building its point(s) now: a grid point as it is,
    a bisection group at its low and high bound. Raises SpecError before anything runs."""
    groups = grid_values(spec)
    for values in groups:
        if spec.bisect is None:
            make_point(spec, values)
        else:
            for bound in (spec.bisect.low, spec.bisect.high):
                make_point(spec, {**values, spec.bisect.name: bound})
    return groups


class Bisection:
    """The largest value in [low, high] that survives, to the axis's resolution.

    Probes high first (if it survives, the answer is >= high); then halves the bracket between
    the largest value seen to survive (at first low, not yet probed) and the smallest seen to
    fail, on the lattice low + k * resolution, until the two are <= resolution apart. low is
    probed only if nothing above it survived. Assumes survival is monotonic in the value."""

    def __init__(self, axis: BisectAxis):
        self.axis = axis
        self.survived: float | None = None  # largest value seen to survive
        self.failed: float | None = None  # smallest value seen to fail
        self.probes: list[tuple[float, bool]] = []

    def expected_probes(self) -> int:
        """Probes of a search that ends in the bracket's middle (for the progress bar's total)."""
        return 1 + max(1, math.ceil(math.log2((self.axis.high - self.axis.low) / self.axis.resolution)))

    def next_value(self) -> float | None:
        """The next value to probe, None when the search is over."""
        a = self.axis
        if not self.probes:
            return a.high
        if self.failed is None or (self.survived is None and self.failed <= a.low):
            return None  # high survived, or low failed
        lo = a.low if self.survived is None else self.survived
        if self.failed - lo <= a.resolution * (1 + 1e-9):
            return a.low if self.survived is None else None
        mid = a.low + round(((lo + self.failed) / 2 - a.low) / a.resolution) * a.resolution
        mid = min(max(mid, lo + a.resolution), self.failed - a.resolution)
        return round(mid, 9)

    def record(self, value: float, survived: bool) -> None:
        self.probes.append((value, survived))
        if survived and (self.survived is None or value > self.survived):
            self.survived = value
        if not survived and (self.failed is None or value < self.failed):
            self.failed = value
