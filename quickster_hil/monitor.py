"""The launcher's bus monitor: watches SIM_TRUTH, CONTROLLER_STATUS, STATE_ESTIMATE and
HEARTBEAT while a scenario runs.

Per message it only appends one tuple of floats (and checks for a fall on SIM_TRUTH); the
arrays and all the statistics are built once, at the end (`series()`, then summary.py).
"""

from __future__ import annotations

import bisect
import math
import time
from dataclasses import dataclass, field

import numpy as np

from quickster_hil import channels
from quickster_hil.bus import Bus, MessageRejected
from quickster_hil.integrity import pid_of
from quickster_hil.validate import heartbeat as check_heartbeat

FALL_TILT_DEG = 60.0  # deg, base z axis from vertical beyond which the robot has fallen
FALL_HEIGHT_FRACTION = 0.55  # of the standing base height: below it (above the floor) = fallen


@dataclass(frozen=True)
class FallCriteria:
    min_base_height_m: float  # m, base origin above the floor under it
    max_tilt_rad: float  # rad

    @classmethod
    def for_robot(cls, standing_base_height: float, min_base_height_m: float | None = None):
        height = FALL_HEIGHT_FRACTION * standing_base_height if min_base_height_m is None else min_base_height_m
        return cls(height, math.radians(FALL_TILT_DEG))


def fallen(height_above_floor, cos_tilt, criteria: FallCriteria):
    """True where the base is too low or too tilted (scalars or numpy arrays)."""
    return (height_above_floor < criteria.min_base_height_m) | (cos_tilt < math.cos(criteria.max_tilt_rad))


def cos_tilt_of(qw, qx, qy, qz):
    """z component of the base z axis in world, R_world_base[2, 2], from a unit quat_wxyz."""
    return 1.0 - 2.0 * (qx * qx + qy * qy)


@dataclass
class TruthSeries:
    """SIM_TRUTH samples as arrays (one row per message)."""

    utime: np.ndarray  # us, int64
    p_base_in_world: np.ndarray  # (N, 3) m
    quat_wxyz: np.ndarray  # (N, 4)
    v_base_in_world: np.ndarray  # (N, 3) m/s
    com_vz: np.ndarray  # m/s
    disturbance_force_n: np.ndarray  # N, norm of the applied disturbance force
    terrain_height: np.ndarray  # m, floor height under the robot

    @property
    def t(self) -> np.ndarray:
        return self.utime * 1e-6

    def __len__(self) -> int:
        return len(self.utime)

    @classmethod
    def from_rows(cls, rows: list[tuple]) -> "TruthSeries":
        a = np.array(rows, dtype=float).reshape(-1, 14)
        return cls(a[:, 0].astype(np.int64), a[:, 1:4], a[:, 4:8], a[:, 8:11], a[:, 11], a[:, 12], a[:, 13])


def truth_row(msg) -> tuple:
    f = msg.disturbance_force_in_world
    return (msg.utime, *msg.base_position_in_world, *msg.base_quat_wxyz, *msg.base_velocity_in_world,
            msg.com_velocity_in_world[2],
            math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]), msg.terrain_height_offset)


def estimate_row(msg) -> tuple:
    return (msg.utime, *msg.base_position_in_world, *msg.base_quat_wxyz, *msg.base_velocity_in_world)


def check_row(row: tuple, quat_at: int) -> None:
    """Validator of what the monitor keeps (cheaper than validate.py's full checks, which cost
    2-3x the decode and would make the launcher lag behind a fast lockstep sim)."""
    if not all(math.isfinite(v) for v in row):
        raise MessageRejected("a stored field is not finite")
    if abs(sum(q * q for q in row[quat_at:quat_at + 4]) - 1.0) > 2e-2:
        raise MessageRejected("base_quat_wxyz is not a unit quaternion")


SAFETY_STATES = ("disarmed", "armed", "hold", "damping")
FSM_STATES = ("stand", "start", "walk", "stop", "none")
MAX_STEPS = 1_000_000  # a month of walking: more is not a step count


def check_status(msg) -> None:
    if not (math.isfinite(msg.tick_time_ms) and math.isfinite(msg.qp_solve_time_ms)
            and 0 <= msg.step_count <= MAX_STEPS and msg.utime >= 0):
        raise MessageRejected("CONTROLLER_STATUS timing, step count or utime is not plausible")
    if msg.safety_state not in SAFETY_STATES or msg.fsm_state not in FSM_STATES:
        raise MessageRejected(f"CONTROLLER_STATUS states {msg.safety_state!r} / {msg.fsm_state!r} unknown")


def heading_of_row(row: tuple) -> float:
    """Yaw of the base x axis on the ground [rad], from a truth_row's quat_wxyz."""
    qw, qx, qy, qz = row[4:8]
    return math.atan2(2 * (qx * qy + qw * qz), 1 - 2 * (qy * qy + qz * qz))


@dataclass
class EstimateSeries:
    """STATE_ESTIMATE samples (valid ones) as arrays."""

    utime: np.ndarray  # us, int64
    p_base_in_world: np.ndarray  # (N, 3) m
    quat_wxyz: np.ndarray  # (N, 4)
    v_base_in_world: np.ndarray  # (N, 3) m/s
    tick_time_ms: np.ndarray  # ms, every estimate (valid or not)

    @classmethod
    def from_rows(cls, rows: list[tuple], tick_ms: list[float]) -> "EstimateSeries":
        a = np.array(rows, dtype=float).reshape(-1, 11)
        return cls(a[:, 0].astype(np.int64), a[:, 1:4], a[:, 4:8], a[:, 8:11], np.array(tick_ms, dtype=float))


@dataclass
class StatusSeries:
    """CONTROLLER_STATUS samples as arrays."""

    t: np.ndarray  # s
    step_count: np.ndarray
    tick_time_ms: np.ndarray  # ms
    qp_solve_time_ms: np.ndarray  # ms

    @classmethod
    def from_rows(cls, rows: list[tuple]) -> "StatusSeries":
        a = np.array(rows, dtype=float).reshape(-1, 4)
        return cls(a[:, 0], a[:, 1], a[:, 2], a[:, 3])


@dataclass
class HeartbeatSeen:
    first_wall: float  # s, time.monotonic() of the first heartbeat
    last_wall: float
    last: object  # the latest heartbeat_t (the final one once the process has exited)


# s: sim times are utime·1e-6, which can fall a rounding error short of an end time given in
# seconds (10300000·1e-6 = 10.299999999999999 < 10.3): the run then never finished and ended on
# the stall timeout, as an error. Far below any sim step.
END_TOLERANCE_S = 1e-6


@dataclass
class Monitor:
    bus: Bus
    fall: FallCriteria
    end_s: float  # s of sim time: samples after it are not the scenario's (e.g. shutdown)
    fall_grace_s: float = 1.0  # s of sim time kept after a fall
    truth_rows: list[tuple] = field(default_factory=list)
    truth_t: list[float] = field(default_factory=list)  # s, for bisect
    estimate_rows: list[tuple] = field(default_factory=list)
    estimate_tick_ms: list[float] = field(default_factory=list)
    status_rows: list[tuple] = field(default_factory=list)
    fsm_state: str = ""
    safety_changes: list[dict] = field(default_factory=list)  # CONTROLLER_STATUS safety_state changes
    fall_time_s: float | None = None
    first_truth_wall: float | None = None
    last_truth_wall: float | None = None
    heartbeats: dict[tuple[str, int], HeartbeatSeen] = field(default_factory=dict)  # (process, pid)
    our_pids: set[int] = field(default_factory=set)  # the launcher's children: only they are believed

    def __post_init__(self) -> None:
        ours = self.is_ours
        self.bus.subscribe(channels.SIM_TRUTH, self._on_truth, lambda m: check_row(truth_row(m), 4), publishers=ours)
        self.bus.subscribe(channels.STATE_ESTIMATE, self._on_estimate, lambda m: check_row(estimate_row(m), 4),
                           publishers=ours)
        self.bus.subscribe(channels.CONTROLLER_STATUS, self._on_status, check_status, publishers=ours)
        self.bus.subscribe(channels.HEARTBEAT, self._on_heartbeat, check_heartbeat)

    def is_ours(self, publisher_id: int) -> bool:
        return pid_of(publisher_id) in self.our_pids

    @property
    def sim_time_s(self) -> float | None:
        return self.truth_t[-1] if self.truth_t else None

    @property
    def finished(self) -> bool:
        """The sim has reached end_s (the duration, or a fall plus the grace)."""
        return bool(self.truth_t) and self.truth_t[-1] >= self.end_s - END_TOLERANCE_S

    def freeze(self) -> None:
        """Keep nothing newer than what is recorded now (the run is over)."""
        self.end_s = min(self.end_s, self.sim_time_s if self.truth_t else -1.0)

    def _in_run(self, utime: int) -> bool:
        return utime * 1e-6 <= self.end_s + END_TOLERANCE_S

    def _on_truth(self, msg) -> None:
        if not self._in_run(msg.utime):
            return
        now = time.monotonic()
        if self.truth_t and msg.utime * 1e-6 <= self.truth_t[-1]:
            if len(self.truth_t) == 1:  # the sim re-publishing its first tick until a controller answers:
                self.first_truth_wall = self.last_truth_wall = now  # the run's clock starts at the last one
            return
        self.first_truth_wall = self.first_truth_wall or now
        self.last_truth_wall = now
        self.truth_rows.append(truth_row(msg))
        self.truth_t.append(msg.utime * 1e-6)
        if self.fall_time_s is None:
            height = msg.base_position_in_world[2] - msg.terrain_height_offset
            if fallen(height, cos_tilt_of(*msg.base_quat_wxyz), self.fall):
                self.fall_time_s = msg.utime * 1e-6
                self.end_s = min(self.end_s, self.fall_time_s + self.fall_grace_s)

    def _on_estimate(self, msg) -> None:
        if not self._in_run(msg.utime):
            return
        self.estimate_tick_ms.append(msg.tick_time_ms)
        if msg.valid:
            self.estimate_rows.append(estimate_row(msg))

    def _on_status(self, msg) -> None:
        if not self._in_run(msg.utime):
            return
        self.fsm_state = msg.fsm_state
        if not self.safety_changes or self.safety_changes[-1]["state"] != msg.safety_state:
            self.safety_changes.append({"t_s": msg.utime * 1e-6, "state": msg.safety_state, "message": msg.message})
        self.status_rows.append((msg.utime * 1e-6, msg.step_count, msg.tick_time_ms, msg.qp_solve_time_ms))

    def _on_heartbeat(self, msg) -> None:
        now = time.monotonic()
        seen = self.heartbeats.get((msg.process, msg.pid))
        if seen is None:
            self.heartbeats[(msg.process, msg.pid)] = HeartbeatSeen(now, now, msg)
        else:
            seen.last_wall, seen.last = now, msg

    def heartbeat(self, name: str, pid: int) -> HeartbeatSeen | None:
        """What process `name` with this pid has sent, None if nothing yet."""
        return self.heartbeats.get((name, pid))

    def strangers(self) -> list[tuple[str, int]]:
        """Heartbeats from processes this launcher did not start (another run on this URL?)."""
        return sorted(key for key in self.heartbeats if key[1] not in self.our_pids)

    def _back(self, window_s: float) -> tuple[tuple, tuple, float] | None:
        """(row window_s ago, latest row, their time difference), None with < 2 samples."""
        if len(self.truth_t) < 2:
            return None
        i = min(bisect.bisect_left(self.truth_t, self.truth_t[-1] - window_s), len(self.truth_t) - 2)
        return self.truth_rows[i], self.truth_rows[-1], self.truth_t[-1] - self.truth_t[i]

    def heading(self) -> tuple[float, float]:
        """(heading [rad], heading rate over the last 0.1 s [rad/s]) from SIM_TRUTH; 0s before any."""
        back = self._back(0.1)
        if not self.truth_rows:
            return 0.0, 0.0
        now = heading_of_row(self.truth_rows[-1])
        if back is None or back[2] <= 0:
            return now, 0.0
        change = math.remainder(now - heading_of_row(back[0]), math.tau)
        return now, change / back[2]

    def recent_speed(self, window_s: float = 1.0) -> float | None:
        """Forward speed in the heading frame over the last window_s of sim time [m/s]."""
        back = self._back(window_s)
        if back is None or back[2] <= 0:
            return None
        a, b, dt = back
        heading = heading_of_row(b)
        return ((b[1] - a[1]) * math.cos(heading) + (b[2] - a[2]) * math.sin(heading)) / dt

    def truth(self) -> TruthSeries:
        return TruthSeries.from_rows(self.truth_rows)

    def estimates(self) -> EstimateSeries:
        return EstimateSeries.from_rows(self.estimate_rows, self.estimate_tick_ms)

    def statuses(self) -> StatusSeries:
        return StatusSeries.from_rows(self.status_rows)

    def final_heartbeats(self, ours: dict[str, int]) -> dict[str, object]:
        """The latest heartbeat of each of our processes (its final one once it has exited)."""
        return {name: self.heartbeats[(name, pid)].last for name, pid in ours.items()
                if (name, pid) in self.heartbeats}

