"""Stance leg length control (paper §Height Control through Leg Length, Fig. leg_length).

The leg length l is the distance from the hip-pitch to the ankle-pitch joint centre. On
touchdown the stance leg HOLDs its length l₀; once the CoM is within `straighten_distance`
of the stance foot it STRAIGHTENs at constant acceleration l̈_str toward l_max (aimed, and
re-aimed every tick, to arrive a lead δ after the stance's nominal end); after the fraction β
of stance time it COLLAPSEs at constant acceleration −l̈_cl. The output l̈_des is realised in
the QP by the leg-length row J_l q̈ + J̇_l v = l̈_des. When the hip-pitch centre is fixed on
the knee's parent body and the ankle-pitch centre on its child (this robot; checked on the
model at start-up), l depends on the knee angle θ alone, l² = P + B sin θ + C cos θ, and the
row is the paper's knee acceleration l̈ = l′(θ) θ̈ + l″(θ) θ̇² (`KneeChain`); any other leg
uses the general two-point form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
import pinocchio as pin

from controller.speed_schedule import by_speed
from quickster_hil.config import check
from quickster_hil.model import RobotModel
from quickster_hil.robot import SIDES


class Phase(str, Enum):
    HOLD = "hold"
    STRAIGHTEN = "straighten"
    COLLAPSE = "collapse"


@dataclass(frozen=True)
class LegLengthConfig:
    l_max_fraction: float = 0.985  # l_max / fully straight length (keeps the knee off singularity)
    # Faster walking takes longer steps, over which a straight stance leg vaults the CoM through
    # a higher arc: it falls faster at touchdown and loses more speed in the collision (at
    # 1.3 m/s with l_max 0.985: 0.4 to 1 m/s downward at touchdown, and a fall within 12 s).
    # l_max therefore shortens linearly from l_max_fraction at fast_l_max_speeds[0] to
    # fast_l_max_fraction at fast_l_max_speeds[1] (|vx| commanded, m/s), fixed per stance at
    # touchdown; slower walking is unchanged. Measured (30 s runs, 7 start phases): 1.4 m/s
    # walks with 0.92 in all, with 0.90 or 0.94 it falls; 1.5 m/s falls with any.
    fast_l_max_fraction: float = 0.92
    fast_l_max_speeds: tuple[float, float] = (1.0, 1.3)
    # l̈_str, m/s². With reach_l_max (default) STRAIGHTEN aims, every tick, the one constant
    # acceleration that brings the leg to l_max a lead δ = straighten_lead_s after the stance's
    # nominal end βT: l̈_str = 2 (l_max − l − l̇ τ)/τ², τ = βT − t + δ (capped at
    # ±max_straighten_accel). Along an exactly tracked arc this value does not change (it *is*
    # a constant acceleration), and the leg then reaches l_max every step, so a low touchdown
    # cannot ratchet the walking height down; the re-aim is the feedback. δ > 0: the leg is still
    # lengthening at touchdown, with no stop at l_max just before it (the arrive-at-rest braking
    # of the paper's law was −0.13 g of CoM z̈ over the last 60 ms of every step). In-process,
    # truth, 0.7 m/s, peak CoM z̈ by δ: −0.02 s 0.48 g, 0 0.36, 0.03 0.18, 0.045 0.15, 0.06 0.17,
    # 0.08 0.18, 0.1 0.20, 0.15 0.34 g (the braking law: 0.22 g); docs/notation.md departure 17.
    # Without reach_l_max: the paper's fixed straighten_accel, braking to arrive at l_max at rest.
    straighten_accel: float = 1.0
    reach_l_max: bool = True
    straighten_lead_s: float = 0.05
    max_straighten_accel: float = 1.5
    # l̈_cl, m/s² (applied as −l̈_cl). The paper's collapse offsets the rise of toe-off; with flat
    # stance feet it only adds CoM fall speed at touchdown (a collision loss), so it is small here.
    collapse_accel: float = 0.3
    # m, the CoM this far from the stance foot, approaching it along its direction of travel
    # (com_along_travel), starts straightening (0: at the closest approach, mid-stance)
    straighten_distance: float = 0.0
    kp: float = 200.0  # 1/s², length hold (l_max, collapse speed limit; HOLD when walking fast)
    kd: float = 30.0  # 1/s
    # HOLD after touchdown, slow walking (below fast_l_max_speeds; from there to its upper end
    # HOLD's gains go linearly to kp/kd and β to fast_beta, fixed per stance at touchdown). Soft
    # since 2026-12-24 (200 / 30 before, then 40 / 12): the new stance leg lands shortening at
    # ~0.4 m/s, and at kd = 30 HOLD's damping alone asked l̈ ≈ +14 m/s², the CoM z̈ peak just after
    # each touchdown (real stack, estimator, 0.7 m/s: 0.65 g stiff, 0.42 g soft; the push tests
    # lose nothing measured; docs/notation.md departure 8). β = 1: no COLLAPSE in stance below
    # 1 m/s (with flat feet it only adds fall speed at touchdown).
    touchdown_kp: float = 20.0  # 1/s²
    touchdown_kd: float = 8.0  # 1/s
    beta: float = 1.0  # fraction of stance time after which the leg collapses (1: it never does)
    fast_beta: float = 0.8
    max_speed: float = 0.3  # m/s, |l̇| limit while straightening/collapsing
    # Double support: the old stance leg's machine runs on past βT, so the trailing leg COLLAPSEs
    # (the paper's collapse "counteracts the vertical component of the toe-off"). False: no task
    # there (before 2026-12-25; the QP pushed off with it, +0.22 g at touchdown; departure 18).
    trailing_leg_collapse: bool = True

    def __post_init__(self) -> None:
        check(0.5 < self.l_max_fraction < 1.0, "leg_length.l_max_fraction", "must be in (0.5, 1)")
        check(0.5 < self.fast_l_max_fraction <= self.l_max_fraction, "leg_length.fast_l_max_fraction",
              "must be in (0.5, l_max_fraction]")
        check(0.0 <= self.fast_l_max_speeds[0] < self.fast_l_max_speeds[1], "leg_length.fast_l_max_speeds",
              "must be two increasing speeds >= 0")
        check(0.0 < self.beta <= 1.0 and 0.0 < self.fast_beta <= 1.0, "leg_length.beta",
              "beta and fast_beta must be in (0, 1]")
        check(min(self.kp, self.kd, self.touchdown_kp, self.touchdown_kd) > 0, "leg_length.kp",
              "the hold gains must be > 0")
        check(self.straighten_accel > 0 and self.collapse_accel >= 0 and self.max_straighten_accel > 0,
              "leg_length.*_accel", "must be positive")
        check(self.straighten_lead_s >= 0, "leg_length.straighten_lead_s", "must be >= 0 s")


@dataclass
class LegLengthKinematics:
    l: float  # m
    l_dot: float  # m/s
    J: np.ndarray  # (nv,) ∂l/∂q in v coordinates
    Jdot_v: float  # m/s², l̈ at q̈ = 0


@dataclass(frozen=True)
class KneeChain:
    """l² = P + B sin θ + C cos θ [m²] for the knee angle θ = q[iq] (rate v[iv]): the squared
    distance |h − R(θ) a|² of a point h on the knee's parent body and a point a on its child,
    R(θ) the knee's rotation (Rodrigues' formula is affine in sin θ and cos θ)."""

    iq: int
    iv: int
    P: float
    B: float
    C: float

    def kinematics(self, q: np.ndarray, v: np.ndarray) -> LegLengthKinematics:
        """l, l̇ = l′ θ̇, J_l = l′ e_knee, J̇_l v = l″ θ̇², with 2 l l′ = (l²)′ and
        l′² + l l″ = (l²)″ / 2."""
        theta, theta_dot = float(q[self.iq]), float(v[self.iv])
        sin, cos = math.sin(theta), math.cos(theta)
        l = math.sqrt(self.P + self.B * sin + self.C * cos)
        dl = (self.B * cos - self.C * sin) / (2.0 * l)
        ddl = (-0.5 * (self.B * sin + self.C * cos) - dl * dl) / l
        J = np.zeros(len(v))
        J[self.iv] = dl
        return LegLengthKinematics(l, dl * theta_dot, J, ddl * theta_dot * theta_dot)


class LegGeometry:
    """Hip-pitch and ankle-pitch joint frames of each leg, the straight-leg length, and each
    leg's `KneeChain` where the model admits one."""

    CHECK_TOLERANCE = 1e-9  # m, closed form against forward kinematics at random configurations

    def __init__(self, robot: RobotModel):
        cfg = robot.files.config
        self.frames = {s: (robot.model.getFrameId(cfg.legs[s].hip_pitch_joint),
                           robot.model.getFrameId(cfg.legs[s].ankle_pitch_joint)) for s in SIDES}
        self.full_length = self._straight_length(robot)
        self.knee_chains = {s: knee_chain(robot, cfg.legs[s].knee_joint, self.frames[s], self.CHECK_TOLERANCE)
                            for s in SIDES}

    def _straight_length(self, robot: RobotModel) -> float:
        return _distance(robot, pin.neutral(robot.model), *self.frames["left"])

    def kinematics(self, terms, side: str) -> LegLengthKinematics:
        """l, l̇, J_l, J̇_l v of one leg (cached for the tick): the knee's closed form, or
        `kinematics_from_frames`."""
        chain = self.knee_chains[side]
        return terms.memo(("leg_length", side), lambda: self.kinematics_from_frames(terms, side)
                          if chain is None else chain.kinematics(terms.q, terms.v))

    def kinematics_from_frames(self, terms, side: str) -> LegLengthKinematics:
        """Any leg: l = ‖p_h − p_a‖, l̇ = uᵀ v_rel, J_l = uᵀ (J_h − J_a),
        J̇_l v = uᵀ (a_h − a_a)|_{q̈=0} + (‖v_rel‖² − (uᵀ v_rel)²) / l."""
        hip, ankle = self.frames[side]
        p_h, v_h, J_h, a_h = terms.point(hip)
        p_a, v_a, J_a, a_a = terms.point(ankle)
        d = p_h - p_a
        l = float(np.linalg.norm(d))
        u = d / l
        v_rel = v_h - v_a
        l_dot = float(u @ v_rel)
        Jdot_v = float(u @ (a_h - a_a) + (v_rel @ v_rel - l_dot * l_dot) / l)
        return LegLengthKinematics(l, l_dot, u @ (J_h - J_a), Jdot_v)


def knee_chain(robot: RobotModel, knee: str, frames: tuple[int, int], tolerance: float) -> KneeChain | None:
    """The leg's KneeChain, fitted from l² at θ = 0, π/2, π, if it reproduces the forward
    kinematics' hip-to-ankle distance within `tolerance` at random configurations of the whole
    robot (so l depends on the knee alone); else None."""
    model = robot.model
    joint = model.joints[model.getJointId(knee)]
    if joint.nq != 1 or joint.nv != 1:
        return None
    iq, q0 = joint.idx_q, pin.neutral(model)

    def squared(theta: float) -> float:
        q = q0.copy()
        q[iq] = theta
        return _distance(robot, q, *frames) ** 2

    at_0, at_half_pi, at_pi = squared(0.0), squared(math.pi / 2), squared(math.pi)
    chain = KneeChain(iq, joint.idx_v, 0.5 * (at_0 + at_pi), at_half_pi - 0.5 * (at_0 + at_pi),
                      0.5 * (at_0 - at_pi))
    rng = np.random.default_rng(0)
    lower, upper = np.maximum(model.lowerPositionLimit[7:], -3.0), np.minimum(model.upperPositionLimit[7:], 3.0)
    for _ in range(8):
        q = q0.copy()
        q[:3], q[3:7] = rng.normal(size=3), rng.normal(size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
        q[7:] = rng.uniform(lower, upper)
        if abs(chain.kinematics(q, np.zeros(model.nv)).l - _distance(robot, q, *frames)) > tolerance:
            return None
    return chain


def com_along_travel(p_com: np.ndarray, v_com: np.ndarray, p_foot: np.ndarray, v_min: float = 0.05) -> float:
    """s = (c − p)·ċ / max(‖ċ‖, v_min) [m], horizontal (x, y in world): the CoM relative to
    the stance foot along the CoM's own direction of travel. s < 0 while the CoM approaches the
    foot, 0 at its closest approach, whichever way the robot walks (forward, backward, sideways),
    so "the CoM within a defined distance of the stance foot" (paper §Height Control) is
    s ≥ −straighten_distance."""
    d, v = p_com[:2] - p_foot[:2], v_com[:2]
    return float(d @ v) / max(math.hypot(v[0], v[1]), v_min)


def _distance(robot: RobotModel, q: np.ndarray, frame_a: int, frame_b: int) -> float:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return float(np.linalg.norm(data.oMf[frame_a].translation - data.oMf[frame_b].translation))


class LegLengthController:
    """The HOLD → STRAIGHTEN → COLLAPSE machine of one stance phase (pure, no clock)."""

    def __init__(self, config: LegLengthConfig, full_length: float):
        self.config, self.full_length = config, full_length
        self.l_max = config.l_max_fraction * full_length
        self.phase = Phase.HOLD
        self.l0 = self.l_max
        self.l_ddot_str = 0.0  # the last STRAIGHTEN acceleration [m/s²]
        self.kp, self.kd, self.beta = config.touchdown_kp, config.touchdown_kd, config.beta  # HOLD's

    def l_max_for(self, vx: float) -> float:
        """l_max of a stance at commanded forward speed |vx| [m] (see LegLengthConfig)."""
        c = self.config
        return by_speed(vx, c.fast_l_max_speeds, c.l_max_fraction, c.fast_l_max_fraction) * self.full_length

    def touchdown(self, l_at_touchdown: float, vx: float = 0.0) -> None:
        """Start a stance phase: HOLD at the touchdown length l₀; l_max, HOLD's gains and β set
        for the speed |vx|."""
        c = self.config
        self.phase = Phase.HOLD
        self.l_max = self.l_max_for(vx)
        self.kp = by_speed(vx, c.fast_l_max_speeds, c.touchdown_kp, c.kp)
        self.kd = by_speed(vx, c.fast_l_max_speeds, c.touchdown_kd, c.kd)
        self.beta = by_speed(vx, c.fast_l_max_speeds, c.beta, c.fast_beta)
        self.l0 = min(l_at_touchdown, self.l_max)

    def update(self, t_stance: float, T_stance: float, x_com_to_foot: float,
               l: float, l_dot: float) -> float:
        """Advance the phase and return l̈_des [m/s²].

        x_com_to_foot: CoM minus stance foot along the CoM's direction of travel [m]
        (com_along_travel: negative while the CoM approaches the foot).
        """
        c = self.config
        if self.phase is not Phase.COLLAPSE and t_stance >= self.beta * T_stance:
            self.phase = Phase.COLLAPSE
        elif self.phase is Phase.HOLD and x_com_to_foot >= -c.straighten_distance:
            self.phase = Phase.STRAIGHTEN
        if self.phase is Phase.HOLD:
            return self.kp * (self.l0 - l) - self.kd * l_dot
        if self.phase is Phase.STRAIGHTEN:
            tau = self.beta * T_stance - t_stance + c.straighten_lead_s
            return self.straighten_accel(l, l_dot, tau) if c.reach_l_max else self.constant_straighten(l, l_dot)
        return self.collapse(l_dot)

    def collapse(self, l_dot: float) -> float:
        """COLLAPSE: l̈ = −l̈_cl until l̇ = −max_speed, then damped at that speed [m/s²]. Also the
        trailing leg's law in double support (trailing_leg_collapse)."""
        c = self.config
        return -c.collapse_accel if l_dot > -c.max_speed else -c.kd * (l_dot + c.max_speed)

    def straighten_accel(self, l: float, l_dot: float, tau: float) -> float:
        """l̈_str = 2 (l_max − l − l̇ τ)/τ² [m/s²]: the constant acceleration reaching l_max in τ
        seconds (τ ≥ 20 ms), capped at ±max_straighten_accel and at the speed limit l̇ ≤ max_speed;
        at l_max, hold it."""
        c = self.config
        gap = self.l_max - l
        if gap <= 1e-3:
            return c.kp * gap - c.kd * l_dot
        tau = max(tau, 0.02)
        self.l_ddot_str = float(np.clip(2.0 * (gap - l_dot * tau) / (tau * tau),
                                        -c.max_straighten_accel, c.max_straighten_accel))
        if l_dot >= c.max_speed and self.l_ddot_str > 0:
            return -c.kd * (l_dot - c.max_speed)
        return self.l_ddot_str

    def constant_straighten(self, l: float, l_dot: float) -> float:
        """The paper's law: +l̈_str = straighten_accel toward l_max, braking so the leg arrives
        at l_max at rest (braking l̇²/(2 gap)), then hold l_max [m/s²]."""
        c = self.config
        gap = self.l_max - l
        if gap <= 1e-3:
            return c.kp * gap - c.kd * l_dot
        braking = l_dot * l_dot / (2.0 * gap)
        if l_dot > 0 and braking >= c.straighten_accel:
            return -braking
        return c.straighten_accel if l_dot < c.max_speed else -c.kd * (l_dot - c.max_speed)
