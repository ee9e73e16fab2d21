"""The robot model in Pinocchio: the single adapter module for `pinocchio`.

Loads the same MJCF file MuJoCo simulates (pin.buildModelFromMJCF) and exposes the frames the
controller and estimator need by name from the robot config. Configuration layout (Pinocchio):
q = [p_base_in_world (3), quat_xyzw (4), q_joints (29)],
v = [v_base_in_base (3), omega_base_in_base (3), qd_joints (29)].
MuJoCo's free joint differs: quat_wxyz, and linear velocity in world (DESIGN §4).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from quickster_hil.robot import SIDES, RobotFiles, load_robot
from quickster_hil.rotations import world_vector_in_body


@dataclass(frozen=True)
class RobotModel:
    files: RobotFiles
    model: pin.Model
    joint_names: tuple[str, ...]  # actuated joints, in q/v order after the base
    sole_frame: dict[str, int]  # side -> frame id of the sole site
    corner_frames: dict[str, tuple[int, ...]]  # side -> frame ids of the 4 sole corners
    imu_frame: int
    base_frame: int
    chest_frame: int
    total_mass: float  # kg

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def joint_v_index(self, name: str) -> int:
        """Index of joint `name` in v (and in q minus one, the quaternion's extra entry)."""
        return 6 + self.joint_names.index(name)

    def joint_id(self, name: str) -> int:
        return self.model.getJointId(name)

    def torque_limits(self) -> np.ndarray:
        """N m, per actuated joint, from the robot config (checked against the model)."""
        return np.array([self.files.config.torque_limits[n] for n in self.joint_names])

    def nominal_joint_positions(self) -> np.ndarray:
        return np.array([self.files.config.nominal_posture[n] for n in self.joint_names])


def load_model(model_path: str | Path | None = None) -> RobotModel:
    """Load the robot model and check that it agrees with its robot config."""
    files = load_robot(model_path)
    cfg = files.config
    model = pin.buildModelFromMJCF(str(files.model_path))
    names = tuple(model.names[2:])  # 0 = universe, 1 = the floating base
    if names != cfg.joint_names:
        raise ValueError(f"{files.config_path}: joint order {cfg.joint_names} != model order {names}")
    for name in names:
        limit = model.effortLimit[6 + names.index(name)]
        if not np.isclose(limit, cfg.torque_limits[name]):
            raise ValueError(f"{files.config_path}: torque_limits.{name} = {cfg.torque_limits[name]}"
                             f" but the model's actuatorfrcrange gives {limit}")

    def frame(name: str) -> int:
        if not model.existFrame(name):
            raise ValueError(f"{files.model_path}: no frame named {name!r}")
        return model.getFrameId(name)

    return RobotModel(
        files=files,
        model=model,
        joint_names=names,
        sole_frame={s: frame(cfg.legs[s].sole_site) for s in SIDES},
        corner_frames={s: tuple(frame(c) for c in cfg.legs[s].corner_sites) for s in SIDES},
        imu_frame=frame(cfg.imu_site),
        base_frame=frame(cfg.base_body),
        chest_frame=frame(cfg.chest_body),
        total_mass=float(pin.computeTotalMass(model)),
    )


def configuration(p_base_in_world, quat_wxyz, q_joints) -> np.ndarray:
    """Pinocchio q from a base pose and joint angles (the quaternion reordered to xyzw)."""
    w, x, y, z = quat_wxyz
    return np.array((*p_base_in_world, x, y, z, w, *q_joints), dtype=float)


def velocity(quat_wxyz, v_base_in_world, omega_base_in_base, qd_joints) -> np.ndarray:
    """Pinocchio v: the base linear velocity is rotated into the base frame."""
    v_base_in_base = world_vector_in_body(quat_wxyz, v_base_in_world)
    return np.array((*v_base_in_base, *omega_base_in_base, *qd_joints), dtype=float)


def neutral_standing(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """q, v of the stand keyframe (base at the standing height, nominal posture, at rest)."""
    cfg = robot.files.config
    q = configuration([0.0, 0.0, cfg.standing_base_height], [1.0, 0, 0, 0], robot.nominal_joint_positions())
    return q, np.zeros(robot.nv)
