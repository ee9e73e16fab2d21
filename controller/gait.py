"""Gait state machine: stand → start (weight shift) → walk (double/single support) → stop → stand.

Pure: inputs are time, the walking command and contact flags; outputs a `GaitPhase`. A step
starts at a touchdown: double support for T_ds, then single support on the new stance foot
while the other swings for T_ss; touchdown ends it (contact after `early_contact_fraction`
of the swing, or past T_ss + max_extension at the latest). T = T_ds + T_ss. Once the swing
foot has lifted, the phase is single support until touchdown, whatever the time: double
support (which holds both feet) never follows a lift-off without a touchdown between them.
Time is expected not to go backwards (the core restarts the machine when it does, `restart`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

from controller.speed_schedule import by_speed
from quickster_hil.config import check

OTHER = {"left": "right", "right": "left"}


class Mode(str, Enum):
    STAND = "stand"
    START = "start"
    WALK = "walk"
    STOP = "stop"


@dataclass(frozen=True)
class GaitConfig:
    swing_duration: float = 0.55  # T_ss, s at or below `slow_speed` (IHMC default)
    # Faster walking takes quicker steps: T_ss falls linearly from swing_duration at slow_speed
    # to fast_swing_duration at fast_speed (|vx| commanded), fixed per step at lift-off.
    # s (measured: with 0.40 only 1.0 m/s walks, with 0.30 1.4 m/s; 0.25, with the fast λ and
    # touchdown speed, walks 1.5 m/s; 0.27 and 0.23 did not)
    fast_swing_duration: float = 0.25
    slow_speed: float = 0.5  # m/s
    fast_speed: float = 1.5  # m/s
    double_support_fraction: float = 0.05  # T_ds / T_ss (IHMC default)
    start_duration: float = 0.6  # s, weight shift before the first lift-off
    stop_duration: float = 0.8  # s, settle in double support after the last step
    stance_width: float = 0.275  # μ, m (IHMC default)
    max_accel: tuple[float, float, float] = (0.4, 0.4, 0.8)  # m/s², m/s², rad/s² command slew
    max_command: tuple[float, float, float] = (2.0, 0.5, 1.0)  # |vx|, |vy|, |yaw rate| limits
    min_step_width: float = 0.14  # m, lateral sole-centre spacing never below this (soles are 0.12 wide)
    closing_step_margin: float = 0.06  # m, nominal closing side-step stays this far above min_step_width
    # m, the widest lateral step. A 30 N s side push that comes as the foot on its side is about
    # to land, or has just landed, leaves the next step (the other foot, which cannot cross)
    # at min_step_width and the one after it at this limit, step after step: at 0.6 m the
    # robot side-stepped ever faster and fell at 3 of 12 gait phases (0.5 m/s, truth); at
    # 0.75 m (hip roll ~18 deg of its 40) 46 of 48 lateral phase samples survive
    # (tools/push_phases.py; README, docs/notation.md departure 6)
    max_step_width: float = 0.75
    max_step_length: float = 0.85  # m, |forward/backward reach| from the stance foot

    def __post_init__(self) -> None:
        check(self.swing_duration > 0.1, "gait.swing_duration", "must be > 0.1 s")
        check(0.1 < self.fast_swing_duration <= self.swing_duration, "gait.fast_swing_duration",
              "must be in (0.1 s, swing_duration]")
        check(self.fast_speed > self.slow_speed >= 0.0, "gait.fast_speed", "must exceed slow_speed >= 0")
        check(0.0 <= self.double_support_fraction < 1.0, "gait.double_support_fraction", "must be in [0, 1)")
        check(0.05 < self.stance_width < 0.6, "gait.stance_width", "must be in (0.05, 0.6) m")
        check(all(a > 0 for a in self.max_accel), "gait.max_accel", "must be positive")
        check(0.0 < self.min_step_width < self.max_step_width, "gait.max_step_width",
              "must exceed min_step_width > 0")

    @property
    def T_ds(self) -> float:
        return self.double_support_fraction * self.swing_duration

    @property
    def T(self) -> float:
        """Nominal step time T = T_ds + T_ss [s]."""
        return self.T_ds + self.swing_duration

    def swing_duration_for(self, vx: float) -> float:
        """T_ss for a commanded forward speed |vx| [s]."""
        return by_speed(vx, (self.slow_speed, self.fast_speed), self.swing_duration, self.fast_swing_duration)


@dataclass
class GaitPhase:
    mode: Mode
    stance: str | None  # single-support stance foot, or the leading foot in double support
    double_support: bool
    t_in_step: float  # s since the last touchdown (or since the weight shift began)
    t_swing: float  # s since lift-off (single support only)
    step_count: int
    swing_duration: float  # T_ss of this step [s]
    T_ds: float  # s
    touchdown: bool = False  # a touchdown happened this tick
    lift_off: bool = False  # the swing foot lifted this tick

    @property
    def T(self) -> float:
        """This step's time T = T_ds + T_ss [s]."""
        return self.T_ds + self.swing_duration

    @property
    def swing(self) -> str | None:
        return OTHER[self.stance] if self.stance and not self.double_support else None


class CommandLimiter:
    """Slew-rate limits on (vx, vy, yaw_rate): the command changes by ≤ max_accel·dt per tick."""

    def __init__(self, config: GaitConfig):
        self.config = config
        self.value = np.zeros(3)
        self.limit = np.asarray(config.max_command, dtype=float)
        self.accel = np.asarray(config.max_accel, dtype=float)

    def update(self, target: np.ndarray, dt: float) -> np.ndarray:
        target = np.minimum(np.maximum(target, -self.limit), self.limit)
        step = self.accel * dt
        self.value = self.value + np.minimum(np.maximum(target - self.value, -step), step)
        return self.value.copy()


class GaitStateMachine:
    def __init__(self, config: GaitConfig, swing_config):
        self.config, self.swing_config = config, swing_config
        self.mode = Mode.STAND
        self.stance: str | None = None
        self.t_mode_start = 0.0
        self.t_step_start = 0.0
        self.step_count = 0
        self.stop_requested = False
        self.in_swing = False
        self.swing_duration = config.swing_duration

    def update(self, t: float, walk: bool, speed_is_zero: bool, first_stance: str,
               contact: dict[str, bool], vx: float = 0.0) -> GaitPhase:
        """vx: the (rate-limited) forward speed command, which sets T_ss at each lift-off."""
        self.vx = vx
        if self.mode is Mode.STAND and walk:
            self._enter(Mode.START, t)
            self.stance = first_stance
        elif self.mode is Mode.START and t - self.t_mode_start >= self.config.start_duration:
            self._enter(Mode.WALK, t)
            self.t_step_start = t - self.config.T_ds  # begin in single support
        elif self.mode is Mode.STOP and t - self.t_mode_start >= self.config.stop_duration:
            self._enter(Mode.STAND, t)
        if self.mode is Mode.WALK:
            self.stop_requested = not walk
            return self._walk(t, speed_is_zero, contact)
        return self._phase(t)

    def restart(self, t: float, stance: str | None = None, double_support: bool = True,
                t_swing: float = 0.0, swing_duration: float | None = None) -> None:
        """Start from a robot found at time t (controller.catch): STAND (stance None), or WALK on
        `stance`, at the start of double support or t_swing [s] into a swing of T_ss = swing_duration."""
        self.stop_requested = False
        if stance is None:
            self._enter(Mode.STAND, t)
            self.stance, self.in_swing = None, False
            return
        self._enter(Mode.WALK, t)
        self.stance, self.in_swing = stance, not double_support
        self.swing_duration = self.config.swing_duration if swing_duration is None else swing_duration
        self.t_step_start = t if double_support else t - self.config.T_ds - t_swing

    def _walk(self, t: float, speed_is_zero: bool, contact: dict[str, bool]) -> GaitPhase:
        c = self.config
        t_swing = t - self.t_step_start - c.T_ds
        if t_swing < 0 and not self.in_swing:
            return self._phase(t)
        lift_off = not self.in_swing
        if lift_off:
            self.swing_duration = c.swing_duration_for(self.vx)
        self.in_swing = True
        swing = OTHER[self.stance]
        T_ss = self.swing_duration
        landed = contact[swing] and t_swing >= self.swing_config.early_contact_fraction * T_ss
        if landed or t_swing >= T_ss + self.swing_config.max_extension:
            self.stance, self.t_step_start, self.in_swing = swing, t, False
            self.step_count += 1
            if self.stop_requested and speed_is_zero:
                self._enter(Mode.STOP, t)
            return self._phase(t, touchdown=True)
        return self._phase(t, lift_off=lift_off)

    def _enter(self, mode: Mode, t: float) -> None:
        self.mode, self.t_mode_start = mode, t

    def _phase(self, t: float, touchdown: bool = False, lift_off: bool = False) -> GaitPhase:
        c = self.config
        if self.mode is not Mode.WALK:
            return GaitPhase(self.mode, self.stance, True, t - self.t_mode_start, 0.0, self.step_count,
                             self.swing_duration, c.T_ds, touchdown, lift_off)
        t_step = t - self.t_step_start
        ds = not self.in_swing  # the swing foot is down: both feet held
        return GaitPhase(Mode.WALK, self.stance, ds, t_step, max(0.0, t_step - c.T_ds),
                         self.step_count, self.swing_duration, c.T_ds, touchdown, lift_off)
