"""Is ROBOT_STATE fresh and self-consistent? Pure checks for the estimator node (no clock: the
node passes wall times in). The bus validator has already dropped malformed messages (sizes,
names, NaN, absurd values); this judges good-looking samples against each other:

- stale:        no ROBOT_STATE for `stale_time` of wall time  -> publish invalid estimates
- utime jump:   robot time went backwards or forward by more than `max_utime_gap`
- IMU jump:     the IMU orientation turned by more than max_angular_rate·dt + quat_jump_margin
                since the previous sample (an AHRS glitch or reset; the gyro says ≤ ~1 rad/s)
- implausible:  |accelerometer| > max_accel or |gyro| > max_angular_rate

An inconsistent sample marks the estimate invalid for `recovery_time` of robot time. A time jump
is still fed to the filter (its process noise grows with dt, the kinematics re-anchor it); an
IMU jump or an implausible sample is not (it would corrupt the filter for longer than one tick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quickster_hil.config import check


@dataclass(frozen=True)
class WatchdogConfig:
    # 100 samples at 1 kHz; a busy lockstep sim pauses up to ~50 ms between ticks by design.
    stale_time: float = 0.1  # s wall
    stale_publish_period: float = 0.05  # s wall between invalid estimates while stale
    max_utime_gap: float = 0.1  # s of robot time between consecutive samples
    # Walking turns the pelvis at < 1 rad/s and a 30 N s push at a few rad/s; sensor noise moves
    # the AHRS by ~0.007 rad per sample.
    max_angular_rate: float = 20.0  # rad/s
    quat_jump_margin: float = 0.05  # rad
    # Walking peaks at ~2 g at the pelvis (heel strike); 10 g is an impact or a broken sensor.
    max_accel: float = 100.0  # m/s^2
    recovery_time: float = 0.02  # s of robot time after the last inconsistency

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            check(value > 0.0, f"watchdog.{name}", f"must be > 0, got {value}")


@dataclass(frozen=True)
class Verdict:
    feed: bool  # give the sample to the filter
    invalid: str  # "" if the estimate of this sample is valid, else why not


class SensorWatchdog:
    def __init__(self, config: WatchdogConfig = WatchdogConfig()):
        self.config = config
        self.previous: tuple[int, tuple[float, ...]] | None = None  # (utime, quat_wxyz)
        self.last_wall: float | None = None
        self.invalid_until_utime = -1  # us
        self.reason = ""  # the latest inconsistency
        self.counts: dict[str, int] = {"utime jump": 0, "imu jump": 0, "implausible": 0}

    def sample(self, utime: int, quat_wxyz, gyro, accel, wall: float) -> Verdict:
        """Judge one ROBOT_STATE (already validated) that arrived at wall time `wall` [s]."""
        self.last_wall = wall
        kind, why = self._inconsistency(int(utime), tuple(quat_wxyz), gyro, accel)
        self.previous = (int(utime), tuple(quat_wxyz))
        if kind:
            self.counts[kind] += 1
            self.reason = why
            self.invalid_until_utime = int(utime) + int(round(self.config.recovery_time * 1e6))
        invalid = self.reason if utime <= self.invalid_until_utime else ""
        return Verdict(feed=kind in ("", "utime jump"), invalid=invalid)

    def stale(self, wall: float) -> str:
        """Why the stream is stale at wall time `wall` ("" if it is not, or never started)."""
        if self.last_wall is None or wall - self.last_wall <= self.config.stale_time:
            return ""
        return f"stale: no ROBOT_STATE for {(wall - self.last_wall) * 1e3:.0f} ms"

    def _inconsistency(self, utime: int, quat, gyro, accel) -> tuple[str, str]:
        cfg = self.config
        f, w = _norm(accel), _norm(gyro)
        if f > cfg.max_accel or w > cfg.max_angular_rate:
            return "implausible", f"implausible IMU: |accel| {f:.0f} m/s^2, |gyro| {w:.1f} rad/s"
        if self.previous is None:
            return "", ""
        dt = (utime - self.previous[0]) * 1e-6
        if dt < 0 or dt > cfg.max_utime_gap:
            return "utime jump", f"utime jump: {dt * 1e3:+.0f} ms since the previous ROBOT_STATE"
        angle = rotation_angle(self.previous[1], quat)
        if angle > cfg.max_angular_rate * dt + cfg.quat_jump_margin:
            return "imu jump", f"IMU orientation jumped {math.degrees(angle):.1f} deg in {dt * 1e3:.0f} ms"
        return "", ""


def _norm(v) -> float:
    return math.sqrt(sum(x * x for x in v))


def rotation_angle(q1_wxyz, q2_wxyz) -> float:
    """Angle [rad] of the rotation between two unit quaternions (either sign)."""
    dot = abs(sum(a * b for a, b in zip(q1_wxyz, q2_wxyz)))
    return 2.0 * math.acos(min(1.0, dot))
