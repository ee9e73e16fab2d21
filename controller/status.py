"""What one controller tick reports (CONTROLLER_STATUS), as a plain dataclass."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controller.gait import GaitPhase, Mode
from quickster_hil.robot import SIDES


def _zeros3() -> np.ndarray:
    return np.zeros(3)


@dataclass
class ControllerStatus:
    utime: int = 0
    tick: int = 0
    state_source: str = "estimate"
    safety_state: str = "armed"
    fsm_state: str = Mode.STAND.value
    support_side: int = 0  # -1 none, 0 double, 1 left, 2 right
    step_count: int = 0
    time_in_state: float = 0.0
    step_duration: float = 0.0
    alip: np.ndarray = field(default_factory=lambda: np.zeros(4))  # x, y, L_x, L_y
    alip_predicted: np.ndarray = field(default_factory=lambda: np.zeros(4))
    pendulum_base: np.ndarray = field(default_factory=_zeros3)
    touchdown_desired: np.ndarray = field(default_factory=_zeros3)
    swing_desired: np.ndarray = field(default_factory=_zeros3)
    leg_length_phase: str = "none"
    leg_length: float = 0.0
    leg_length_accel: float = 0.0
    cop_desired: np.ndarray = field(default_factory=_zeros3)
    cop_measured: np.ndarray = field(default_factory=_zeros3)  # CoP of the QP's contact forces
    com: np.ndarray = field(default_factory=_zeros3)
    v_com: np.ndarray = field(default_factory=_zeros3)
    velocity_command: np.ndarray = field(default_factory=_zeros3)
    qp_status: int = 0
    qp_iterations: int = 0
    qp_solve_time_ms: float = 0.0
    message: str = ""


def support_code(phase: GaitPhase) -> int:
    if phase.mode is not Mode.WALK or phase.double_support:
        return 0
    return 1 + SIDES.index(phase.stance)


def forces_cop(p_corners: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """CoP of a set of corner forces on flat ground [m] (zeros if unloaded)."""
    fz = forces[:, 2]
    total = fz.sum()
    if total < 1.0:
        return np.zeros(3)
    return (p_corners * fz[:, None]).sum(axis=0) / total


def fill_status(status: ControllerStatus, core, phase: GaitPhase, out) -> None:
    """The gait's and the solved QP's fields of a tick's status."""
    fill_gait_status(status, core, phase)
    p_corners, _ = core.wbc.corner_jacobians(core.terms, out.contacts)
    status.cop_measured = forces_cop(p_corners, out.forces[core.wbc.corner_rows[out.contacts]])
    status.qp_status = int(out.solution.status)
    status.qp_iterations, status.qp_solve_time_ms = out.solution.iterations, out.solution.solve_time_ms


def fill_gait_status(status: ControllerStatus, core, phase: GaitPhase) -> None:
    """The fields that do not depend on the QP (also reported on a tick whose QP failed)."""
    walk = core.walker.status
    status.fsm_state = phase.mode.value
    status.support_side = support_code(phase)
    status.step_count = phase.step_count
    status.time_in_state = phase.t_in_step
    status.step_duration = phase.T
    if walk.plan is not None and phase.mode is Mode.WALK:
        status.alip, status.alip_predicted = walk.plan.alip_now, walk.plan.alip_predicted
        status.touchdown_desired = walk.plan.touchdown_in_world
    status.pendulum_base, status.swing_desired = walk.pendulum_base, walk.swing_desired
    status.leg_length_phase = walk.leg_length_phase if phase.mode is Mode.WALK else "none"
    status.leg_length, status.leg_length_accel = walk.leg_length, walk.leg_length_accel
    status.cop_desired = walk.cop_desired
    status.com, status.v_com = core.terms.com.copy(), core.terms.v_com.copy()
    status.velocity_command = core.v_command.copy()
