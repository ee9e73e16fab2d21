"""Rolling contact, heel to toe and sideways (paper §Definition of Rolling Contact, Eq. rolling_contact).

The nominal CoP relative to the pendulum base (the sole centre) is r_cop = α x, x the CoM
relative to the base in x-y, α = 0.6, clamped to the sole shrunk by a margin. At heel strike the
CoM is behind the foot, so α x clamps to the heel; it rolls forward with the CoM in full support
and clamps to the toe until toe-off (paper Fig. rolling_contact_CoP_travel). Laterally the CoM
is about 10 cm inside the stance foot in steady walking, so α y sits at the sole's inner edge; after
a side push the CoM runs over the foot and the CoP follows it toward the outer edge (an ankle
strategy the step law sees through the measured state). Disabled, the CoP objective sits at the
sole centre (the paper's "without rolling contact" comparison).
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
    # Eq. (rolling_contact) is in x-y (the CoP shifts toward the CoM laterally as well): the
    # default since 2026-12-24. False keeps the CoP on the sole's centre line (heel-to-toe only).
    lateral: bool = True

    def __post_init__(self) -> None:
        check(0.0 <= self.alpha < 1.0, "rolling_contact.alpha", "must be in [0, 1)")
        check(self.margin >= 0.0, "rolling_contact.margin", "must be >= 0")


def nominal_cop_in_sole(x_in_sole: np.ndarray, config: RollingContactConfig, sole_length: float,
                        sole_width: float) -> np.ndarray:
    """r_cop = α x (Eq. rolling_contact) in the sole frame (x forward, y left), clamped [m]."""
    r_x = config.alpha * x_in_sole[0] if config.enabled else 0.0
    r_y = config.alpha * x_in_sole[1] if config.enabled and config.lateral else 0.0
    half_x, half_y = sole_length / 2 - config.margin, sole_width / 2 - config.margin
    return np.array([min(max(r_x, -half_x), half_x), min(max(r_y, -half_y), half_y)])


def cop_in_world(p_sole_in_world: np.ndarray, R_world_sole: np.ndarray, r_in_sole: np.ndarray) -> np.ndarray:
    """Sole-frame CoP point (on the sole plane) in world coordinates [m]."""
    return p_sole_in_world + R_world_sole @ np.array([r_in_sole[0], r_in_sole[1], 0.0])


def effective_omega(omega: float, config: RollingContactConfig) -> float:
    """ẍ = ω²(1 − α) x (Eq. rolling_contact_dynamics): the pendulum's ω √(1 − α) [1/s]."""
    return omega * np.sqrt(1.0 - config.alpha) if config.enabled else omega


def predict_rolling(x: float, xdot: float, omega: float, dT: float, alpha: float,
                    r_min: float, r_max: float) -> tuple[float, float]:
    """ALIP propagation with the clamped rolling CoP r = clip(α x, r_min, r_max) [m, m/s].

    ẍ = ω² (x − r): inside |α x| bounds this is ẍ = ω²(1 − α) x (Eq. rolling_contact_dynamics);
    with the CoP clamped at the heel or toe it is the plain LIP about that point. Each piece is
    exact (cosh/sinh), with closed-form crossing times, so the prediction stays consistent with
    the CoP the QP is asked for. xdot is the ALIP velocity L/(mΔz).
    """
    x_lo, x_hi = r_min / alpha, r_max / alpha
    t_left = dT
    for _ in range(6):  # heel → rolling → toe is 3 pieces; turning back adds a few
        if t_left <= 1e-12:
            break
        w, pivot, lo, hi = _region(x, xdot, omega, alpha, x_lo, x_hi, r_min, r_max)
        u = x - pivot
        t_seg = min(t_left, _exit_time(u, xdot, w, lo - pivot, hi - pivot))
        c, s = np.cosh(w * t_seg), np.sinh(w * t_seg)
        x, xdot = pivot + c * u + s * xdot / w, w * s * u + c * xdot
        t_left -= t_seg
        if t_left > 1e-12:  # on a boundary now: snap to it so the next piece starts there
            x = lo if abs(x - lo) < abs(x - hi) else hi
    return float(x), float(xdot)


def _region(x, xdot, omega, alpha, x_lo, x_hi, r_min, r_max):
    """(ω of the piece, CoP pivot, lower and upper x bound) of the piece x is (heading) in."""
    eps = 1e-12
    if x > x_hi + eps or (abs(x - x_hi) <= eps and xdot >= 0.0):
        return omega, r_max, x_hi, np.inf
    if x < x_lo - eps or (abs(x - x_lo) <= eps and xdot <= 0.0):
        return omega, r_min, -np.inf, x_lo
    return omega * np.sqrt(1.0 - alpha), 0.0, x_lo, x_hi


def _exit_time(u: float, udot: float, w: float, lo: float, hi: float) -> float:
    """First t > 0 at which u(t) = A e^{wt} + B e^{−wt} leaves (lo, hi); inf if never [s]."""
    A, B = 0.5 * (u + udot / w), 0.5 * (u - udot / w)
    t_best = np.inf
    for X in (lo, hi):
        if not np.isfinite(X):
            continue
        for z in _roots_in_z(A, B, X):  # A z² − X z + B = 0, z = e^{wt} > 1
            if z > 1.0 + 1e-12:
                t_best = min(t_best, np.log(z) / w)
    return t_best


def _roots_in_z(A: float, B: float, X: float) -> list[float]:
    if abs(A) < 1e-12:
        return [B / X] if abs(X) > 1e-12 else []
    disc = X * X - 4.0 * A * B
    if disc < 0.0:
        return []
    r = np.sqrt(disc)
    return [(X - r) / (2 * A), (X + r) / (2 * A)]
