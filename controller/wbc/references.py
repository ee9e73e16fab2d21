"""What the gait layer asks of the whole-body QP each tick, as plain values."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FrameReference:
    """Desired pose and its derivatives in world axes (position m, orientation R)."""

    p: np.ndarray
    R: np.ndarray
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))
    alpha: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class ComReference:
    """Desired CoM position/velocity/acceleration in world [m, m/s, m/s²]."""

    p: np.ndarray
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class WbcReferences:
    """References for one tick.

    load_fraction[side]: 0 = swinging (no force), 1 = full support; in between the normal
    force bound ramps so forces never switch abruptly (lift-off and touchdown).
    stance_hold[side]: pose a loaded foot is held at (drift feedback); None = hold its velocity.
    """

    load_fraction: dict[str, float]
    stance_hold: dict[str, FrameReference | None]
    swing: dict[str, FrameReference | None]
    pelvis: FrameReference  # orientation used; position only for the height task
    chest_R: np.ndarray
    com: ComReference | None = None  # standing: track the CoM
    pelvis_height: float | None = None  # standing: track the pelvis height [m]
    leg_length_accel: dict[str, float | None] = field(default_factory=dict)  # l̈_des [m/s²]
    # desired CoP (world xy) of the forces on a tuple of sides: ("left",) one foot, both = net CoP
    cop: dict[tuple[str, ...], np.ndarray | None] = field(default_factory=dict)
    q_posture: np.ndarray | None = None  # joint posture target [rad]
    # loaded feet on their toes (controller.wbc.toe_off): side -> θ̈_des of the sole's pitch
    # [rad/s²], None: pitch free
    toe_off: dict[str, float | None] = field(default_factory=dict)
    com_z_accel: float | None = None  # z̈_des of the CoM [m/s²] (on the toes: vertical damping)
