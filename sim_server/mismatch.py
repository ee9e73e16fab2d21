"""Model mismatch (sim-only, [mismatch] in SimConfig): the simulated robot differs from the model
the controller and the estimator use. Pure numpy on the MuJoCo model's arrays (no mujoco import;
the backend recomputes the model's derived constants afterwards with mj_setConst).

    m_i ← s_i m_i,  I_i ← s_i I_i,   s_i ~ U[1 − mass_scale, 1 + mass_scale] per robot link
    frictionloss_j += f · τ_max,j,   damping_j += d · τ_max,j   per actuated joint
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_server.config import MismatchConfig


@dataclass(frozen=True)
class MismatchReport:
    nominal_mass: float  # kg, the robot
    mass: float  # kg, as simulated
    scale_range: tuple[float, float]  # smallest and largest link factor drawn
    frictionloss_max: float  # N m, largest added Coulomb friction
    damping_max: float  # N m s/rad, largest added damping

    def describe(self) -> str:
        return (f"mismatch: mass {self.nominal_mass:.2f} -> {self.mass:.2f} kg (link factors "
                f"{self.scale_range[0]:.3f}..{self.scale_range[1]:.3f}), joint friction up to "
                f"{self.frictionloss_max:.2f} N m, added damping up to {self.damping_max:.2f} N m s/rad")


def robot_bodies(body_rootid: np.ndarray, base_body: int) -> np.ndarray:
    """Ids of the bodies of the robot whose root link is base_body."""
    return np.nonzero(np.asarray(body_rootid) == base_body)[0]


def apply_mismatch(m, base_body: int, dof_adr: np.ndarray, torque_limit: np.ndarray,
                   cfg: MismatchConfig, rng: np.random.Generator) -> MismatchReport:
    """Change the MuJoCo model `m` in place (m.body_mass, body_inertia, dof_frictionloss,
    dof_damping); returns what was done."""
    bodies = robot_bodies(m.body_rootid, base_body)
    nominal = float(m.body_mass[bodies].sum())
    scale = rng.uniform(1.0 - cfg.mass_scale, 1.0 + cfg.mass_scale, len(bodies))
    m.body_mass[bodies] *= scale
    m.body_inertia[bodies] *= scale[:, None]
    friction = cfg.frictionloss_per_torque_limit * np.asarray(torque_limit, dtype=float)
    damping = cfg.damping_per_torque_limit * np.asarray(torque_limit, dtype=float)
    m.dof_frictionloss[dof_adr] += friction
    m.dof_damping[dof_adr] += damping
    return MismatchReport(nominal, float(m.body_mass[bodies].sum()), (float(scale.min()), float(scale.max())),
                          float(friction.max(initial=0.0)), float(damping.max(initial=0.0)))
