"""The weight shift that starts walking from standing (gait mode START).

A stance of width μ on the periodic lateral orbit has the CoM at the feet midpoint at each
touchdown, moving toward the new stance foot at ẏ₀ = (μ/2) ω tanh(ωT/2) (symmetric LIP orbit).
In double support the CoM task follows a quintic from its current lateral position at rest to
the midpoint with that velocity, so the first lift-off starts on the orbit instead of falling
sideways from a standstill.
"""

from __future__ import annotations

import math

import numpy as np

from controller import alip
from controller.standing import heading_of_feet
from controller.swing import evaluate, quintic
from controller.wbc.references import ComReference, FrameReference
from quickster_hil.rotations import rotation_z


def orbit_lateral_speed(mu: float, omega: float, T: float) -> float:
    """ẏ₀ = (μ/2) ω tanh(ωT/2) [m/s]: lateral CoM speed at touchdown on the periodic orbit."""
    return 0.5 * mu * omega * math.tanh(0.5 * omega * T)


class WeightShift:
    def __init__(self, p_com: np.ndarray, v_com: np.ndarray, feet: dict[str, FrameReference],
                 stance: str, walking_config, t0: float):
        gait = walking_config.gait
        self.t0, self.duration = t0, gait.start_duration
        self.R_heading = rotation_z(heading_of_feet(feet))
        self.midpoint = 0.5 * (feet["left"].p + feet["right"].p)
        self.z = float(p_com[2])
        toward = 1.0 if stance == "left" else -1.0
        omega = alip.omega_of(walking_config.alip.dz)
        w = toward * orbit_lateral_speed(gait.stance_width, omega, gait.T)
        start = self.R_heading.T @ (p_com - self.midpoint)
        self.x = float(start[0])
        self._lateral = quintic(start[1], 0.0, 0.0, 0.0, w, 0.0, self.duration)

    def reference(self, t: float) -> ComReference:
        """CoM reference at time t [s] (world)."""
        tau = min(max(t - self.t0, 0.0), self.duration)
        y, vy, ay = (float(v) for v in evaluate(self._lateral, tau))
        p = self.midpoint + self.R_heading @ np.array([self.x, y, 0.0])
        p[2] = self.z
        return ComReference(p, self.R_heading @ np.array([0.0, vy, 0.0]), self.R_heading @ np.array([0.0, ay, 0.0]))
