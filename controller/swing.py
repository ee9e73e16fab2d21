"""Swing foot trajectory to a touchdown target that moves every tick (push recovery).

Horizontal position and yaw are quintics re-planned each tick from the trajectory's own current
(p, v, a) to the latest target, so a target that moves late in swing bends the path without
restarting it (DESIGN §5 pitfall). Height is a quintic to the apex (mid-swing), then to the
touchdown height with a small downward touchdown speed; past the nominal duration the foot keeps
descending, speeding up to `late_descent_speed`, until contact is detected (late touchdown, e.g.
a terrain drop), and x/y/yaw follow the step law's live target again (SwingConfig.late_target).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.speed_schedule import by_speed
from controller.wbc.references import FrameReference
from quickster_hil.config import check
from quickster_hil.rotations import rotation_z


@dataclass(frozen=True)
class SwingConfig:
    # m, apex above the touchdown height, slow walking (|vx| commanded up to fast_height_speeds[0]);
    # rising linearly to fast_height at fast_height_speeds[1], fixed per swing at lift-off. 0.05
    # since 2026-12-25 (was 0.09, IHMC's default, at every speed): the swing foot's deceleration
    # over the apex (quintics, peak 5.8 h/(T_sw/2)², ~−6 m/s² at 0.7 m/s) is most of the CoM's
    # height-acceleration dip after mid-stance. In-process, truth, 0.7 m/s, 6-26 s, peak CoM z̈ by
    # apex: 0.05 m 0.090 g, 0.06 0.099, 0.07 0.109, 0.09 0.129 g (docs/notation.md departure 18).
    height: float = 0.05
    fast_height: float = 0.09  # m; = height: no schedule
    fast_height_speeds: tuple[float, float] = (0.7, 1.0)
    # m/s, downward foot speed at nominal touchdown. 0.1 since 2026-12-24 (was 0.3): the landing
    # foot's stop is part of the CoM height acceleration peak just after touchdown (real stack,
    # estimator, 0.7 m/s, with the 20 / 8 HOLD: 0.31 g; at 0.3: 0.36 g with the 40 / 12 HOLD,
    # 0.42 g with both at the old values); 0.05 landed late and hard (1.6 g).
    touchdown_speed: float = 0.1
    # Fast walking: touchdown_speed rises linearly to fast_touchdown_speed between
    # fast_touchdown_speeds (|vx| commanded, m/s), fixed per swing at lift-off. At 1.5 m/s the
    # 0.25 s swing otherwise hovers a few cm over the floor past its nominal end (late touchdown,
    # the CoM vaulting higher meanwhile). = touchdown_speed: off.
    fast_touchdown_speed: float = 0.5  # m/s
    fast_touchdown_speeds: tuple[float, float] = (1.0, 1.4)
    freeze_fraction: float = 0.85  # the target stops moving after this fraction of swing
    # ... unless the step law's target moves this far from the frozen one: then it follows the
    # law to touchdown (a push late in swing; a 30 N s side push moved it 84 mm in 70 ms, while
    # unpushed it moves <= 35 mm over the frozen part at 0.5-1.5 m/s; docs/notation.md
    # departure 15). inf: always frozen.
    release_distance: float = 0.06  # m
    early_contact_fraction: float = 0.5  # contact after this fraction of swing = touchdown
    max_extension: float = 0.25  # s, longest late extension before touchdown is forced
    # Late touchdown: the foot keeps descending from touchdown_speed, speeding up at
    # late_descent_accel to late_descent_speed (m/s, m/s²), so a slow nominal touchdown still
    # reaches a dropped floor within max_extension (0.3 m/s: the descent before 2026-12-24).
    late_descent_speed: float = 0.3
    late_descent_accel: float = 4.0
    # Late touchdown (past the nominal duration, still no contact: a terrain drop): "track" lets
    # the target follow the step law again, x/y/yaw chasing it with a quintic re-planned every
    # tick over late_horizon; "hold" keeps the target frozen at freeze_fraction. Held, a 5 cm
    # drop at 0.7 m/s landed the foot 17 cm short and 11 cm narrow of the law's target (the CoM
    # ran on for the 0.17 s of descent) and the robot fell sideways two steps later.
    late_target: str = "track"
    late_horizon: float = 0.1  # s
    # Swing speed-up: when the step law's target is clamped by reach or the no-crossing limit by
    # more than this, the foot lands as early as allowed, so the next step starts sooner.
    speed_up_clamp_distance: float = 0.04  # m
    min_swing_duration: float = 0.3  # s, a sped-up swing still lasts at least this
    min_remaining: float = 0.12  # s, and never lands sooner than this after the speed-up

    def __post_init__(self) -> None:
        check(self.height > 0 and self.fast_height > 0, "swing.height", "height and fast_height must be > 0")
        check(0.0 <= self.fast_height_speeds[0] < self.fast_height_speeds[1], "swing.fast_height_speeds",
              "must be two increasing speeds >= 0")
        check(0.0 < self.freeze_fraction <= 1.0, "swing.freeze_fraction", "must be in (0, 1]")
        check(self.release_distance > 0, "swing.release_distance", "must be > 0 (inf: never release)")
        check(0.0 <= self.early_contact_fraction < 1.0, "swing.early_contact_fraction", "must be in [0, 1)")
        check(self.late_descent_speed >= 0 and self.late_descent_accel > 0, "swing.late_descent_*",
              "late_descent_speed must be >= 0 and late_descent_accel > 0")
        check(self.late_target in ("track", "hold"), "swing.late_target", "must be 'track' or 'hold'")
        check(self.late_horizon > SwingTrajectory.MIN_HORIZON, "swing.late_horizon",
              f"must be > {SwingTrajectory.MIN_HORIZON} s")


def wrap_angle(angle: float) -> float:
    """Angle in [−π, π) [rad]."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def quintic(p0, v0, a0, p1, v1, a1, tau: float) -> np.ndarray:
    """Coefficients c[0..5] (rows) of p(t) = Σ c_i tⁱ matching (p, v, a) at t = 0 and t = tau:
    c = Q(τ) [p0; v0; a0; p1; v1; a1], the closed form
    c0 = p0, c1 = v0, c2 = a0/2,
    c3 = (20 (p1 − p0) − (12 v0 + 8 v1) τ − (3 a0 − a1) τ²) / (2τ³),
    c4 = (30 (p0 − p1) + (16 v0 + 14 v1) τ + (3 a0 − 2 a1) τ²) / (2τ⁴),
    c5 = (12 (p1 − p0) − 6 (v0 + v1) τ − (a0 − a1) τ²) / (2τ⁵).
    Works on floats or on equal-length arrays (one column per coordinate), in one product.
    """
    t, t2 = tau, tau * tau
    k3 = 0.5 / (t2 * t)
    k4, k5 = k3 / t, k3 / t2
    Q = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                  [0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
                  [-20.0 * k3, -12.0 * t * k3, -3.0 * t2 * k3, 20.0 * k3, -8.0 * t * k3, t2 * k3],
                  [30.0 * k4, 16.0 * t * k4, 3.0 * t2 * k4, -30.0 * k4, 14.0 * t * k4, -2.0 * t2 * k4],
                  [-12.0 * k5, -6.0 * t * k5, -t2 * k5, 12.0 * k5, -6.0 * t * k5, t2 * k5]])
    return Q @ np.array([p0, v0, a0, p1, v1, a1], dtype=float)


def evaluate(c: np.ndarray, t: float) -> np.ndarray:
    """Rows (p, v, a) of a quintic at t, B(t) c with B's rows dⁱ/dtⁱ [1, t, …, t⁵], i = 0, 1, 2
    (each row a float or an array, as the coefficients)."""
    t2 = t * t
    t3 = t2 * t
    B = np.array([[1.0, t, t2, t3, t3 * t, t3 * t2],
                  [0.0, 1.0, 2.0 * t, 3.0 * t2, 4.0 * t3, 5.0 * t3 * t],
                  [0.0, 0.0, 2.0, 6.0 * t, 12.0 * t2, 20.0 * t3]])
    return B @ c


_ZERO3 = np.zeros(3)


class SwingTrajectory:
    """One swing: from lift-off at t = 0 to touchdown at t = duration (times relative to swing)."""

    MIN_HORIZON = 0.02  # s, never re-plan over a shorter horizon (accelerations would blow up)
    MIN_RISE = 0.05  # s, a caught swing rises to its apex only if that is at least this far away

    def __init__(self, config: SwingConfig, p_start: np.ndarray, yaw_start: float, duration: float,
                 vx: float = 0.0):
        self.config, self.duration = config, duration
        self.touchdown_speed = by_speed(vx, config.fast_touchdown_speeds, config.touchdown_speed,
                                        config.fast_touchdown_speed)  # m/s, downward at touchdown
        self.height = by_speed(vx, config.fast_height_speeds, config.height, config.fast_height)  # m, apex
        self.p_start = np.asarray(p_start, dtype=float).copy()
        z0 = self.p_start[2]
        start = np.array([self.p_start[0], self.p_start[1], yaw_start])
        zero = np.zeros(3)
        self._xy_yaw = quintic(start, zero, zero, start, zero, zero, duration)
        self._t_plan, self._horizon = 0.0, duration
        self._z = quintic(z0, 0.0, 0.0, z0 + self.height, 0.0, 0.0, 0.5 * duration)
        self._z_t0, self._z_descending = 0.0, False
        self.target = np.array([self.p_start[0], self.p_start[1], self.p_start[2], yaw_start])
        self.released = False  # the frozen target was let go (SwingConfig.release_distance)

    @classmethod
    def caught(cls, config: SwingConfig, p_foot: np.ndarray, v_foot: np.ndarray, yaw: float, yaw_rate: float,
               z_floor: float, duration: float, t: float, vx: float = 0.0) -> "SwingTrajectory":
        """A swing taken over at swing time t (controller.catch) with the foot at p_foot, moving at
        v_foot [m, m/s, world], yaw and yaw rate [rad, rad/s]: x, y and yaw are re-planned from the
        foot's (p, v, a = 0) on the first update; the height rises from (z, ż) to the apex
        z_floor + h at rest at mid-swing, or, from mid-swing on or above the apex, descends."""
        swing = cls(config, p_foot, yaw, duration, vx)
        start, rate = np.array([p_foot[0], p_foot[1], yaw]), np.array([v_foot[0], v_foot[1], yaw_rate])
        swing._xy_yaw = np.vstack([start, rate, np.zeros((4, 3))])  # p(τ) = p + v τ about τ = 0 at t
        swing._t_plan, swing._horizon = t, duration - t
        z, vz, apex = float(p_foot[2]), float(v_foot[2]), z_floor + swing.height
        to_apex = 0.5 * duration - t
        swing._z_t0, swing._z_descending = t, not (to_apex >= cls.MIN_RISE and z < apex)
        swing._z = (np.array([z, vz, 0.0, 0.0, 0.0, 0.0]) if swing._z_descending
                    else quintic(z, vz, 0.0, apex, 0.0, 0.0, to_apex))
        swing.released = t >= config.freeze_fraction * duration  # no frozen target to keep
        return swing

    def speed_up(self, t: float) -> None:
        """Shorten the swing to land as soon as allowed (never lengthens it)."""
        c = self.config
        self.duration = min(self.duration, max(c.min_swing_duration, t + c.min_remaining))

    def shift(self, d_in_world: np.ndarray) -> None:
        """Move the whole trajectory (start, plan, target) by d [m, world]: the same curve in a
        world frame that has moved by −d (see Walker.follow_stance_foot)."""
        d = np.asarray(d_in_world, dtype=float)
        self.p_start = self.p_start + d
        self._xy_yaw = self._xy_yaw.copy()
        self._xy_yaw[0, :2] += d[:2]  # the constant term: position at the plan's t = 0
        self._z = self._z.copy()
        self._z[0] += d[2]
        self.target = self.target.copy()
        self.target[:3] += d

    def update(self, t: float, p_target: np.ndarray, yaw_target: float) -> FrameReference:
        """Reference at swing time t toward the current target (world x, y, z, yaw)."""
        # Never past the plan's own horizon: a quintic extrapolated beyond its end point runs
        # off (late touchdown, t > duration - MIN_HORIZON: metres within 0.05 s); at the horizon
        # it sits on the target at rest.
        xy_yaw = evaluate(self._xy_yaw, min(t - self._t_plan, self._horizon))
        tracking_late = t >= self.duration and self.config.late_target == "track"
        if t < self.config.freeze_fraction * self.duration or tracking_late or self._release(p_target):
            yaw_now = float(xy_yaw[0][2])
            yaw_target = yaw_now + wrap_angle(yaw_target - yaw_now)  # turn the short way round
            self.target = np.array([p_target[0], p_target[1], p_target[2], yaw_target])
        horizon = self.config.late_horizon if tracking_late else self.duration - t
        if horizon > self.MIN_HORIZON:
            self._xy_yaw = quintic(*xy_yaw, self.target[[0, 1, 3]], _ZERO3, _ZERO3, horizon)
            self._t_plan, self._horizon = t, horizon
        z, vz, az = self._height(t)
        return self._reference(xy_yaw, (z, vz, az))

    def _release(self, p_target: np.ndarray) -> bool:
        """Whether a frozen target follows the law again: for the rest of the swing once the law's
        target is release_distance from it (horizontal distance)."""
        if not self.released:
            d = p_target[:2] - self.target[:2]
            self.released = bool(d @ d > self.config.release_distance ** 2)
        return self.released

    def _height(self, t: float) -> tuple[float, float, float]:
        if t >= self.duration:  # late: keep descending until contact
            return self._late_descent(t - self.duration)
        z, vz, az = (float(w) for w in evaluate(self._z, t - self._z_t0))
        if not self._z_descending and t >= 0.5 * self.duration:
            self._z_descending = True
        if self._z_descending:
            horizon = self.duration - t
            if horizon > self.MIN_HORIZON:
                self._z = quintic(z, vz, az, self.target[2], -self.touchdown_speed, 0.0, horizon)
                self._z_t0 = t
        return z, vz, az

    def _late_descent(self, s: float) -> tuple[float, float, float]:
        """(z, ż, z̈) s seconds past the nominal touchdown: ż = −min(v₀ + a s, v₁) from the
        touchdown speed v₀ to v₁ = max(v₀, late_descent_speed), a = late_descent_accel."""
        c, v0, a = self.config, self.touchdown_speed, self.config.late_descent_accel
        v1 = max(v0, c.late_descent_speed)
        s1 = (v1 - v0) / a  # s, end of the speed-up
        if s < s1:
            return self.target[2] - (v0 + 0.5 * a * s) * s, -(v0 + a * s), -a
        return self.target[2] - 0.5 * (v0 + v1) * s1 - v1 * (s - s1), -v1, 0.0

    def _reference(self, xy_yaw, z_vz_az) -> FrameReference:
        (p, v, a), (z, vz, az) = xy_yaw, z_vz_az
        yaw, yaw_rate, yaw_acc = p[2], v[2], a[2]
        return FrameReference(
            p=np.array([p[0], p[1], z]), R=rotation_z(yaw),
            v=np.array([v[0], v[1], vz]), a=np.array([a[0], a[1], az]),
            omega=np.array([0.0, 0.0, yaw_rate]), alpha=np.array([0.0, 0.0, yaw_acc]),
        )
