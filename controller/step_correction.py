"""Step-to-step tracking correction: a learned speed ratio and an integral on step width.

Eq. (desired_step) and its offsets are exact for the lossless ALIP; a real biped loses speed
in every touchdown collision, roughly in proportion to its speed, so the closed loop settles
below the commanded speed (the paper notes tracking suffers from model inaccuracy). At each
touchdown this compares what the last stride (two steps, so the lateral sway cancels)
achieved — the CoM's mean velocity and the mean lateral foot spacing, in the heading frame —
with what was commanded, and adapts what is fed to the offsets:

    v_eff = g ∘ v_cmd,   g_i ← g_i + K_v e_i / |v_cmd,i|   (learned only where |v_cmd,i| ≥ v_min;
                                                   K_v smaller when walking fast)
    μ_eff = μ + I_μ,     I_μ ← I_μ + K_μ (μ − μ_stride)

with e = v_cmd − v_stride. g is a property of the robot and its gait, so it is kept from one
walking episode to the next; it is learned only while the command has been steady for a while
(no windup during ramps), from clipped errors (a push moves it only a little), within bounds.
With gains 0 this is the paper's law unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.speed_schedule import by_speed
from quickster_hil.config import check
from quickster_hil.rotations import rotation_z


@dataclass(frozen=True)
class StepCorrectionConfig:
    speed_gain: float = 0.25  # K_v, per step (on the relative speed error)
    # Fast walking's stride speed varies from stride to stride, and g would swing with it (at
    # 1.4 m/s with K_v = 0.25, 3 of 7 runs fell): K_v falls linearly to fast_speed_gain between
    # these forward speeds (|vx| commanded, m/s). At 1.5 m/s the ratio still wound up with 0.1
    # (g 1.00 → 1.22, asking ever longer steps); 0.05 walks.
    fast_speed_gain: float = 0.05
    fast_speeds: tuple[float, float] = (1.0, 1.3)
    width_gain: float = 0.25  # K_μ, per step
    min_speed: float = 0.1  # m/s, the speed ratio of an axis is learned only above this
    ratio_bounds: tuple[float, float] = (0.5, 2.0)  # limits of g
    max_width_correction: float = 0.15  # m
    steady_tolerance: float = 0.03  # m/s, command change still counted as steady
    settle_time: float = 1.8  # s the command must have been steady before learning (≈ 3 steps)
    max_relative_error: float = 0.25  # relative stride speed errors are clipped to this
    max_width_error: float = 0.05  # m, stride width errors are clipped to this

    def __post_init__(self) -> None:
        check(0.0 <= self.speed_gain <= 1.0, "step_correction.speed_gain", "must be in [0, 1]")
        check(0.0 <= self.fast_speed_gain <= 1.0, "step_correction.fast_speed_gain", "must be in [0, 1]")
        check(0.0 <= self.fast_speeds[0] < self.fast_speeds[1], "step_correction.fast_speeds",
              "must be two increasing speeds >= 0")
        check(0.0 <= self.width_gain <= 1.0, "step_correction.width_gain", "must be in [0, 1]")
        lo, hi = self.ratio_bounds
        check(0.0 < lo <= 1.0 <= hi, "step_correction.ratio_bounds", "must bracket 1")


@dataclass
class _Touchdown:
    t: float
    p_com: np.ndarray
    p_foot: np.ndarray
    yaw: float
    v_cmd: np.ndarray


class StepCorrection:
    def __init__(self, config: StepCorrectionConfig):
        self.config = config
        self.ratio = np.ones(2)  # g, learned speed ratio [x, y]
        self.I_mu = 0.0
        self.history: list[_Touchdown] = []  # the last three touchdowns
        self.v_stride = np.zeros(2)  # m/s, mean CoM velocity over the last stride (heading frame)
        self.v_steady = np.zeros(3)  # the command since `steady_since`
        self.steady_since = 0.0

    def reset(self) -> None:
        """Forget the current episode (touchdowns, width integral); keep the learned ratio."""
        self.I_mu = 0.0
        self.history = []
        self.v_stride = np.zeros(2)
        self.v_steady = np.zeros(3)
        self.steady_since = 0.0

    def effective(self, v_cmd: np.ndarray, mu: float) -> tuple[np.ndarray, float]:
        """(v_eff [vx, vy, yaw_rate], μ_eff) to feed the step planner."""
        return np.array([v_cmd[0] * self.ratio[0], v_cmd[1] * self.ratio[1], v_cmd[2]]), mu + self.I_mu

    def on_touchdown(self, t: float, p_com: np.ndarray, p_new_foot: np.ndarray, yaw_old_stance: float,
                     v_cmd: np.ndarray, mu: float) -> None:
        self.history = (self.history + [_Touchdown(t, p_com.copy(), p_new_foot.copy(), yaw_old_stance,
                                                   v_cmd.copy())])[-3:]
        if np.max(np.abs(v_cmd - self.v_steady)) > self.config.steady_tolerance:
            self.v_steady, self.steady_since = v_cmd.copy(), t
        if len(self.history) < 3 or self.history[-1].t - self.history[0].t < 1e-3:
            return
        first, middle, now = self.history
        R_h = rotation_z(first.yaw)
        self.v_stride = (R_h.T @ (now.p_com - first.p_com))[:2] / (now.t - first.t)
        if t - self.steady_since < self.config.settle_time:
            return
        self._learn_ratio(v_cmd)
        mu_stride = 0.5 * (self._width(middle, now, v_cmd) + self._width(first, middle, v_cmd))
        c = self.config
        e_mu = min(max(mu - mu_stride, -c.max_width_error), c.max_width_error)
        self.I_mu = min(max(self.I_mu + c.width_gain * e_mu, -c.max_width_correction), c.max_width_correction)

    def speed_gain_for(self, vx: float) -> float:
        """K_v at commanded forward speed |vx| (see StepCorrectionConfig)."""
        c = self.config
        return by_speed(vx, c.fast_speeds, c.speed_gain, c.fast_speed_gain)

    def _learn_ratio(self, v_cmd: np.ndarray) -> None:
        c = self.config
        K_v = self.speed_gain_for(v_cmd[0])
        for i in range(2):
            if abs(v_cmd[i]) >= c.min_speed:
                relative = (v_cmd[i] - self.v_stride[i]) / abs(v_cmd[i]) * np.sign(v_cmd[i])
                relative = min(max(relative, -c.max_relative_error), c.max_relative_error)
                self.ratio[i] = min(max(self.ratio[i] + K_v * relative, c.ratio_bounds[0]),
                                    c.ratio_bounds[1])

    @staticmethod
    def _width(before: _Touchdown, after: _Touchdown, v_cmd: np.ndarray) -> float:
        """Lateral spacing of consecutive footholds minus the commanded drift |Δy − v_y Δt| [m]."""
        spacing = rotation_z(before.yaw).T @ (after.p_foot - before.p_foot)
        return abs(spacing[1] - v_cmd[1] * (after.t - before.t))
