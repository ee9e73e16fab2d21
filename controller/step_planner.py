"""Where the swing foot lands: Eq. (desired_step), re-evaluated every tick of single support.

The ALIP state is taken about the stance sole (the pendulum base) in the stance heading frame,
propagated to touchdown with Eq. (alip_step_to_step), and Eq. (step-placement-law) with the
speed and width offsets gives the CoM position relative to the next foot. Turning rotates the
next step frame by yaw_rate·T (DESIGN §5); backward and side walking are the same law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller import alip
from controller.gait import GaitConfig
from controller.rolling_contact import RollingContactConfig, effective_omega, predict_rolling
from quickster_hil.config import check
from quickster_hil.rotations import rotation_z


@dataclass(frozen=True)
class AlipConfig:
    dz: float = 0.95  # Δz, m (IHMC default pendulum height)
    lam: float = 0.0  # λ, closed-loop pole; 0 = deadbeat (IHMC default)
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
        self.set_height(alip_config.dz)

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
        # Rolling contact moves the CoP heel-to-toe only, so only the sagittal pendulum lengthens.
        effective = alip_config.rolling_prediction == "effective_omega"
        omega_x = effective_omega(omega, rolling) if effective else omega
        omega_y = effective_omega(omega, rolling) if effective and rolling.lateral else omega
        self.omega = np.array([omega_x, omega_y])  # [sagittal, lateral] ω, 1/s
        self.k_p = np.array([alip.touchdown_gain(w, self.T, alip_config.lam) for w in self.omega])

    def offsets(self, v_d: np.ndarray, step_width: float, swing_side: str) -> tuple[float, float, float]:
        """(Δξ_sp(ẋ_d), Δξ_sp(ẏ_d), ±Δξ_sw): the width offset's sign alternates with the side."""
        (w_x, w_y), T, lam = self.omega, self.T, self.config.lam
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
            self.set_height(float(np.clip(p_com[2] - p_stance[2], 0.5, 1.5)))
        m, dz, (w_x, w_y) = self.m, self.dz, self.omega
        R_h = rotation_z(yaw_stance)
        r, L = alip.alip_state(p_com, v_com, k_com, p_stance, m)
        r_h, L_h = R_h.T @ r, R_h.T @ L
        x, y, L_x, L_y = r_h[0], r_h[1], L_h[0], L_h[1]
        dT = max(0.0, time_to_touchdown)
        if self.piecewise:
            x_T, xdot_T = predict_rolling(x, L_y / (m * dz), w_x, dT, self.rolling.alpha, *self.cop_limits)
            L_y_T = m * dz * xdot_T
        else:
            x_T, L_y_T = alip.predict(x, L_y, w_x, m, dz, dT)
        y_T, neg_L_x_T = alip.predict(y, -L_x, w_y, m, dz, dT)  # lateral: (y, −L_x) obeys the same map
        turn = v_d[2] * self.T
        R_turn = rotation_z(turn)[:2, :2]
        L_next = R_turn.T @ np.array([-neg_L_x_T, L_y_T])  # momentum in the next step frame
        sp_x, sp_y, sw = self.offsets(v_d, step_width, swing_side)
        x_next, _ = alip.next_state_from_prediction(L_next[0], L_next[1], m, dz, self.k_p[0], sp_x, sp_y, sw)
        _, y_next = alip.next_state_from_prediction(L_next[0], L_next[1], m, dz, self.k_p[1], sp_x, sp_y, sw)
        desired = np.array([x_T, y_T]) - R_turn @ np.array([x_next, y_next])
        step_in_heading = self.clamp(desired, swing_side)
        touchdown = p_stance + R_h @ np.array([step_in_heading[0], step_in_heading[1], 0.0])
        return StepPlan(np.array([x, y, L_x, L_y]), np.array([x_T, y_T, -neg_L_x_T, L_y_T]),
                        touchdown, yaw_stance + turn, float(np.linalg.norm(desired - step_in_heading)))

    def clamp(self, step: np.ndarray, swing_side: str) -> np.ndarray:
        """Kinematic limits in the stance heading frame: reach, and no leg crossing."""
        g = self.gait
        sign = 1.0 if swing_side == "left" else -1.0
        lateral = np.clip(sign * step[1], g.min_step_width, g.max_step_width)
        return np.array([np.clip(step[0], -g.max_step_length, g.max_step_length), sign * lateral])
