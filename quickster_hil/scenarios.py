"""Scenarios as data: a duration, a timeline of walking commands, pushes, terrain changes,
and the steady-state window over which summary.json's `achieved` is measured.

All times are sim times in seconds from the start of the run (the sim starts at utime 0).
A scenario is a frozen dataclass, so it round-trips through the strict TOML loader: every run
writes DIR/scenario.toml, and `quickster-hil run DIR/scenario.toml` replays it. Timelines are
TOML tables keyed by a segment name (dump_toml writes tables, not arrays of tables) and are
ordered by their start time.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import lcmtypes
from quickster_hil import config
from quickster_hil.config import ConfigError, check


@dataclass(frozen=True)
class CommandSegment:
    """One WALKING_COMMAND, applied from sim time t_s until the next segment starts."""

    t_s: float  # s, sim time from which it applies
    walk: bool = False  # False: come to a stop and stand
    vx: float = 0.0  # m/s, forward, heading frame
    vy: float = 0.0  # m/s, left, heading frame
    yaw_rate: float = 0.0  # rad/s, counter-clockwise
    step_width: float = 0.0  # m, <= 0: the controller's configured default
    com_offset_x: float = 0.0  # m, standing CoM shift forward of the feet midpoint
    com_offset_y: float = 0.0  # m, standing CoM shift left of the feet midpoint
    pelvis_height_offset: float = 0.0  # m, added to the nominal standing pelvis height


@dataclass(frozen=True)
class Push:
    """A force at the pelvis, in the horizontal plane, for duration_s from sim time t_s."""

    t_s: float  # s
    force_n: float  # N
    direction_deg: float  # deg, 0 = forward, 90 = left, relative to the heading at push time
    duration_s: float  # s

    def __post_init__(self) -> None:
        check(self.t_s >= 0, "t_s", f"must be >= 0, got {self.t_s}")
        check(self.force_n > 0, "force_n", f"must be > 0, got {self.force_n}")
        check(self.duration_s > 0, "duration_s", f"must be > 0, got {self.duration_s}")


@dataclass(frozen=True)
class TerrainChange:
    """From sim time t_s on, the floor under the robot is at height_m."""

    t_s: float  # s
    height_m: float  # m

    def __post_init__(self) -> None:
        check(self.t_s >= 0, "t_s", f"must be >= 0, got {self.t_s}")


@dataclass(frozen=True)
class Scenario:
    name: str
    duration_s: float  # s of sim time
    steady_window_s: tuple[float, float]  # s, [start, end] of the steady state for `achieved`
    segments: dict[str, CommandSegment]  # the WALKING_COMMAND timeline; the first starts at 0
    pushes: dict[str, Push] = field(default_factory=dict)
    terrain: dict[str, TerrainChange] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check(self.duration_s > 0, "duration_s", f"must be > 0, got {self.duration_s}")
        check(bool(self.segments), "segments", "must hold at least one command")
        times = [s.t_s for s in self.timeline]
        check(times[0] == 0.0, "segments", f"the first command must start at 0 s, got {times[0]}")
        check(len(set(times)) == len(times), "segments", f"two commands start at the same time {times}")
        start, end = self.steady_window_s
        check(0 <= start < end <= self.duration_s, "steady_window_s",
              f"must satisfy 0 <= start < end <= duration_s ({self.duration_s} s), got {[start, end]}")
        for key, events in (("pushes", self.pushes), ("terrain", self.terrain)):
            late = [name for name, e in events.items() if e.t_s >= self.duration_s]
            check(not late, key, f"{late} start at or after the end of the run ({self.duration_s} s)")

    @property
    def timeline(self) -> list[CommandSegment]:
        return sorted(self.segments.values(), key=lambda s: s.t_s)

    @property
    def push_list(self) -> list[Push]:
        return sorted(self.pushes.values(), key=lambda p: p.t_s)

    @property
    def terrain_list(self) -> list[TerrainChange]:
        return sorted(self.terrain.values(), key=lambda c: c.t_s)

    @property
    def commanded(self) -> CommandSegment:
        """The steady command: the segment active at the start of the steady window."""
        return segment_at(self.timeline, self.steady_window_s[0])


def segment_at(timeline: list[CommandSegment], t_s: float) -> CommandSegment:
    """The segment in force at sim time t_s (timeline sorted by start time)."""
    active = timeline[0]
    for segment in timeline:
        if segment.t_s <= t_s:
            active = segment
    return active


# --- built-in scenarios ----------------------------------------------------------------------

STAND_DURATION_S = 5.0
WALK_DURATION_S = 10.0
WALK_START_S = 1.0  # stand this long before walking
WALK_DEFAULT_VX = 0.3  # m/s


def stand(duration_s: float = STAND_DURATION_S) -> Scenario:
    return Scenario("stand", duration_s, (duration_s / 2, duration_s), {"stand": CommandSegment(0.0)})


def walk(duration_s: float = WALK_DURATION_S, vx: float = WALK_DEFAULT_VX, vy: float = 0.0,
         yaw_rate: float = 0.0, step_width: float = 0.0) -> Scenario:
    """Stand 1 s, then walk; the controller ramps the command. Steady window: the last half."""
    segments = {"stand": CommandSegment(0.0, step_width=step_width)}
    if duration_s > WALK_START_S:
        segments["walk"] = CommandSegment(WALK_START_S, True, vx, vy, yaw_rate, step_width)
    return Scenario("walk", duration_s, (duration_s / 2, duration_s), segments)


# The tour: (name, start s, walk, vx m/s, vy m/s, yaw_rate rad/s). About 34 s.
DEMO_TOUR = (
    ("stand", 0.0, False, 0.0, 0.0, 0.0),
    ("forward", 2.0, True, 0.4, 0.0, 0.0),
    ("turn_left", 9.0, True, 0.2, 0.0, 0.35),  # 2.1 rad, about a third of a turn
    ("side_step_left", 15.0, True, 0.0, 0.15, 0.0),
    ("back", 21.0, True, -0.25, 0.0, 0.0),
    ("stop", 27.0, False, 0.0, 0.0, 0.0),
)
DEMO_DURATION_S = 34.0
DEMO_STEADY_WINDOW_S = (5.0, 9.0)  # the second half of the forward walk


def demo() -> Scenario:
    segments = {name: CommandSegment(t, w, vx, vy, wz) for name, t, w, vx, vy, wz in DEMO_TOUR}
    return Scenario("demo", DEMO_DURATION_S, DEMO_STEADY_WINDOW_S, segments)


BUILTIN = {"stand": stand, "walk": walk, "demo": demo}


def build(name_or_path: str, *, duration_s: float | None = None, vx: float | None = None,
          vy: float | None = None, yaw_rate: float | None = None, step_width: float | None = None,
          pushes: tuple[Push, ...] = (), terrain: tuple[TerrainChange, ...] = ()) -> Scenario:
    """A built-in scenario by name, or one loaded from a TOML file, with CLI options applied."""
    speeds = _given(vx=vx, vy=vy, yaw_rate=yaw_rate)
    if speeds and name_or_path != "walk":
        raise ConfigError(f"--vx/--vy/--yaw-rate only apply to the 'walk' scenario, not {name_or_path!r}")
    if name_or_path == "walk":
        scenario = walk(**_given(duration_s=duration_s, step_width=step_width), **speeds)
    elif name_or_path == "stand":
        scenario = stand(**_given(duration_s=duration_s))
    else:
        scenario = demo() if name_or_path == "demo" else load(name_or_path)
        if duration_s is not None:
            scenario = replace(scenario, duration_s=duration_s)
    if step_width is not None and name_or_path != "walk":
        scenario = replace(scenario, segments={k: replace(s, step_width=step_width)
                                               for k, s in scenario.segments.items()})
    return with_events(scenario, pushes, terrain)


def _given(**kwargs):
    return {k: v for k, v in kwargs.items() if v is not None}


def with_events(scenario: Scenario, pushes=(), terrain=()) -> Scenario:
    """Add pushes and terrain changes (keys numbered after the existing ones)."""
    all_pushes = dict(scenario.pushes)
    for push in pushes:
        all_pushes[f"push{len(all_pushes) + 1}"] = push
    all_terrain = dict(scenario.terrain)
    for change in terrain:
        all_terrain[f"terrain{len(all_terrain) + 1}"] = change
    return replace(scenario, pushes=all_pushes, terrain=all_terrain)


def load(path: str | Path) -> Scenario:
    if not Path(path).is_file():
        raise ConfigError(f"{path}: no such scenario (built-ins: {', '.join(BUILTIN)}; or a .toml file)")
    return config.load(Scenario, path)


# --- command-line value parsers (argparse `type=`) ----------------------------------------------

def _floats(text: str, fields: tuple[str, ...], option: str, example: str) -> list[float]:
    usage = f"{option} expects {','.join(fields)} (e.g. {example}), got {text!r}"
    parts = text.split(",")
    if len(parts) != len(fields):
        raise argparse.ArgumentTypeError(f"{usage}: {len(parts)} values instead of {len(fields)}")
    values = []
    for name, part in zip(fields, parts):
        try:
            value = float(part)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{usage}: {name} = {part.strip()!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{usage}: {name} must be finite")
        values.append(value)
    return values


def parse_push(text: str) -> Push:
    """`T,FORCE_N,DIRECTION_DEG,DURATION_S`, e.g. `3.0,150,90,0.1` (a push to the left at 3 s)."""
    t, force, direction, duration = _floats(
        text, ("T", "FORCE_N", "DIRECTION_DEG", "DURATION_S"), "--push", "3.0,150,90,0.1")
    try:
        return Push(t, force, direction, duration)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(f"--push {text!r}: {exc}") from None


def parse_terrain(text: str) -> TerrainChange:
    """`T,HEIGHT_M`, e.g. `4.0,0.05` (the floor rises by 5 cm at 4 s)."""
    t, height = _floats(text, ("T", "HEIGHT_M"), "--terrain", "4.0,0.05")
    try:
        return TerrainChange(t, height)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(f"--terrain {text!r}: {exc}") from None


# --- what to send when -----------------------------------------------------------------------

def command_lead_s(timeline: list[CommandSegment], max_lead_s: float = 0.5) -> float:
    """How long before its start a command is sent: at most half the shortest segment, so each
    segment is the latest-sent one for a while and is never skipped."""
    gaps = [b.t_s - a.t_s for a, b in zip(timeline, timeline[1:])]
    return min([max_lead_s] + [g / 2 for g in gaps])


def command_to_send(timeline: list[CommandSegment], t_s: float, lead_s: float) -> CommandSegment:
    """The latest segment whose send time (start - lead) has come at sim time t_s."""
    return segment_at(timeline, t_s + lead_s)


def walking_command(segment: CommandSegment) -> lcmtypes.walking_command_t:
    msg = lcmtypes.walking_command_t()
    msg.utime = round(segment.t_s * 1e6)
    msg.walk = segment.walk
    msg.vx, msg.vy, msg.yaw_rate, msg.step_width = segment.vx, segment.vy, segment.yaw_rate, segment.step_width
    msg.com_offset_x, msg.com_offset_y = segment.com_offset_x, segment.com_offset_y
    msg.pelvis_height_offset = segment.pelvis_height_offset
    return msg


def push_direction_in_world(push: Push, heading_rad: float) -> float:
    """World angle of the push [rad]: its direction relative to the robot's heading, plus it."""
    return heading_rad + math.radians(push.direction_deg)


def push_disturbance(push: Push, heading_rad: float) -> lcmtypes.sim_disturbance_t:
    """SIM_DISTURBANCE for a push at the pelvis (body "" = base), scheduled at its sim time."""
    msg = lcmtypes.sim_disturbance_t()
    msg.utime = round(push.t_s * 1e6)
    msg.kind = msg.KIND_WRENCH
    msg.body = ""
    angle = push_direction_in_world(push, heading_rad)
    msg.force_in_world = [push.force_n * math.cos(angle), push.force_n * math.sin(angle), 0.0]
    msg.torque_in_world = [0.0, 0.0, 0.0]
    msg.duration = push.duration_s
    return msg


def terrain_disturbance(change: TerrainChange) -> lcmtypes.sim_disturbance_t:
    msg = lcmtypes.sim_disturbance_t()
    msg.utime = round(change.t_s * 1e6)
    msg.kind = msg.KIND_TERRAIN
    msg.body = ""
    msg.force_in_world = [0.0, 0.0, 0.0]
    msg.torque_in_world = [0.0, 0.0, 0.0]
    msg.terrain_height = change.height_m
    return msg
