"""Numbers of the Nadia-like robot, each with where it came from.

No public Nadia model exists. "Published" means a public fact about Nadia or the design of
record (DESIGN.md §4); "assumption" means our choice for a plausible robot of that class.
tools/gen_model.py turns these into the MJCF model and the robot config; docs/model.md
quotes them. Units: m, kg, rad, N m, kg m^2.
"""

from __future__ import annotations

from dataclasses import dataclass

# --- Whole robot ------------------------------------------------------------------------
TOTAL_MASS_TARGET = 86.0  # published: DESIGN §4 "about 85–90 kg"
COM_HEIGHT_TARGET = 0.95  # published: IHMC step-placement default CoM height for this class
STANCE_WIDTH = 0.275  # published: IHMC default stance width

# --- Legs ---------------------------------------------------------------------------------
HIP_OFFSET_Y = 0.10  # assumption: hip joint centres ±0.10 m from the pelvis centre line
HIP_OFFSET_Z = -0.06  # assumption: hip centres 6 cm below the pelvis origin
THIGH_LENGTH = 0.42  # published: DESIGN §4 "thigh and shin about 0.42 m each"
SHIN_LENGTH = 0.42  # published: DESIGN §4
ANKLE_HEIGHT = 0.08  # assumption: ankle-pitch axis 8 cm above the sole
SOLE_LENGTH = 0.25  # published: DESIGN §4 "box soles about 0.25 x 0.12 m"
SOLE_WIDTH = 0.12  # published: DESIGN §4
SOLE_THICKNESS = 0.02  # assumption: collision box thickness
SOLE_CENTER_X = 0.045  # assumption: sole centre 4.5 cm ahead of the ankle (heel 8 cm behind)

# --- Torso and arms -------------------------------------------------------------------
SPINE_OFFSET_Z = 0.08  # assumption: spine joints 8 cm above the pelvis origin
CHEST_LENGTH = 0.45  # assumption: spine joint to top of chest
SHOULDER_OFFSET = (0.0, 0.22, 0.30)  # assumption: shoulder centres relative to the spine roll joint
UPPER_ARM_LENGTH = 0.30  # assumption
FOREARM_LENGTH = 0.26  # assumption


@dataclass(frozen=True)
class JointSpec:
    """One actuated hinge: its own body, its axis in the parent body frame at q = 0."""

    name: str
    axis: tuple[float, float, float]
    range: tuple[float, float]  # rad
    torque_limit: float  # N m, published as "realistic": assumption per joint class below
    velocity_limit: float  # rad/s, assumption
    armature: float  # kg m^2, reflected rotor inertia, assumption
    damping: float  # N m s / rad, assumption


# Per joint class: torque limit, velocity limit, armature, damping. Assumptions sized for an
# ~86 kg humanoid with high-torque leg actuators (Nadia's leg actuators are reported in the
# 300+ N m class; the numbers are ours).
JOINT_CLASS = {
    "hip_yaw": (150.0, 12.0, 0.05, 0.5),
    "hip_roll": (350.0, 12.0, 0.08, 0.5),
    "hip_pitch": (350.0, 12.0, 0.08, 0.5),
    "knee": (350.0, 14.0, 0.08, 0.5),
    "ankle_pitch": (250.0, 14.0, 0.05, 0.5),
    "ankle_roll": (150.0, 14.0, 0.03, 0.5),
    "spine_yaw": (150.0, 8.0, 0.05, 0.5),
    "spine_pitch": (300.0, 8.0, 0.08, 0.5),
    "spine_roll": (300.0, 8.0, 0.08, 0.5),
    "shoulder_pitch": (120.0, 10.0, 0.03, 0.2),
    "shoulder_roll": (120.0, 10.0, 0.03, 0.2),
    "shoulder_yaw": (80.0, 10.0, 0.02, 0.2),
    "elbow": (80.0, 10.0, 0.02, 0.2),
    "wrist_yaw": (30.0, 12.0, 0.005, 0.1),
    "wrist_roll": (20.0, 12.0, 0.005, 0.1),
    "wrist_pitch": (20.0, 12.0, 0.005, 0.1),
}

# Joint ranges (rad), left side; the right side mirrors roll/yaw. Assumptions typical of
# adult-size humanoids; knee 0 is straight and cannot hyper-extend.
RANGE_LEFT = {
    "hip_yaw": (-0.8, 0.8),
    "hip_roll": (-0.5, 0.7),
    "hip_pitch": (-2.0, 0.9),
    "knee": (0.0, 2.4),
    "ankle_pitch": (-0.9, 0.7),
    "ankle_roll": (-0.45, 0.45),
    "spine_yaw": (-0.8, 0.8),
    "spine_pitch": (-0.3, 0.6),
    "spine_roll": (-0.35, 0.35),
    "shoulder_pitch": (-2.8, 2.0),
    "shoulder_roll": (-0.3, 2.6),
    "shoulder_yaw": (-2.0, 2.0),
    "elbow": (-2.4, 0.0),
    "wrist_yaw": (-1.6, 1.6),
    "wrist_roll": (-0.7, 0.7),
    "wrist_pitch": (-0.7, 0.7),
}

AXES = {
    "hip_yaw": (0, 0, 1),
    "hip_roll": (1, 0, 0),
    "hip_pitch": (0, 1, 0),
    "knee": (0, 1, 0),
    "ankle_pitch": (0, 1, 0),
    "ankle_roll": (1, 0, 0),
    "spine_yaw": (0, 0, 1),
    "spine_pitch": (0, 1, 0),
    "spine_roll": (1, 0, 0),
    "shoulder_pitch": (0, 1, 0),
    "shoulder_roll": (1, 0, 0),
    "shoulder_yaw": (0, 0, 1),
    "elbow": (0, 1, 0),
    "wrist_yaw": (0, 0, 1),
    "wrist_roll": (1, 0, 0),
    "wrist_pitch": (0, 1, 0),
}

# Link masses (kg): assumptions, distributed like an adult humanoid (legs ~36 %, trunk ~48 %,
# arms ~16 % of total) and summing to TOTAL_MASS_TARGET.
MASS = {
    "pelvis": 11.0,
    "hip_yaw": 1.0,
    "hip_roll": 1.5,
    "thigh": 7.5,
    "shin": 4.0,
    "ankle_pitch": 0.3,
    "foot": 1.4,
    "spine_yaw": 1.0,
    "spine_pitch": 1.0,
    "chest": 29.0,  # torso with head, batteries and electronics
    "shoulder_pitch": 0.8,
    "shoulder_roll": 0.8,
    "upper_arm": 2.0,
    "forearm": 1.5,
    "wrist_yaw": 0.4,
    "wrist_roll": 0.3,
    "hand": 0.6,
}

# Nominal standing posture (rad), left side; right mirrors roll/yaw. Assumption: slightly
# bent knees (hip-to-ankle 0.82 m), feet STANCE_WIDTH apart, arms relaxed.
STAND_LEFT = {
    "hip_pitch": -0.22,
    "knee": 0.44,
    "ankle_pitch": -0.22,
    "shoulder_roll": 0.15,
    "elbow": -0.35,
}


def mirrored(joint_class: str, value_left: tuple[float, float] | float, side: str):
    """Mirror a left-side range or angle to the right side for roll and yaw joints."""
    if side == "left" or not joint_class.endswith(("_roll", "_yaw")):
        return value_left
    if isinstance(value_left, tuple):
        lo, hi = value_left
        return (-hi, -lo)
    return -value_left


def joint_spec(side: str | None, joint_class: str) -> JointSpec:
    tau, vel, arm, damp = JOINT_CLASS[joint_class]
    prefix = f"{side}_" if side else ""
    rng = mirrored(joint_class, RANGE_LEFT[joint_class], side or "left")
    return JointSpec(prefix + joint_class, AXES[joint_class], rng, tau, vel, arm, damp)
