"""Where the swing foot lands: Eq. (desired_step), re-evaluated every tick of single support.

The ALIP state is taken about the stance sole (the pendulum base) in the stance heading frame,
propagated to touchdown with Eq. (alip_step_to_step), and Eq. (step-placement-law) with the
speed and width offsets gives the CoM position relative to the next foot. Turning rotates the
next step frame by yaw_rate·T (DESIGN §5); backward and side walking are the same law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller import alip
from controller.gait import GaitConfig
from controller.speed_schedule import by_speed
from controller.rolling_contact import RollingContactConfig, effective_omega, predict_rolling
from quickster_hil.config import check


@dataclass(frozen=True)
class AlipConfig:
    dz: float = 0.95  # Δz, m (IHMC default pendulum height)
    lam: float = 0.0  # λ, closed-loop pole; 0 = deadbeat (IHMC default)
    # Fast walking: λ rises linearly from `lam` at fast_lam_speeds[0] to `fast_lam` at
    # fast_lam_speeds[1] (|vx| commanded, m/s), fixed per step at lift-off. Deadbeat placement
    # over-corrects a fast gait whose real pendulum departs from the ALIP (touchdown losses,
    # knee saturation): at 1.5 m/s a period-2 limp (step lengths 0.09 / 0.65 m by 10.5 s) grows
    # until a fall; a slower pole damps it. Slow walking keeps the deadbeat push recovery (with
    # λ = 0.6 at every speed the four-push test at 0.5 m/s fell on the estimator). = lam: off.
    fast_lam: float = 0.6
    fast_lam_speeds: tuple[float, float] = (1.0, 1.4)
    offsets: str = "exact"  # "exact" (periodic-orbit offsets) | "paper" (Eq. step-offset)
    # How the sagittal prediction accounts for the rolling CoP (when rolling contact is on):
    # "piecewise": exact propagation with r = clip(α x, heel, toe) (rolling_contact.predict_rolling);
    # "effective_omega": ω√(1 − α) throughout (Eq. rolling_contact_dynamics, ignores the clamp);
    # "none": the paper's Eq. (alip_step_to_step) with the CoP at the pendulum base.
    # Default "none": with the CoP rolling toward the CoM the real pendulum diverges more slowly
    # than predicted, which errs on the stable side; the step correction removes the speed bias.
    rolling_prediction: str = "none"
    measured_height: bool = False  # Δz from the CoM height above the stance sole instead of `dz`

    def __post_init__(self) -> None:
        check(0.0 <= self.lam < 1.0, "alip.lam", "must be in [0, 1)")
        check(0.0 <= self.fast_lam < 1.0, "alip.fast_lam", "must be in [0, 1)")
        check(0.0 <= self.fast_lam_speeds[0] < self.fast_lam_speeds[1], "alip.fast_lam_speeds",
              "must be two increasing speeds >= 0")
        check(0.3 < self.dz < 2.0, "alip.dz", "must be in (0.3, 2) m")
        check(self.offsets in ("exact", "paper"), "alip.offsets", "must be 'exact' or 'paper'")
        check(self.rolling_prediction in ("piecewise", "effective_omega", "none"), "alip.rolling_prediction",
              "must be 'piecewise', 'effective_omega' or 'none'")


@dataclass
class StepPlan:
    """Everything about one evaluation of the step law (also what CONTROLLER_STATUS shows)."""

    alip_now: np.ndarray  # [x, y, L_x, L_y], stance heading frame
    alip_predicted: np.ndarray  # at touchdown
    touchdown_in_world: np.ndarray  # m
    touchdown_yaw: float  # rad
    clamp_error: float = 0.0  # m, how far the law's step was moved to fit the kinematic limits


class StepPlanner:
    def __init__(self, alip_config: AlipConfig, gait: GaitConfig, rolling: RollingContactConfig, mass: float,
                 cop_limits: tuple[float, float]):
        self.config, self.gait, self.rolling, self.m = alip_config, gait, rolling, mass
        self.cop_limits = cop_limits  # m, rolling CoP range along the sole (heel, toe), sole frame
        self.piecewise = rolling.enabled and alip_config.rolling_prediction == "piecewise"
        self.T = gait.T
        self.lam = alip_config.lam
        self.set_height(alip_config.dz)

    def set_speed(self, vx: float) -> None:
        """λ of the step being planned, for the commanded forward speed |vx| (AlipConfig.fast_lam)."""
        c = self.config
        lam = by_speed(vx, c.fast_lam_speeds, c.lam, c.fast_lam)
        if lam != self.lam:
            self.lam = lam
            self.set_height(self.dz)

    def set_step_time(self, T: float) -> None:
        """T of the step being planned: k_p and the offsets depend on it."""
        if not T > 0.05:
            raise ValueError(f"step time T = {T} s is not a step time")
        if T != self.T:
            self.T = T
            self.set_height(self.dz)

    def set_height(self, dz: float) -> None:
        """Δz and everything that depends on it: ω (per direction) and k_p."""
        alip_config, rolling = self.config, self.rolling
        self.dz = dz
        omega = alip.omega_of(dz)
        # With the lateral rolling CoP off (`rolling_contact.lateral`) only the sagittal
        # pendulum lengthens.
        effective = alip_config.rolling_prediction == "effective_omega"
        omega_x = effective_omega(omega, rolling) if effective else omega
        omega_y = effective_omega(omega, rolling) if effective and rolling.lateral else omega
        self.omega = np.array([omega_x, omega_y])  # [sagittal, lateral] ω, 1/s
        self.k_p = np.array([alip.touchdown_gain(w, self.T, self.lam) for w in self.omega])

    def offsets(self, v_d: np.ndarray, step_width: float, swing_side: str) -> tuple[float, float, float]:
        """(Δξ_sp(ẋ_d), Δξ_sp(ẏ_d), ±Δξ_sw): the width offset's sign alternates with the side."""
        (w_x, w_y), T, lam = self.omega, self.T, self.lam
        if self.config.offsets == "paper":
            sp = [alip.speed_offset_paper(v, w, T) for v, w in zip(v_d[:2], (w_x, w_y))]
            sw = alip.step_width_offset_paper(step_width, w_y, T)
        else:
            sp = [alip.speed_offset_exact(v, w, T, lam) for v, w in zip(v_d[:2], (w_x, w_y))]
            sw = alip.step_width_offset_exact(step_width, w_y, T, lam)
        return sp[0], sp[1], (-sw if swing_side == "right" else sw)

    def plan(self, p_com, v_com, k_com, p_stance, yaw_stance: float, time_to_touchdown: float,
             v_d: np.ndarray, step_width: float, swing_side: str) -> StepPlan:
        """Touchdown target for the swing foot; v_d = [vx, vy, yaw_rate] in the heading frame."""
        if self.config.measured_height:
            self.set_height(min(max(float(p_com[2] - p_stance[2]), 0.5), 1.5))
        c, s = math.cos(yaw_stance), math.sin(yaw_stance)
        now = self.alip_in_heading(p_com, v_com, k_com, p_stance, c, s)
        predicted = self.predict_touchdown(*now, max(0.0, time_to_touchdown))
        turn = v_d[2] * self.T
        desired = self.step_in_heading(predicted, turn, v_d, step_width, swing_side)
        step_x, step_y = self.clamp(desired, swing_side)
        touchdown = np.array([p_stance[0] + c * step_x - s * step_y, p_stance[1] + s * step_x + c * step_y,
                              p_stance[2]])
        clamp_error = math.hypot(desired[0] - step_x, desired[1] - step_y)
        return StepPlan(np.array(now), np.array(predicted), touchdown, yaw_stance + turn, clamp_error)

    def alip_in_heading(self, p_com, v_com, k_com, p_stance, c: float, s: float):
        """(x, y, L_x, L_y) about the stance sole in its heading frame (yaw cos c, sin s)."""
        r, L = alip.alip_state(p_com, v_com, k_com, p_stance, self.m)
        return (c * r[0] + s * r[1], -s * r[0] + c * r[1], c * L[0] + s * L[1], -s * L[0] + c * L[1])

    def predict_touchdown(self, x, y, L_x, L_y, dT: float):
        """Eq. (alip_step_to_step) to touchdown (sagittal with the rolling CoP if configured)."""
        m, dz, (w_x, w_y) = self.m, self.dz, self.omega
        if self.piecewise:
            x_T, xdot_T = predict_rolling(x, L_y / (m * dz), w_x, dT, self.rolling.alpha, *self.cop_limits)
            L_y_T = m * dz * xdot_T
        else:
            x_T, L_y_T = alip.predict(x, L_y, w_x, m, dz, dT)
        y_T, neg_L_x_T = alip.predict(y, -L_x, w_y, m, dz, dT)  # lateral: (y, −L_x) obeys the same map
        return x_T, y_T, -neg_L_x_T, L_y_T

    def step_in_heading(self, predicted, turn: float, v_d, step_width: float, swing_side: str):
        """Foot placement relative to the stance sole, stance heading frame [m]: the predicted CoM
        minus Eq. (desired_step)'s next state, the latter taken in the turned next step frame."""
        x_T, y_T, L_x_T, L_y_T = predicted
        c, s = math.cos(turn), math.sin(turn)
        L_x_n, L_y_n = c * L_x_T + s * L_y_T, -s * L_x_T + c * L_y_T  # momentum in the next frame
        sp_x, sp_y, sw = self.offsets(v_d, step_width, swing_side)
        m, dz = self.m, self.dz
        x_next, _ = alip.next_state_from_prediction(L_x_n, L_y_n, m, dz, self.k_p[0], sp_x, sp_y, sw)
        _, y_next = alip.next_state_from_prediction(L_x_n, L_y_n, m, dz, self.k_p[1], sp_x, sp_y, sw)
        return (x_T - (c * x_next - s * y_next), y_T - (s * x_next + c * y_next))

    def clamp(self, step, swing_side: str) -> tuple[float, float]:
        """Kinematic limits in the stance heading frame: reach, and no leg crossing [m]."""
        g = self.gait
        sign = 1.0 if swing_side == "left" else -1.0
        lateral = min(max(sign * step[1], g.min_step_width), g.max_step_width)
        return min(max(step[0], -g.max_step_length), g.max_step_length), sign * lateral
