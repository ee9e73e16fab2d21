"""Catch: a fresh or restarted core takes over the robot in whatever state it finds it.

The core catches on its first tick, on `restart()`, and when a state's time is more than
max_time_step (0.25 s) from its clock either way (a gap, or a restarted clock: what it
remembers of the gait no longer describes the robot; controller.core). From the measured
state alone:

    STAND  if ‖ċ_xy‖ ≤ v_stand (0.1 m/s: the capture point c + ċ/ω is then within 3 cm of
           the CoM, well inside the support polygon) and both feet are loaded (or neither: a
           robot held in the air, where stepping makes no sense);
    WALK   otherwise, with the stance foot
           - the loaded foot, if only one is loaded: single support, the other foot swings;
           - both loaded: the foot leading along the CoM's direction of travel,
             argmax_s (p_s − c)·ċ (horizontal), at the start of double support (the trailing
             foot lifts off after T_ds);
           - none loaded (moving: a flight phase, or contact detection lagging): the lower
             sole, single support.

Remaining swing time. The lateral ALIP orbit is symmetric about the middle of the step: about
the CoP the rolling-contact law puts under the stance foot (Eq. rolling_contact, r_y = α y
clamped to the sole), y(s) = y_min cosh(ω_y s), s the time since mid-step, so

    tanh(ω_y s) = ẏ / (ω_y (y − r_y)),   ẏ = −L_x/(m Δz)   (stance heading frame H),

with ω_y = ω√(1 − α) and r_y = 0 where α y is inside the sole (Eq. rolling_contact_dynamics),
else ω_y = ω and r_y the clamped CoP. The ratio is clipped to ±tanh(ω_y T/2), the orbit's ends,
so s ∈ [−T/2, T/2]; touchdown is T/2 − s away and the swing has run t_sw = T/2 + s − T_ds of
its T_ss, clipped to [0, T_ss − T_rem,min]: T_rem = T_ss − t_sw ≥ T_rem,min = 0.15 s. The
lateral orbit is used because it turns back at every forward speed, stepping in place and
walking backward included; on straight walking at 0, 0.5 and 1.0 m/s it finds s within
±0.02 s (docs/notation.md, "Catch"). While side-stepping the orbit is not symmetric and s errs
by up to ~0.1–0.2 s; the step law places the foot for whatever time is left (caught at six
phases of a 0.25 m/s side-step, the robot walked on). T_ss = swing_duration_for(v_x),
T = T_ds + T_ss. T_rem,min: the caught foot may have to move several cm to the re-planned
target, and a quintic's peak acceleration is 5.77 d/τ² (13 m/s² for d = 5 cm in 0.15 s).

The command rate limiter starts from v₀ = [v_x, 0, ψ̇]: the CoM's measured forward velocity in
H and the base's yaw rate, clamped to max_command. The lateral CoM velocity in walking is the
pendulum's sway (±0.3 m/s at μ = 0.275 m, alternating each step, mean zero): as v_d,y it would
offset the step by ~4 cm and widen it by |v_y| T, so it starts at 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from controller import alip
from controller.rolling_contact import RollingContactConfig
from quickster_hil.config import check
from quickster_hil.robot import SIDES
from quickster_hil.rotations import rotation_z, yaw_of


@dataclass(frozen=True)
class CatchConfig:
    stand_speed: float = 0.1  # v_stand, m/s: horizontal CoM speed at or below which double support stands
    min_remaining: float = 0.15  # T_rem,min, s: a caught swing lands no sooner than this
    # s: a state later than this after the last one also restarts the core: the robot has been
    # on its own for longer than the gait's phase can be trusted (the node keeps its core over
    # outages up to safety.keep_core_time, 0.2 s)
    max_time_step: float = 0.25

    def __post_init__(self) -> None:
        check(self.stand_speed >= 0.0, "walking.catch.stand_speed", "must be >= 0 m/s")
        check(self.min_remaining > 0.05, "walking.catch.min_remaining", "must be > 0.05 s")
        check(self.max_time_step > 0.0, "walking.catch.max_time_step", "must be > 0 s")


@dataclass(frozen=True)
class Catch:
    """What a core does with the robot it found."""

    walk: bool
    stance: str | None = None  # WALK: the stance foot (double support: the leading foot)
    double_support: bool = True
    t_swing: float = 0.0  # s of the swing already run (single support)
    swing_duration: float = 0.0  # T_ss of this step, s
    v_command: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [v_x m/s, v_y m/s, ψ̇ rad/s], heading frame

    def describe(self) -> str:
        if not self.walk:
            return "catch: stand"
        if self.double_support:
            return f"catch: walk, double support, {self.stance} leading"
        return (f"catch: walk, {self.stance} stance, {self.swing_duration - self.t_swing:.3f} s "
                f"of {self.swing_duration:.3f} s swing left")


def lateral_pendulum(y: float, omega: float, rolling: RollingContactConfig, half_width: float):
    """(y − r_y, ω_y) of the lateral pendulum about the rolling CoP r_y = clip(α y, ±h) [m, 1/s]:
    inside the clamp ÿ = ω²(1 − α) y, so (y, ω√(1 − α)); clamped, the LIP about r_y, (y − r_y, ω)."""
    if not (rolling.enabled and rolling.lateral):
        return y, omega
    r_y = rolling.alpha * y
    if abs(r_y) <= half_width:
        return y, omega * math.sqrt(1.0 - rolling.alpha)
    return y - math.copysign(half_width, r_y), omega


def time_from_mid_step(y_rel: float, y_dot: float, omega_y: float, T: float) -> float:
    """s = atanh(ρ)/ω_y, ρ = ẏ/(ω_y y_rel) clipped to ±tanh(ω_y T/2) [s] (lateral orbit, above)."""
    limit = math.tanh(0.5 * omega_y * T)
    if abs(y_rel) < 1e-6:
        rho = math.copysign(limit, y_dot * y_rel) if y_dot != 0.0 else 0.0
    else:
        rho = min(max(y_dot / (omega_y * y_rel), -limit), limit)
    return math.atanh(rho) / omega_y


def swing_time_run(s: float, T: float, T_ds: float, T_ss: float, min_remaining: float) -> float:
    """t_sw = T/2 + s − T_ds, clipped to [0, T_ss − T_rem,min] [s]."""
    return min(max(0.5 * T + s - T_ds, 0.0), max(T_ss - min_remaining, 0.0))


def decide(terms, robot, contact: dict[str, bool], walking) -> Catch:
    """STAND or WALK (and how) for the robot in `terms` (updated this tick); walking: WalkingConfig."""
    gait, c = walking.gait, walking.catch
    p_com, v_com = terms.com, terms.v_com
    soles = {s: terms.frame(robot.sole_frame[s]) for s in SIDES}
    loaded = [s for s in SIDES if contact[s]]
    if len(loaded) != 1 and math.hypot(v_com[0], v_com[1]) <= c.stand_speed:
        return Catch(walk=False)
    if len(loaded) == 2:
        stance = max(SIDES, key=lambda s: float((soles[s].p_in_world - p_com)[:2] @ v_com[:2]))
    elif len(loaded) == 1:
        stance = loaded[0]
    else:
        stance = min(SIDES, key=lambda s: float(soles[s].p_in_world[2]))
    R_H = rotation_z(yaw_of(soles[stance].R_world_frame))
    v_command = initial_command(R_H, v_com, terms, gait.max_command)
    T_ss = gait.swing_duration_for(float(v_command[0]))
    if len(loaded) == 2:
        return Catch(True, stance, True, 0.0, T_ss, v_command)
    T = gait.T_ds + T_ss
    m, dz = terms.mass, walking.alip.dz
    _, L = alip.alip_state(p_com, v_com, terms.hg[3:], soles[stance].p_in_world, m)
    y = float((R_H.T @ (p_com - soles[stance].p_in_world))[1])
    y_dot = -float((R_H.T @ L)[0]) / (m * dz)
    half_width = robot.files.config.sole.width / 2 - walking.rolling_contact.margin
    y_rel, omega_y = lateral_pendulum(y, alip.omega_of(dz), walking.rolling_contact, half_width)
    s = time_from_mid_step(y_rel, y_dot, omega_y, T)
    return Catch(True, stance, False, swing_time_run(s, T, gait.T_ds, T_ss, c.min_remaining), T_ss, v_command)


def initial_command(R_H: np.ndarray, v_com_in_world: np.ndarray, terms, max_command) -> np.ndarray:
    """v₀ = [v_x, 0, ψ̇] clamped to max_command: CoM forward velocity in H, base yaw rate."""
    v_in_heading = R_H.T @ v_com_in_world
    R_world_base = pin.Quaternion(terms.q[3:7]).toRotationMatrix()  # Pinocchio's xyzw order
    yaw_rate = float((R_world_base @ terms.v[3:6])[2])
    limit = np.asarray(max_command, dtype=float)
    return np.clip(np.array([v_in_heading[0], 0.0, yaw_rate]), -limit, limit)
