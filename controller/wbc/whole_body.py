"""Whole-body inverse dynamics: references → QP value → solve → joint torques.

The QP is built as a value (`build`) and solved separately (`solve`), so tests can inspect it
and the proxsuite object is created once and warm-started (DESIGN §5).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from controller.leg_length import LegGeometry
from controller.wbc import constraints as K
from controller.wbc import tasks as T
from controller.wbc import toe_off
from controller.wbc.config import WbcConfig, WbcGains, WbcWeights
from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.layout import Layout
from controller.wbc.qp_types import Objective, QPProblem, Residual, assemble
from controller.wbc.references import FrameReference, WbcReferences
from controller.wbc.solver import QPFailed, QPSolution, QPStatus, WarmStartedQP
from quickster_hil.model import RobotModel
from quickster_hil.robot import SIDES

__all__ = ["WbcConfig", "WbcGains", "WbcOutput", "WbcWeights", "WholeBodyController"]


@dataclass
class WbcOutput:
    tau: np.ndarray  # N m, actuated joints
    qdd: np.ndarray
    forces: np.ndarray  # (corners of both feet, 3) world, N; zeros on an unloaded foot
    solution: QPSolution
    problem: QPProblem
    contacts: tuple[str, ...]  # the loaded feet: the ones with force variables


class WholeBodyController:
    def __init__(self, robot: RobotModel, config: WbcConfig = WbcConfig()):
        self.robot, self.config = robot, config
        k = len(robot.corner_frames["left"])
        self.layouts = {c: Layout(robot.nv, k, c) for c in CONTACT_SETS}
        self.layout = self.layouts[SIDES]  # both feet loaded: the largest QP
        self.tau_max = robot.torque_limits()
        self.tau_min = -self.tau_max
        self.damping = np.array(robot.model.damping[6:])
        self.joints = slice(6, robot.nv)
        w = config.weights
        arms = [n for s in robot.files.config.arms for n in robot.files.config.arms[s].joints]
        self.posture_weights = np.full(robot.num_joints, w.posture)
        self.posture_weights[[robot.joint_v_index(n) - 6 for n in arms]] = w.arm_posture
        self.leg_joints = {s: [robot.joint_v_index(n) - 6 for n in robot.files.config.legs[s].joints] for s in SIDES}
        # posture weights by the tuple of swinging legs, built once: the tick only looks them up
        self.posture_weights_swinging = {sw: self._posture_weights(sw) for sw in ((), *((s,) for s in SIDES), SIDES)}
        self.swing_weights = np.repeat([w.swing_foot_linear, w.swing_foot_angular], 3)
        self.com_weights = np.array(w.com, dtype=float)
        self.orientation_weights = (np.full(3, w.pelvis_orientation), np.full(3, w.chest_orientation))
        self.momentum_weights = np.full(3, w.angular_momentum)
        self.f_previous = np.zeros(3 * k * len(SIDES))  # N, every corner of both feet
        self.legs = LegGeometry(robot)
        self.q_min = robot.model.lowerPositionLimit[7:] + config.joint_limit_margin
        self.q_max = robot.model.upperPositionLimit[7:] - config.joint_limit_margin
        for side in SIDES:
            i = robot.joint_v_index(robot.files.config.legs[side].knee_joint) - 6
            self.q_min[i] = max(self.q_min[i], config.knee_min_angle)
        self.friction = {c: K.friction_pyramid(L, config.friction_mu) for c, L in self.layouts.items()}
        # equalities: floating base (6) + 6 per loaded foot; inequalities: 4 friction rows per corner
        # and one torque row per joint; joint limits and normal forces are bounds
        self.qps = {c: WarmStartedQP(L.n, 6 + 6 * len(c), 4 * L.num_corners + robot.num_joints, config.solver)
                    for c, L in self.layouts.items()}
        # where each layout's force variables sit among all corners' forces (both feet, 3 per corner)
        self.force_index = {c: np.concatenate([np.arange(3 * k * SIDES.index(s), 3 * k * (SIDES.index(s) + 1))
                                               for s in c]) for c in CONTACT_SETS}
        self.corner_rows = {c: i[2::3] // 3 for c, i in self.force_index.items()}  # rows of `forces`
        self._built: tuple[tuple[str, ...], np.ndarray] | None = None  # (contacts, Jc) of the last build
        self.toe = toe_off.ToeLines(robot)  # side -> (toe-line centre in the sole frame, heel mask)

    def corner_jacobians(self, terms: RigidBodyTerms, sides: tuple[str, ...] = SIDES
                         ) -> tuple[np.ndarray, np.ndarray]:
        """(positions (k, 3), stacked point Jacobians Jc (3k x nv)) of the corners of `sides`."""
        return terms.memo(("wbc.corner_jacobians", sides), lambda: _stack_corners(terms, sides))

    def build(self, terms: RigidBodyTerms, refs: WbcReferences) -> QPProblem:
        """The QP over the loaded feet's forces (load_fraction > 0); raises QPFailed if none is."""
        contacts = tuple(s for s in SIDES if refs.load_fraction[s] > 0)
        if not contacts:
            raise QPFailed("no foot is loaded: nothing to stand on")
        L, c = self.layouts[contacts], self.config
        p_corners, Jc = self.corner_jacobians(terms, contacts)
        self._built = (contacts, Jc)
        fz_max = np.array([refs.load_fraction[s] * c.fz_max_per_corner for s in contacts]).repeat(L.corners_per_foot)
        for s in set(refs.toe_off) & set(contacts):  # on the toes: no normal force on the heel corners
            k = L.corners_per_foot
            fz_max[L.contacts.index(s) * k:][:k][self.toe(s)[1]] = 0.0
        equalities = [K.dynamics(L, terms.M, terms.h, Jc)]
        equalities += [(self.toe_rows if s in refs.toe_off else self.stance_rows)(terms, refs, s, L)
                       for s in contacts]
        inequalities = [self.friction[contacts], K.torque_limits(L, terms.M, terms.h, Jc, self.tau_max)]
        bounds = [K.normal_force_bounds(L, fz_max),
                  K.joint_limits(L, terms.q[7:], terms.v[6:], self.q_min, self.q_max,
                                 c.joint_limit_horizon, c.joint_limit_qdd_max)]
        return assemble(L.n, self.objectives(terms, refs, L, p_corners), equalities, inequalities, bounds)

    def stance_rows(self, terms: RigidBodyTerms, refs: WbcReferences, side: str, layout: Layout):
        """a_des = −K_d twist + K_p [p_hold − p; log(R_hold Rᵀ)]: the drift feedback of a stance foot."""
        foot = terms.frame(self.robot.sole_frame[side])
        g = self.config.gains
        a_des = -g.stance_kd * foot.twist_in_world
        hold = refs.stance_hold.get(side)
        if hold is not None:
            a_des[:3] += g.stance_kp * (hold.p - foot.p_in_world)
            a_des[3:] += g.stance_kp * T.orientation_error(hold.R, foot.R_world_frame)
        return K.stance_foot(layout, foot.J, foot.Jdot_v, a_des)

    def toe_rows(self, terms: RigidBodyTerms, refs: WbcReferences, side: str, layout: Layout):
        """The six rows of a foot on its toes (controller.wbc.toe_off), held at its latched toe line."""
        foot = terms.frame(self.robot.sole_frame[side])
        g, r_toe, hold = self.config.gains, self.toe(side)[0], refs.stance_hold.get(side)
        p_hold = None if hold is None else hold.p + hold.R @ r_toe
        J, drift, a_des = toe_off.toe_rows(foot, r_toe, p_hold, g.stance_kp, g.stance_kd, refs.toe_off[side])
        return K.stance_foot(layout, J, drift, a_des)

    def objectives(self, terms: RigidBodyTerms, refs: WbcReferences, L: Layout,
                   p_corners: np.ndarray) -> list[Objective | Residual]:
        """Every cost of the tick; p_corners are the corners of L's loaded feet, in L order."""
        w = self.config.weights
        objs: list[Objective | Residual] = [T.regularization(
            L, w.qdd_regularization, w.force_regularization, self.f_previous[self.force_index[L.contacts]],
            w.force_rate)]
        objs += self.orientation_objectives(terms, refs)
        objs += [self.swing_objective(terms, ref, s) for s, ref in refs.swing.items() if ref is not None]
        objs += self.balance_objectives(terms, refs)
        objs += self.posture_objectives(terms, refs)
        k = L.corners_per_foot
        for sides, r_cop in refs.cop.items():
            loaded = tuple(s for s in sides if s in L.contacts)  # an unloaded foot carries no force
            if r_cop is not None and loaded:
                corners = np.concatenate([p_corners[L.contacts.index(s) * k:][:k] for s in loaded])
                objs.append(T.cop_task(L, loaded, corners, r_cop, w.cop))
        return objs

    def orientation_objectives(self, terms, refs) -> list[Residual]:
        """Pelvis and chest: α_des = K_p log(R_des Rᵀ) + K_d (ω_des − ω) + α_ff [rad/s²]
        (the chest has ω_des = α_ff = 0)."""
        g = self.config.gains
        out = []
        w_pelvis, w_chest = self.orientation_weights
        for fid, R_des, omega_des, alpha_ff, weight in (
                (self.robot.base_frame, refs.pelvis.R, refs.pelvis.omega, refs.pelvis.alpha, w_pelvis),
                (self.robot.chest_frame, refs.chest_R, 0.0, 0.0, w_chest)):
            f = terms.frame(fid)
            alpha = T.frame_orientation_acceleration(R_des, f.R_world_frame, f.twist_in_world[3:],
                                                     omega_des, g.orientation_kp, g.orientation_kd)
            out.append(T.motion_task(self.layout, f.J[3:], f.Jdot_v[3:], alpha + alpha_ff, weight))
        return out

    def swing_objective(self, terms, ref: FrameReference, side: str) -> Residual:
        """Swing sole, 6D: a_des = a_ff + K_p e + K_d ė for [position; orientation] in world axes."""
        g = self.config.gains
        f = terms.frame(self.robot.sole_frame[side])
        a = np.empty(6)
        a[:3] = T.pd_acceleration(ref.p - f.p_in_world, ref.v - f.twist_in_world[:3], ref.a,
                                  g.swing_kp, g.swing_kd)
        a[3:] = ref.alpha + T.frame_orientation_acceleration(
            ref.R, f.R_world_frame, f.twist_in_world[3:], ref.omega, g.swing_kp, g.swing_kd)
        return T.motion_task(self.layout, f.J, f.Jdot_v, a, self.swing_weights)

    def balance_objectives(self, terms, refs) -> list[Residual]:
        """CoM PD (c̈_des), pelvis height PD (z̈_des), centroidal angular momentum damping
        k̇_des = −K k, and each stance leg's length acceleration l̈_des."""
        g, w, L = self.config.gains, self.config.weights, self.layout
        out = []
        if refs.com is not None:
            a = T.pd_acceleration(refs.com.p - terms.com, refs.com.v - terms.v_com, refs.com.a,
                                  g.com_kp, g.com_kd)
            out.append(T.motion_task(L, terms.Jcom, terms.com_drift, a, self.com_weights))
        if refs.pelvis_height is not None:
            f = terms.frame(self.robot.base_frame)
            a = T.pd_acceleration(refs.pelvis_height - f.p_in_world[2:3], -f.twist_in_world[2:3], 0.0,
                                  g.height_kp, g.height_kd)
            out.append(T.motion_task(L, f.J[2:3], f.Jdot_v[2:3], a, w.pelvis_height))
        if refs.com_z_accel is not None:
            out.append(T.motion_task(L, terms.Jcom[2:3], terms.com_drift[2:3], np.array([refs.com_z_accel]),
                                     np.array([w.com_vertical])))
        if w.angular_momentum > 0.0:
            k_des = -g.angular_momentum_kd * terms.hg[3:]
            out.append(T.motion_task(L, terms.Ag[3:], terms.dAg_v[3:], k_des, self.momentum_weights))
        for side, l_ddot in refs.leg_length_accel.items():
            if l_ddot is not None:
                J_l, Jdot_v_l = self.leg_length_row(terms, side)
                out.append(T.motion_task(L, J_l, Jdot_v_l, np.array([l_ddot]), w.leg_length))
        return out

    def leg_length_row(self, terms, side: str) -> tuple[np.ndarray, np.ndarray]:
        """(J_l (1 x nv), J̇_l v (1,)) of the hip-pitch to ankle-pitch distance."""
        lk = self.legs.kinematics(terms, side)
        return lk.J[None, :], np.array([lk.Jdot_v])

    def posture_objectives(self, terms, refs) -> list[Objective]:
        """Joint posture: q̈_des = K_p (q_des − q) − K_d q̇, arms weighted above legs and spine,
        a swinging leg's joints at `swing_leg_posture`."""
        if refs.q_posture is None:
            return []
        g = self.config.gains
        qdd = T.pd_acceleration(refs.q_posture - terms.q[7:], -terms.v[6:], 0.0, g.posture_kp, g.posture_kd)
        swinging = tuple(s for s in SIDES if refs.swing.get(s) is not None)
        return [T.joint_acceleration_task(self.joints, qdd, self.posture_weights_swinging[swinging])]

    def _posture_weights(self, swinging: tuple[str, ...]) -> np.ndarray:
        """Posture weight per joint: arms above legs and spine, swinging legs' joints at swing_leg_posture."""
        weights = self.posture_weights.copy()
        for s in swinging:
            weights[self.leg_joints[s]] = self.config.weights.swing_leg_posture
        return weights

    def solve(self, terms: RigidBodyTerms, problem: QPProblem) -> WbcOutput:
        """Solve the last built problem (raises QPFailed) and recover the joint torques from the
        actuated rows; `forces` lists every corner of both feet (zeros on an unloaded foot).
        The output's `problem` is the one solved: the relaxed one if the joint limits were."""
        contacts, Jc = self._built
        L = self.layouts[contacts]
        if problem.H.shape[0] != L.n:
            raise ValueError(f"problem has {problem.H.shape[0]} variables; the last build ({contacts}) has {L.n}")
        solution, problem = self._solve(self.qps[contacts], problem)
        x = solution.x
        tau = K.joint_torques(L, terms.M, terms.h, Jc, x)
        if self.config.compensate_joint_damping:
            tau = tau + self.damping * terms.v[6:]
        tau = np.minimum(np.maximum(tau, self.tau_min), self.tau_max)  # np.clip's result, faster
        f_all = np.zeros_like(self.f_previous)
        f_all[self.force_index[contacts]] = x[L.forces]
        self.f_previous = f_all
        return WbcOutput(tau, x[L.qdd], f_all.reshape(-1, 3), solution, problem, contacts)

    def _solve(self, qp: WarmStartedQP, problem: QPProblem) -> tuple[QPSolution, QPProblem]:
        """(solution, the problem it solves): warm, then cold (WarmStartedQP.solve), then cold
        with the joint-limit bounds relaxed (K.relax_joint_limits); raises QPFailed if all fail."""
        start = time.perf_counter()
        try:
            return qp.solve(problem), problem
        except QPFailed:
            if not self.config.relax_joint_limits:
                raise
            relaxed = K.relax_joint_limits(problem, self.joints)
            solution = qp.solve(relaxed)
        solution.status = QPStatus.SOLVED_RELAXED
        solution.solve_time_ms = (time.perf_counter() - start) * 1e3  # every attempt of the tick
        return solution, relaxed


CONTACT_SETS: tuple[tuple[str, ...], ...] = (SIDES, SIDES[:1], SIDES[1:])  # both feet, one, the other


def _stack_corners(terms: RigidBodyTerms, sides: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    feet = [terms.corners(s) for s in sides]
    return np.concatenate([f.p_in_world for f in feet]), np.concatenate([f.J for f in feet])
