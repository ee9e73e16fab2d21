"""Robot geometry and forward kinematics for drawing: the recorder's only use of pinocchio.

The visual geometry comes from the model file through Pinocchio's MJCF geometry loader
(`pin.buildGeomFromMJCF`, which handles the model's boxes, capsules and spheres). A pose is a
Pinocchio configuration; `shape_poses` returns, per primitive kind, the world placement of every
shape in the layout Rerun's Boxes3D / Capsules3D / Ellipsoids3D expect.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pinocchio as pin

from quickster_hil.model import RobotModel, configuration
from quickster_hil.robot import SIDES


@dataclass
class Shapes:
    """The static part of one primitive kind: which geometry objects, their sizes and colours."""

    geom_ids: list[int] = field(default_factory=list)
    # boxes and spheres: half sizes [m]; capsules: [radius, half_length] [m]
    sizes: list[np.ndarray] = field(default_factory=list)
    colors: list[np.ndarray] = field(default_factory=list)  # RGBA in [0, 1]


@dataclass(frozen=True)
class ShapePoses:
    """World placement of every shape of one kind: positions (n, 3) and quat_xyzw (n, 4)."""

    positions: np.ndarray
    quat_xyzw: np.ndarray


def _classify(geom_model: pin.GeometryModel) -> dict[str, Shapes]:
    shapes = {"boxes": Shapes(), "capsules": Shapes(), "spheres": Shapes()}
    for gid, obj in enumerate(geom_model.geometryObjects):
        geometry = obj.geometry
        kind = type(geometry).__name__
        if kind == "Box":
            target, size = shapes["boxes"], np.asarray(geometry.halfSide, dtype=float)
        elif kind == "Capsule":
            target, size = shapes["capsules"], np.array([geometry.radius, geometry.halfLength])
        elif kind == "Sphere":
            target, size = shapes["spheres"], np.full(3, geometry.radius)
        else:
            continue  # meshes and other primitives are not drawn (the shipped model has none)
        target.geom_ids.append(gid)
        target.sizes.append(size)
        target.colors.append(np.asarray(obj.meshColor, dtype=float))
    return shapes


class RobotKinematics:
    """Forward kinematics of the visual geometry and the sole frames."""

    def __init__(self, robot: RobotModel):
        self.robot = robot
        self.model = robot.model
        self.data = self.model.createData()
        self.geom_model = pin.buildGeomFromMJCF(self.model, str(robot.files.model_path),
                                                pin.GeometryType.VISUAL)
        self.geom_data = pin.GeometryData(self.geom_model)
        self.shapes = _classify(self.geom_model)
        self._joint_index: dict[tuple[str, ...], np.ndarray] = {}
        self._nominal = robot.nominal_joint_positions()

    def joint_positions(self, joint_names: Sequence[str], q: Sequence[float]) -> np.ndarray:
        """q in the model's joint order from a message's (names, values); missing joints: nominal."""
        names = tuple(joint_names)
        index = self._joint_index.get(names)
        if index is None:
            position = {n: i for i, n in enumerate(names)}
            index = np.array([position.get(n, -1) for n in self.robot.joint_names])
            self._joint_index[names] = index
        values = np.asarray(q, dtype=float)
        if len(values) != len(names):
            raise ValueError(f"{len(names)} joint names but {len(values)} values")
        if not len(values):
            return self._nominal.copy()
        return np.where(index >= 0, values[np.maximum(index, 0)], self._nominal)

    def update(self, p_base_in_world, quat_wxyz, joint_names, q) -> None:
        """Forward kinematics for a base pose and joint angles (names as in the message)."""
        q_pin = configuration(p_base_in_world, quat_wxyz, self.joint_positions(joint_names, q))
        pin.forwardKinematics(self.model, self.data, q_pin)
        pin.updateGeometryPlacements(self.model, self.data, self.geom_model, self.geom_data)
        for side in SIDES:
            pin.updateFramePlacement(self.model, self.data, self.robot.sole_frame[side])

    def shape_poses(self, kind: str) -> ShapePoses:
        """Placements of the shapes of `kind` after `update`.

        Capsules: Rerun draws one from its translation along its +z for `length`, Pinocchio's
        is centred on its placement, so the translation is the centre minus z · half_length.
        """
        shapes = self.shapes[kind]
        positions = np.empty((len(shapes.geom_ids), 3))
        quat_xyzw = np.empty((len(shapes.geom_ids), 4))
        for i, gid in enumerate(shapes.geom_ids):
            X_world_geom = self.geom_data.oMg[gid]
            positions[i] = X_world_geom.translation
            if kind == "capsules":
                positions[i] -= X_world_geom.rotation[:, 2] * shapes.sizes[i][1]
            quat_xyzw[i] = pin.Quaternion(X_world_geom.rotation).coeffs()
        return ShapePoses(positions, quat_xyzw)

    def base_pose(self) -> pin.SE3:
        return self.data.oMi[1]

    def sole_pose(self, side: str) -> pin.SE3:
        """X_world_sole after `update`."""
        return self.data.oMf[self.robot.sole_frame[side]]
