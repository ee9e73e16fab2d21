"""Heel-to-toe rolling contact (paper §Definition of Rolling Contact, Eq. rolling_contact).

The nominal CoP relative to the pendulum base (the sole centre) is r_cop = α x, x the CoM
relative to the base, α = 0.6, clamped to the sole shrunk by a margin. At heel strike the CoM
is behind the foot, so α x clamps to the heel; it rolls forward with the CoM in full support
and clamps to the toe until toe-off (paper Fig. rolling_contact_CoP_travel). Disabled, the
CoP objective sits at the sole centre (the paper's "without rolling contact" comparison).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quickster_hil.config import check


@dataclass(frozen=True)
class RollingContactConfig:
    enabled: bool = True
    alpha: float = 0.6  # pendulum fraction α (paper: 0.6)
    margin: float = 0.02  # m, the CoP stays this far inside the sole edges
    lateral: bool = False  # apply α x laterally as well (the paper describes heel-to-toe)

    def __post_init__(self) -> None:
        check(0.0 <= self.alpha < 1.0, "rolling_contact.alpha", "must be in [0, 1)")
        check(self.margin >= 0.0, "rolling_contact.margin", "must be >= 0")


def nominal_cop_in_sole(x_in_sole: np.ndarray, config: RollingContactConfig, sole_length: float,
                        sole_width: float) -> np.ndarray:
    """r_cop = α x (Eq. rolling_contact) in the sole frame (x forward, y left), clamped [m]."""
    r = np.zeros(2)
    if config.enabled:
        r[0] = config.alpha * x_in_sole[0]
        if config.lateral:
            r[1] = config.alpha * x_in_sole[1]
    half = np.array([sole_length / 2 - config.margin, sole_width / 2 - config.margin])
    return np.clip(r, -half, half)


def cop_in_world(p_sole_in_world: np.ndarray, R_world_sole: np.ndarray, r_in_sole: np.ndarray) -> np.ndarray:
    """Sole-frame CoP point (on the sole plane) in world coordinates [m]."""
    return p_sole_in_world + R_world_sole @ np.array([r_in_sole[0], r_in_sole[1], 0.0])


def effective_omega(omega: float, config: RollingContactConfig) -> float:
    """ẍ = ω²(1 − α) x (Eq. rolling_contact_dynamics): the pendulum's ω √(1 − α) [1/s]."""
    return omega * np.sqrt(1.0 - config.alpha) if config.enabled else omega
