"""When a stance foot goes onto its toes (toe-off), and what the CoM's height does meanwhile.

Late in single support a straight stance leg has reached l_max and the CoM, vaulting over the
flat foot, falls: z = z_ankle + √(l² − d²) with d the growing hip-to-ankle horizontal distance.
On the toes the ankle rises instead: the heel lifts, the foot pitching about its toe line
(controller.wbc.toe_off) at the constant acceleration θ̈ = a_θ, limited in rate and angle,
  θ̈_des = min(a_θ, K_d (θ̇_max − θ̇), K_p (θ_max − θ) − K_d θ̇)   [rad/s²],
and, if K_z > 0, the CoM's vertical velocity is damped, z̈_des = −K_z ż [m/s²]. The foot goes
onto its toes once the swing has at most `lead_time` left and the CoM is `min_com_ahead` ahead
of the stance sole (optionally also for the leg to reach l_max); it stays there through double
support until it lifts off. The paper's COLLAPSE "counteracts the vertical component of the
toe-off motion"; β = 1 (no collapse) is the default here.
"""

from __future__ import annotations

from dataclasses import dataclass

from quickster_hil.config import check


@dataclass(frozen=True)
class ToeOffConfig:
    enabled: bool = False
    lead_time: float = 0.15  # s before the nominal touchdown at which the heel may lift
    min_com_ahead: float = 0.05  # m, CoM ahead of the stance sole (its x axis) needed to lift it
    at_l_max: bool = False  # also wait for the stance leg to reach l_max (within l_max_tolerance)
    l_max_tolerance: float = 0.002  # m
    pitch: str = "profile"  # "profile": θ̈_des below; "free": the pitch row left out
    pitch_accel: float = 5.0  # rad/s², a_θ of the heel's lift
    pitch_rate_max: float = 1.5  # rad/s
    pitch_max: float = 0.35  # rad
    pitch_kp: float = 100.0  # 1/s²
    pitch_kd: float = 20.0  # 1/s
    height_damping: float = 0.0  # 1/s, K_z of z̈_des = −K_z ż in single support on the toes; 0: none

    def __post_init__(self) -> None:
        check(self.lead_time >= 0.0, "walking.toe_off.lead_time", "must be >= 0 s")
        check(self.pitch_accel >= 0.0 and self.pitch_rate_max >= 0.0 and self.pitch_max >= 0.0,
              "walking.toe_off.pitch_*", "pitch_accel, pitch_rate_max and pitch_max must be >= 0")
        check(self.height_damping >= 0.0, "walking.toe_off.height_damping", "must be >= 0 1/s")
        check(self.pitch in ("profile", "free"), "walking.toe_off.pitch", "must be 'profile' or 'free'")


class ToeOff:
    """The set of feet on their toes; a foot leaves it when it lifts off or touches down."""

    def __init__(self, config: ToeOffConfig):
        self.config = config
        self.sides: set[str] = set()

    def single_support(self, stance: str, time_left: float, x_com_ahead: float,
                       l_short_of_max: float = 0.0) -> None:
        """time_left: s of the swing's nominal duration left; x_com_ahead: m, CoM ahead of the sole;
        l_short_of_max: m, l_max − l of the stance leg."""
        c = self.config
        leg_ready = not c.at_l_max or l_short_of_max <= c.l_max_tolerance
        if c.enabled and time_left <= c.lead_time and x_com_ahead >= c.min_com_ahead and leg_ready:
            self.sides.add(stance)

    def leave(self, side: str) -> None:
        self.sides.discard(side)

    def pitch_accel(self, theta: float, theta_dot: float) -> float | None:
        """θ̈_des = min(a_θ, K_d (θ̇_max − θ̇), K_p (θ_max − θ) − K_d θ̇) [rad/s²] of a sole
        pitched θ [rad] (heel up > 0) at θ̇ [rad/s]."""
        c = self.config
        if c.pitch == "free":
            return None
        return min(c.pitch_accel, c.pitch_kd * (c.pitch_rate_max - theta_dot),
                   c.pitch_kp * (c.pitch_max - theta) - c.pitch_kd * theta_dot)

    def com_z_accel(self, stance: str, v_com_z: float) -> float | None:
        """z̈_des = −K_z ż [m/s²] while `stance` is on its toes (K_z > 0), else None."""
        on_toes = stance in self.sides and self.config.height_damping > 0.0
        return -self.config.height_damping * v_com_z if on_toes else None
