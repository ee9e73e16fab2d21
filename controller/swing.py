"""Swing foot trajectory to a touchdown target that moves every tick (push recovery).

Horizontal position and yaw are quintics re-planned each tick from the trajectory's own current
(p, v, a) to the latest target, so a target that moves late in swing bends the path without
restarting it (DESIGN §5 pitfall). Height is a quintic to the apex (mid-swing), then to the
touchdown height with a small downward touchdown speed; past the nominal duration the foot keeps
descending at that speed until contact is detected (late touchdown, e.g. a terrain drop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.wbc.references import FrameReference
from quickster_hil.config import check
from quickster_hil.rotations import rotation_z


@dataclass(frozen=True)
class SwingConfig:
    height: float = 0.09  # m, apex above the touchdown height (IHMC default)
    touchdown_speed: float = 0.3  # m/s, downward foot speed at nominal touchdown
    freeze_fraction: float = 0.85  # the target stops moving after this fraction of swing
    early_contact_fraction: float = 0.5  # contact after this fraction of swing = touchdown
    max_extension: float = 0.25  # s, longest late extension before touchdown is forced
    # Swing speed-up: when the step law's target is clamped by reach or the no-crossing limit by
    # more than this, the foot lands as early as allowed, so the next step starts sooner.
    speed_up_clamp_distance: float = 0.04  # m
    min_swing_duration: float = 0.3  # s, a sped-up swing still lasts at least this
    min_remaining: float = 0.12  # s, and never lands sooner than this after the speed-up

    def __post_init__(self) -> None:
        check(self.height > 0, "swing.height", "must be > 0")
        check(0.0 < self.freeze_fraction <= 1.0, "swing.freeze_fraction", "must be in (0, 1]")
        check(0.0 <= self.early_contact_fraction < 1.0, "swing.early_contact_fraction", "must be in [0, 1)")


def wrap_angle(angle: float) -> float:
    """Angle in [−π, π) [rad]."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def quintic(p0, v0, a0, p1, v1, a1, tau: float) -> np.ndarray:
    """Coefficients c[0..5] (rows) of p(t) = Σ c_i tⁱ matching (p, v, a) at t = 0 and t = tau."""
    p0, v0, a0, p1, v1, a1 = (np.atleast_1d(np.asarray(z, dtype=float)) for z in (p0, v0, a0, p1, v1, a1))
    t = tau
    d = p1 - (p0 + v0 * t + 0.5 * a0 * t * t)
    e = v1 - (v0 + a0 * t)
    f = a1 - a0
    c3 = (20 * d - 8 * e * t + f * t * t) / (2 * t ** 3)
    c4 = (-30 * d + 14 * e * t - 2 * f * t * t) / (2 * t ** 4)
    c5 = (12 * d - 6 * e * t + f * t * t) / (2 * t ** 5)
    return np.array([p0, v0, 0.5 * a0, c3, c4, c5])


def evaluate(c: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, v, a) of a quintic at t."""
    p = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
    v = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
    a = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
    return p, v, a


class SwingTrajectory:
    """One swing: from lift-off at t = 0 to touchdown at t = duration (times relative to swing)."""

    MIN_HORIZON = 0.02  # s, never re-plan over a shorter horizon (accelerations would blow up)

    def __init__(self, config: SwingConfig, p_start: np.ndarray, yaw_start: float, duration: float):
        self.config, self.duration = config, duration
        self.p_start = np.asarray(p_start, dtype=float).copy()
        z0 = self.p_start[2]
        self._xy_yaw = quintic(np.r_[self.p_start[:2], yaw_start], np.zeros(3), np.zeros(3),
                               np.r_[self.p_start[:2], yaw_start], np.zeros(3), np.zeros(3), duration)
        self._t_plan = 0.0
        self._z = quintic(z0, 0.0, 0.0, z0 + config.height, 0.0, 0.0, 0.5 * duration)
        self._z_t0, self._z_descending = 0.0, False
        self.target = np.r_[self.p_start, yaw_start]

    def speed_up(self, t: float) -> None:
        """Shorten the swing to land as soon as allowed (never lengthens it)."""
        c = self.config
        self.duration = min(self.duration, max(c.min_swing_duration, t + c.min_remaining))

    def update(self, t: float, p_target: np.ndarray, yaw_target: float) -> FrameReference:
        """Reference at swing time t toward the current target (world x, y, z, yaw)."""
        xy_yaw = evaluate(self._xy_yaw, t - self._t_plan)
        if t < self.config.freeze_fraction * self.duration:
            yaw_now = float(xy_yaw[0][2])
            yaw_target = yaw_now + wrap_angle(yaw_target - yaw_now)  # turn the short way round
            self.target = np.r_[p_target, yaw_target]
        horizon = self.duration - t
        if horizon > self.MIN_HORIZON:
            self._xy_yaw = quintic(*xy_yaw, self.target[[0, 1, 3]], np.zeros(3), np.zeros(3), horizon)
            self._t_plan = t
        z, vz, az = self._height(t)
        return self._reference(xy_yaw, (z, vz, az))

    def _height(self, t: float) -> tuple[float, float, float]:
        c = self.config
        if t >= self.duration:  # late: keep descending until contact
            z_td = self.target[2]
            return z_td - c.touchdown_speed * (t - self.duration), -c.touchdown_speed, 0.0
        z, vz, az = (float(w[0]) for w in evaluate(self._z, t - self._z_t0))
        if not self._z_descending and t >= 0.5 * self.duration:
            self._z_descending = True
        if self._z_descending:
            horizon = self.duration - t
            if horizon > self.MIN_HORIZON:
                self._z = quintic(z, vz, az, self.target[2], -c.touchdown_speed, 0.0, horizon)
                self._z_t0 = t
        return z, vz, az

    def _reference(self, xy_yaw, z_vz_az) -> FrameReference:
        (p, v, a), (z, vz, az) = xy_yaw, z_vz_az
        yaw, yaw_rate, yaw_acc = p[2], v[2], a[2]
        return FrameReference(
            p=np.array([p[0], p[1], z]), R=rotation_z(yaw),
            v=np.array([v[0], v[1], vz]), a=np.array([a[0], a[1], az]),
            omega=np.array([0.0, 0.0, yaw_rate]), alpha=np.array([0.0, 0.0, yaw_acc]),
        )
