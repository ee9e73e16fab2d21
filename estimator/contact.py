"""Contact detection from the sole normal force, per foot.

    contact:      hysteresis,  false -> true when Fz > F_on,  true -> false when Fz < F_off
    probability:  p = 1 / (1 + exp(-(Fz - F_mid) / s)),  F_mid = (F_on + F_off) / 2
    settle ramp:  ρ ← min(ρ + dt / T_ramp, 1) while in contact, ρ = 0 otherwise
    weight:       w = p ρ ∈ [0, 1]

The weight scales the foot's measurement and process covariances in the filter (R / w and
Q_swing (1 − w)), so a touchdown fades in over T_ramp instead of switching, and a foot that
just landed (impact, bounce) cannot yank the base velocity. Lift-off drops ρ at once:
removing a measurement cannot move the estimate, and a lifting foot's velocity is not zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from estimator.config import ContactConfig


@dataclass
class FootContact:
    in_contact: bool = False
    probability: float = 0.0
    ramp: float = 0.0  # ρ, 0 = just landed (or in swing), 1 = settled

    @property
    def weight(self) -> float:
        return self.probability * self.ramp

    @property
    def settled(self) -> bool:
        """In contact and past the touchdown ramp: zero velocity should hold exactly."""
        return self.in_contact and self.ramp >= 1.0


class ContactDetector:
    """Hysteresis + logistic probability + settle ramp for one foot."""

    def __init__(self, cfg: ContactConfig):
        self.cfg = cfg
        self.mid = 0.5 * (cfg.force_on + cfg.force_off)
        self.state = FootContact()

    def reset(self, fz: float) -> FootContact:
        """Start from a measurement: a loaded foot starts settled (the robot starts standing)."""
        on = fz > self.mid
        self.state = FootContact(on, self._probability(fz), 1.0 if on else 0.0)
        return self.state

    def update(self, fz: float, dt: float) -> FootContact:
        s = self.state
        if s.in_contact and fz < self.cfg.force_off:
            s.in_contact = False
        elif not s.in_contact and fz > self.cfg.force_on:
            s.in_contact = True
        step = 1.0 if self.cfg.touchdown_ramp_time == 0.0 else dt / self.cfg.touchdown_ramp_time
        ramp = s.ramp + step
        s.ramp = (1.0 if ramp > 1.0 - 1e-9 else ramp) if s.in_contact else 0.0  # 1e-9: Σ dt/T
        s.probability = self._probability(fz)
        return s

    def restart_ramp(self) -> None:
        """The foot failed the estimator's zero-velocity gate: fade it in again from 0."""
        self.state.ramp = 0.0

    def _probability(self, fz: float) -> float:
        x = (fz - self.mid) / self.cfg.probability_scale
        return 1.0 / (1.0 + math.exp(-x)) if x > -700.0 else 0.0
