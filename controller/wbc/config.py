"""The whole-body QP's configuration: task weights, feedback gains and limits (frozen, from TOML)."""

from __future__ import annotations

from dataclasses import dataclass, field

from controller.wbc.solver import SolverSettings


@dataclass(frozen=True)
class WbcWeights:
    swing_foot_linear: float = 100.0
    swing_foot_angular: float = 20.0
    pelvis_orientation: float = 30.0
    chest_orientation: float = 10.0
    com: tuple[float, float, float] = (30.0, 30.0, 30.0)
    pelvis_height: float = 30.0
    # Centroidal angular-momentum damping (k̇_des = −K k; 0: no task). 0 since 2026-12-25 (0.2, then
    # 0.05 from 2026-12-24): walking, its residual is ~80 N m (the swing leg's momentum), and even at
    # 0.05 it outweighed the stance leg-length task, which got −0.9 m/s² for +1 (docs/notation.md
    # departure 12); at 0 the leg tracks within ~0.1 m/s² and the CoM z̈ peak falls by a third.
    angular_momentum: float = 0.0
    leg_length: float = 30.0
    com_vertical: float = 30.0  # the CoM's vertical acceleration on the toes (refs.com_z_accel)
    cop: float = 0.1  # per (N m)² of CoP moment residual
    posture: float = 0.01  # legs/spine: only a null-space preference
    # A swinging leg's joints: its 6-D swing task fixes all six. 0 since 2026-12-25 (was `posture`):
    # lifting the foot asks ~140 rad/s² of the swing knee, and the posture damping on it, even at
    # 0.01, had the QP lift the pelvis (lengthen the stance leg, +1.3 m/s² over l̈_des in HOLD) to
    # save swing-knee acceleration (docs/notation.md departure 12).
    swing_leg_posture: float = 0.0
    arm_posture: float = 5.0
    qdd_regularization: float = 1e-4
    force_regularization: float = 1e-5
    force_rate: float = 1e-5


@dataclass(frozen=True)
class WbcGains:
    stance_kp: float = 20.0  # 1/s², stance foot pose hold (drift feedback)
    stance_kd: float = 20.0  # 1/s
    swing_kp: float = 600.0
    swing_kd: float = 50.0
    orientation_kp: float = 300.0
    orientation_kd: float = 35.0
    com_kp: float = 60.0
    com_kd: float = 15.0
    height_kp: float = 150.0
    height_kd: float = 25.0
    posture_kp: float = 100.0
    posture_kd: float = 20.0
    angular_momentum_kd: float = 3.0  # 1/s, k̇_des = −K k


@dataclass(frozen=True)
class WbcConfig:
    weights: WbcWeights = field(default_factory=WbcWeights)
    gains: WbcGains = field(default_factory=WbcGains)
    friction_mu: float = 0.7  # below the sim's 1.0: margin for a real floor
    fz_max_per_corner: float = 2000.0  # N
    compensate_joint_damping: bool = True  # add the model's viscous damping D q̇ to τ
    joint_limit_horizon: float = 0.05  # s, look-ahead of the joint-limit rows
    joint_limit_margin: float = 0.03  # rad kept from every joint limit (knee: from straight)
    joint_limit_qdd_max: float = 500.0  # rad/s², bound on the joint-limit rows
    knee_min_angle: float = 0.2  # rad, knees never straighter than this (singularity)
    # when the warm and the cold solve both fail, solve once more with every joint's acceleration
    # bounds widened to contain q̈ = 0 (constraints.relax_joint_limits) before holding
    relax_joint_limits: bool = True
    solver: SolverSettings = field(default_factory=SolverSettings)
