"""What happened in a run, from its LCM log: pure functions over (channel, bytes, time) events.

`analyze(events)` makes one pass and returns a LogSummary (counts and rates per channel, decode
errors, distance and mean speeds, steps, falls, pushes, timing percentiles) plus the series the
plots need. Only `read_events` touches a file. The launcher can reuse `channel_counts`.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import lcm
import numpy as np

from quickster_hil import channels
from quickster_hil.recorder.quantities import FallDetector, heading_velocity, push_direction_deg
from quickster_hil.robot import load_robot
from quickster_hil.summary import path_length  # the definition summary.json's distance_m uses

Event = tuple[str, bytes, float]  # channel, raw message, receive time [s]
TORQUE_DECIMATION = 10  # keep every 10th ROBOT_STATE for the torque plot


def read_events(path: str | Path) -> Iterator[Event]:
    """Events of an lcm-logger log in order (a truncated last event ends the log quietly)."""
    log = lcm.EventLog(str(path), "r")
    try:
        for event in log:
            yield event.channel, event.data, event.timestamp * 1e-6
    finally:
        log.close()


@dataclass
class ChannelSummary:
    count: int = 0  # events in the log, decodable or not
    decode_errors: int = 0  # events that did not decode as the channel's type
    first_time: float = math.inf  # s, log (receive) time
    last_time: float = -math.inf

    def wall_rate_hz(self) -> float:
        span = self.last_time - self.first_time
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


def channel_counts(events: Iterable[Event]) -> dict[str, ChannelSummary]:
    """Per-channel counts and undecodable events (summary.json `messages` from a log)."""
    out: dict[str, ChannelSummary] = defaultdict(ChannelSummary)
    for channel, data, receive_time in events:
        _count(out[channel], channel, data, receive_time)
    return dict(out)


def _count(summary: ChannelSummary, channel: str, data: bytes, receive_time: float):
    summary.count += 1
    summary.first_time = min(summary.first_time, receive_time)
    summary.last_time = max(summary.last_time, receive_time)
    msg_type = channels.TYPES.get(channel)
    if msg_type is None:
        return None
    try:
        return msg_type.decode(data)
    except Exception:  # noqa: BLE001 - counted as undecodable
        summary.decode_errors += 1
        return None


def percentiles(values) -> dict[str, float] | None:
    if not len(values):
        return None
    p50, p99 = np.percentile(values, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(np.max(values))}


@dataclass
class Series:
    """Named columns sampled together; t [s] of sim time."""

    columns: dict[str, list] = field(default_factory=lambda: defaultdict(list))

    def add(self, **values) -> None:
        for k, v in values.items():
            self.columns[k].append(v)

    def array(self, name: str) -> np.ndarray:
        return np.asarray(self.columns.get(name, []), dtype=float)

    def __len__(self) -> int:
        return len(self.columns.get("t", []))


@dataclass
class LogSummary:
    channels: dict[str, ChannelSummary]
    sim_duration_s: float
    wall_duration_s: float
    motion_source: str | None  # SIM_TRUTH, else STATE_ESTIMATE, else None
    distance_m: float
    displacement_m: float
    mean_velocity: dict[str, float]  # vx, vy, yaw_rate of the motion source (heading frame)
    mean_commanded: dict[str, float] | None
    steps: int | None
    falls_s: list[float]
    pushes: list[dict]
    timing_ms: dict[str, dict[str, float] | None]
    reported_decode_errors: dict[str, dict[str, int]]  # process -> channel -> max reported
    statuses: dict[str, list[str]]  # process -> heartbeat statuses other than "ok", in order
    series: dict[str, Series]  # truth, estimate, status, torque: for the plots
    torque_joint_names: tuple[str, ...]  # order of the torque series' `tau` rows


class _Analyzer:
    def __init__(self, standing_base_height: float):
        self.channels: dict[str, ChannelSummary] = defaultdict(ChannelSummary)
        self.series = {name: Series() for name in ("truth", "estimate", "status", "torque")}
        self.fall = FallDetector(standing_base_height)
        self.falls_s: list[float] = []
        self.pushes: list[dict] = []
        self.reported: dict[str, dict[str, int]] = defaultdict(dict)
        self.statuses: dict[str, list[str]] = {}
        self.torque_names: tuple[str, ...] = ()
        self.utime_range = [math.inf, -math.inf]
        self.robot_states = 0

    def add(self, channel: str, data: bytes, receive_time: float) -> None:
        msg = _count(self.channels[channel], channel, data, receive_time)
        if msg is None:
            return
        handler = getattr(self, f"_on_{channel.lower()}", None)
        if handler is not None:
            handler(msg, msg.utime * 1e-6)

    def _state_time(self, t: float) -> None:
        self.utime_range = [min(self.utime_range[0], t), max(self.utime_range[1], t)]

    def _on_sim_truth(self, msg, t: float) -> None:
        self._state_time(t)
        vx, vy, wz = heading_velocity(msg.base_quat_wxyz, msg.base_velocity_in_world, msg.base_angular_velocity_in_base)
        x, y, z = msg.base_position_in_world
        self.series["truth"].add(t=t, x=x, y=y, height=z - msg.terrain_height_offset, vx=vx, vy=vy, yaw_rate=wz,
                                 com_x=msg.com_position_in_world[0], com_y=msg.com_position_in_world[1])
        if self.fall.update(z - msg.terrain_height_offset):
            self.falls_s.append(t)

    def _on_state_estimate(self, msg, t: float) -> None:
        self._state_time(t)
        vx, vy, wz = heading_velocity(msg.base_quat_wxyz, msg.base_velocity_in_world, msg.base_angular_velocity_in_base)
        x, y, z = msg.base_position_in_world
        self.series["estimate"].add(t=t, x=x, y=y, height=z, vx=vx, vy=vy, yaw_rate=wz, tick_ms=msg.tick_time_ms)

    def _on_controller_status(self, msg, t: float) -> None:
        self.series["status"].add(
            t=t, cmd_vx=msg.velocity_command[0], cmd_vy=msg.velocity_command[1], cmd_yaw_rate=msg.velocity_command[2],
            step_count=msg.step_count, tick_ms=msg.tick_time_ms, qp_ms=msg.qp_solve_time_ms,
            com_x=msg.com_position_in_world[0], com_y=msg.com_position_in_world[1],
            cop_des_x=msg.cop_desired_in_world[0], cop_des_y=msg.cop_desired_in_world[1],
            cop_meas_x=msg.cop_measured_in_world[0], cop_meas_y=msg.cop_measured_in_world[1],
            leg_length=msg.leg_length)

    def _on_robot_state(self, msg, t: float) -> None:
        self._state_time(t)
        self.robot_states += 1
        if (self.robot_states - 1) % TORQUE_DECIMATION == 0:
            self.torque_names = tuple(msg.joint_name)
            self.series["torque"].add(t=t, tau=list(msg.tau_measured))

    def _on_sim_disturbance(self, msg, t: float) -> None:
        if msg.kind != msg.KIND_WRENCH:
            return
        force = math.sqrt(sum(f * f for f in msg.force_in_world))
        start = t if t > 0 else self.utime_range[1]  # utime 0: "at the next tick"
        self.pushes.append({"t_s": start if math.isfinite(start) else 0.0, "force_n": force,
                            "direction_deg": push_direction_deg(msg.force_in_world),
                            "duration_s": msg.duration, "body": msg.body or "base"})

    def _on_heartbeat(self, msg, t: float) -> None:
        reported = self.reported[msg.process]
        for channel, errors in zip(msg.channel, msg.decode_errors):
            reported[channel] = max(reported.get(channel, 0), errors)
        seen = self.statuses.get(msg.process, [])
        if msg.status != "ok" and (not seen or seen[-1] != msg.status):
            self.statuses[msg.process] = seen + [msg.status]


def _motion(series: dict[str, Series]) -> tuple[str | None, Series | None]:
    if len(series["truth"]):
        return channels.SIM_TRUTH, series["truth"]
    if len(series["estimate"]):
        return channels.STATE_ESTIMATE, series["estimate"]
    return None, None


def _summarize(a: _Analyzer) -> LogSummary:
    source, motion = _motion(a.series)
    distance = displacement = 0.0
    means = {"vx": 0.0, "vy": 0.0, "yaw_rate": 0.0}
    if motion is not None:
        t, x, y = motion.array("t"), motion.array("x"), motion.array("y")
        distance = path_length(t, np.column_stack([x, y]))
        displacement = float(math.hypot(x[-1] - x[0], y[-1] - y[0]))
        means = {k: float(np.mean(motion.array(k))) for k in means}
    status = a.series["status"]
    commanded = ({k: float(np.mean(status.array(f"cmd_{k}"))) for k in ("vx", "vy", "yaw_rate")}
                 if len(status) else None)
    times = [c for c in a.channels.values() if c.count]
    wall = (max(c.last_time for c in times) - min(c.first_time for c in times)) if times else 0.0
    lo, hi = a.utime_range
    return LogSummary(
        channels=dict(a.channels), sim_duration_s=hi - lo if hi >= lo else 0.0, wall_duration_s=wall,
        motion_source=source, distance_m=distance, displacement_m=displacement, mean_velocity=means,
        mean_commanded=commanded, steps=int(status.array("step_count").max()) if len(status) else None,
        falls_s=a.falls_s, pushes=a.pushes,
        timing_ms={"controller_tick": percentiles(status.array("tick_ms")),
                   "qp_solve": percentiles(status.array("qp_ms")),
                   "estimator_tick": percentiles(a.series["estimate"].array("tick_ms"))},
        reported_decode_errors={p: dict(c) for p, c in a.reported.items()}, statuses=dict(a.statuses),
        series=a.series, torque_joint_names=a.torque_names,
    )


def analyze(events: Iterable[Event], standing_base_height: float | None = None) -> LogSummary:
    """One pass over a log's events. standing_base_height [m] sets the fall threshold
    (default: the shipped robot's)."""
    if standing_base_height is None:
        standing_base_height = load_robot().config.standing_base_height
    analyzer = _Analyzer(standing_base_height)
    for channel, data, receive_time in events:
        analyzer.add(channel, data, receive_time)
    return _summarize(analyzer)
