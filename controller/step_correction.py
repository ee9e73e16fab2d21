"""Step-to-step tracking correction: an integral outer loop on speed and step width.

Eq. (desired_step) and its offsets are exact for the lossless ALIP; a real biped loses speed
in every touchdown collision and double support, so the closed loop settles below the
commanded speed and at a different width (the paper notes tracking suffers from model
inaccuracy). At each touchdown this compares what the last stride (two steps, so the lateral sway
cancels) achieved — the CoM's mean velocity and the mean lateral foot spacing, in the
heading frame — with what was commanded, and integrates the error into the velocity and
width fed to the offsets:

    v_eff = v_cmd + I_v,   I_v ← I_v + K_v (v_cmd − v_step)
    μ_eff = μ + I_μ,       I_μ ← I_μ + K_μ (μ − μ_step)

Only while the command was steady over the stride (no windup during ramps); each stride's
error is clipped (a push is a transient the step law itself corrects: it may move the
integrator only a little), and the integrators are clamped.
With gains 0 this is the paper's law unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quickster_hil.config import check
from quickster_hil.rotations import rotation_z


@dataclass(frozen=True)
class StepCorrectionConfig:
    speed_gain: float = 0.25  # K_v, per step
    width_gain: float = 0.25  # K_μ, per step
    max_speed_correction: float = 0.4  # m/s
    max_width_correction: float = 0.15  # m
    steady_tolerance: float = 0.03  # m/s, command change still counted as steady
    settle_time: float = 1.8  # s the command must have been steady before integrating (≈ 3 steps)
    max_speed_error: float = 0.1  # m/s, stride speed errors are clipped to this before integrating
    max_width_error: float = 0.05  # m, stride width errors are clipped to this before integrating

    def __post_init__(self) -> None:
        check(0.0 <= self.speed_gain <= 1.0, "step_correction.speed_gain", "must be in [0, 1]")
        check(0.0 <= self.width_gain <= 1.0, "step_correction.width_gain", "must be in [0, 1]")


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
        self.I_v = np.zeros(2)
        self.I_mu = 0.0
        self.history: list[_Touchdown] = []  # the last three touchdowns
        self.v_stride = np.zeros(2)  # m/s, mean CoM velocity over the last stride (heading frame)
        self.v_steady = np.zeros(3)  # the command since `steady_since`
        self.steady_since = 0.0

    def reset(self) -> None:
        self.I_v[:] = 0.0
        self.I_mu = 0.0
        self.history = []
        self.v_stride = np.zeros(2)
        self.v_steady = np.zeros(3)
        self.steady_since = 0.0

    def effective(self, v_cmd: np.ndarray, mu: float) -> tuple[np.ndarray, float]:
        """(v_eff [vx, vy, yaw_rate], μ_eff) to feed the step planner."""
        return np.array([v_cmd[0] + self.I_v[0], v_cmd[1] + self.I_v[1], v_cmd[2]]), mu + self.I_mu

    def on_touchdown(self, t: float, p_com: np.ndarray, p_new_foot: np.ndarray, yaw_old_stance: float,
                     v_cmd: np.ndarray, mu: float) -> None:
        self.history = (self.history + [_Touchdown(t, p_com.copy(), p_new_foot.copy(), yaw_old_stance,
                                                   v_cmd.copy())])[-3:]
        if np.max(np.abs(v_cmd - self.v_steady)) > self.config.steady_tolerance:
            self.v_steady, self.steady_since = v_cmd.copy(), t
        if len(self.history) < 3:
            return
        first, middle, now = self.history
        if now.t - first.t < 1e-3:
            return
        R_h = rotation_z(first.yaw)
        v_stride = (R_h.T @ (now.p_com - first.p_com))[:2] / (now.t - first.t)
        mu_stride = 0.5 * (self._width(middle, now, v_cmd) + self._width(first, middle, v_cmd))
        self.v_stride = v_stride
        c = self.config
        if t - self.steady_since < c.settle_time:
            return
        e_v = np.clip(v_cmd[:2] - v_stride, -c.max_speed_error, c.max_speed_error)
        e_mu = float(np.clip(mu - mu_stride, -c.max_width_error, c.max_width_error))
        self.I_v = np.clip(self.I_v + c.speed_gain * e_v, -c.max_speed_correction, c.max_speed_correction)
        self.I_mu = float(np.clip(self.I_mu + c.width_gain * e_mu, -c.max_width_correction,
                                  c.max_width_correction))

    @staticmethod
    def _width(before: _Touchdown, after: _Touchdown, v_cmd: np.ndarray) -> float:
        """Lateral spacing of consecutive footholds minus the commanded drift |Δy − v_y Δt| [m]."""
        spacing = rotation_z(before.yaw).T @ (after.p_foot - before.p_foot)
        return abs(spacing[1] - v_cmd[1] * (after.t - before.t))
