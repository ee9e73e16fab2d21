"""Known-truth motions for the estimator tests: a base pose and two sole positions as smooth
functions of time, plus the contact schedule (load share of each foot).

The robot stands for `stand_time`, then walks with alternating single and double support
(right foot swings first). The forward speed ramps smoothly from 0 to `speed`; the base sways
toward the stance foot, bobs, and rolls/pitches/yaws a little; soles stay flat with zero yaw.
Each landing puts the foot under the base at the middle of its coming stance. A `Slip` slides
one stance foot along the ground while the force sensors still report full load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quickster_hil.rotations import rotation_z

SIDES = ("left", "right")


def smoothstep(tau: float) -> float:
    """3τ² − 2τ³ on [0, 1] (zero slope at both ends), clipped outside."""
    tau = min(max(tau, 0.0), 1.0)
    return tau * tau * (3.0 - 2.0 * tau)


def rotation_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class Slip:
    side: str
    start: float  # s
    duration: float  # s
    displacement: tuple[float, float, float]  # m, in world, reached with a smoothstep profile


@dataclass(frozen=True)
class Gait:
    speed: float = 0.5  # m/s, final forward speed (0: stand the whole time)
    stand_time: float = 1.0  # s standing still before the first step
    ramp_time: float = 1.0  # s for the speed (and the sway/bob/tilt amplitudes) to ramp in
    swing_time: float = 0.45  # s
    double_support_time: float = 0.1  # s
    swing_height: float = 0.08  # m, z = h sin(πφ): lands at ~0.5 m/s like a real foot
    height_drop: float = 0.04  # m, base lowered while walking (leg reach)
    sway: float = 0.02  # m, lateral base sway toward the stance foot
    bob: float = 0.01  # m
    tilt: float = 0.03  # rad, roll / pitch / yaw oscillation amplitude
    force_lead_time: float = 0.0  # s, landing force starts this long before the foot stops
    slip: Slip | None = None
    rock_amplitude: float = 0.0  # rad, base pitch/yaw rocking about its origin (feet planted)
    rock_frequency: float = 1.0  # Hz

    @property
    def step_time(self) -> float:
        return self.swing_time + self.double_support_time


class Motion:
    """Base pose, sole positions and load shares of a gait, starting from the standing pose."""

    def __init__(self, gait: Gait, p_base0: np.ndarray, p_sole0: dict[str, np.ndarray]):
        self.g = gait
        self.p_base0 = np.asarray(p_base0, dtype=float)
        self.p_sole0 = {s: np.asarray(p, dtype=float) for s, p in p_sole0.items()}
        self.sole_offset_x = self.p_sole0["left"][0] - self.p_base0[0]

    # -- base ----------------------------------------------------------------------------
    def envelope(self, t: float) -> float:
        return 0.0 if self.g.speed == 0.0 else smoothstep((t - self.g.stand_time) / self.g.ramp_time)

    def base_x(self, t: float) -> float:
        """∫ speed · smoothstep: speed T_r (τ³ − τ⁴/2) during the ramp, then linear."""
        g = self.g
        tau = (t - g.stand_time) / g.ramp_time
        if tau <= 0.0:
            return self.p_base0[0]
        if tau <= 1.0:
            return self.p_base0[0] + g.speed * g.ramp_time * (tau ** 3 - tau ** 4 / 2)
        return self.p_base0[0] + g.speed * (g.ramp_time / 2 + (t - g.stand_time - g.ramp_time))

    def base_pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(p_base_in_world, R_world_base)."""
        g, e = self.g, self.envelope(t)
        phase = np.pi * (t - g.stand_time) / g.step_time  # one half-period per step
        p = np.array([self.base_x(t),
                      self.p_base0[1] + e * g.sway * np.sin(phase),
                      self.p_base0[2] - e * g.height_drop + e * g.bob * np.cos(2 * phase)])
        R = (rotation_z(e * g.tilt * np.sin(phase + 0.3)) @ rotation_y(e * g.tilt * 0.5 * np.sin(2 * phase))
             @ rotation_x(e * g.tilt * np.sin(phase)))
        if g.rock_amplitude:  # fades in over 0.5 s from rest
            w_t, a = 2 * np.pi * g.rock_frequency * t, g.rock_amplitude * smoothstep(t / 0.5)
            R = R @ rotation_z(a * np.sin(w_t)) @ rotation_y(a * np.sin(w_t + 1.0))
        return p, R

    # -- feet ----------------------------------------------------------------------------
    def _steps(self, t: float, side: str) -> tuple[int, float]:
        """Index k of this side's latest step started at or before t (−1: none) and its start."""
        g = self.g
        if g.speed == 0.0 or t < g.stand_time:
            return -1, 0.0
        first = 0 if side == "right" else 1
        k = int(np.floor((t - g.stand_time) / g.step_time))
        if k % 2 != first % 2:
            k -= 1
        return (k, g.stand_time + k * g.step_time) if k >= 0 else (-1, 0.0)

    def landing(self, side: str, k: int) -> np.ndarray:
        """Where step k puts the foot: under the base at the middle of the coming stance."""
        if k < 0:
            return self.p_sole0[side]
        g = self.g
        t_land = g.stand_time + k * g.step_time + g.swing_time
        t_mid = t_land + (g.double_support_time + g.step_time) / 2
        return np.array([self.base_x(t_mid) + self.sole_offset_x, self.p_sole0[side][1], 0.0])

    def _stance_start(self, side: str, k: int) -> float:
        """When landing k of this side touched down (−inf for the initial stance)."""
        g = self.g
        return -np.inf if k < 0 else g.stand_time + k * g.step_time + g.swing_time

    def slip_displacement(self, t: float, side: str, stance_start: float) -> np.ndarray:
        """Slid distance since the stance began: only the stance the slip happens in moves."""
        s = self.g.slip
        if s is None or s.side != side:
            return np.zeros(3)
        d = np.asarray(s.displacement, dtype=float)
        before = 0.0 if stance_start == -np.inf else smoothstep((stance_start - s.start) / s.duration)
        return d * (smoothstep((t - s.start) / s.duration) - before)

    def sole_position(self, t: float, side: str) -> np.ndarray:
        k, t_start = self._steps(t, side)
        phi = (t - t_start) / self.g.swing_time
        if k < 0 or phi >= 1.0:
            return self.landing(side, k) + self.slip_displacement(t, side, self._stance_start(side, k))
        start = self.landing(side, k - 2) + self.slip_displacement(
            t_start, side, self._stance_start(side, k - 2))
        target = self.landing(side, k)
        s = phi - np.sin(2 * np.pi * phi) / (2 * np.pi)
        p = start + (target - start) * s
        p[2] += self.g.swing_height * np.sin(np.pi * phi)
        return p

    def load_share(self, t: float, side: str) -> float:
        """Fraction of the total normal force on this foot; 0.5 each when standing.

        The weight shifts onto the left foot over the double-support time before the first
        (right) step; in each step the landing foot takes the load linearly from
        `force_lead_time` before its touchdown to the end of double support."""
        g = self.g
        if g.speed == 0.0 or t < g.stand_time - g.double_support_time:
            return 0.5
        if t < g.stand_time:
            right = 0.5 * (g.stand_time - t) / g.double_support_time
            return right if side == "right" else 1.0 - right
        j = int((t - g.stand_time) // g.step_time)
        tau = t - (g.stand_time + j * g.step_time)
        t_on = g.swing_time - g.force_lead_time
        landing = 0.0 if tau < t_on else min(1.0, (tau - t_on) / (g.double_support_time + g.force_lead_time))
        swing_side = "right" if j % 2 == 0 else "left"
        return landing if side == swing_side else 1.0 - landing

