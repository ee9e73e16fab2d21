"""The 3D part of a recording: floor, the robot posed twice (estimate and truth), contact forces,
CoM, CoP and footsteps. Callers decimate to the pose rate (<= 60 Hz); the per-pose rows are
buffered and sent in columns like the scalars. Style (sizes, colours, labels) is static."""

from __future__ import annotations

import numpy as np
import rerun as rr

from quickster_hil.recorder import paths
from quickster_hil.recorder.kinematics import RobotKinematics
from quickster_hil.recorder.series import SeriesBuffers
from quickster_hil.robot import SIDES, SoleConfig
from quickster_hil.rotations import matrix_to_quat_wxyz, quat_wxyz_to_xyzw

FORCE_SCALE = 1e-3  # m of arrow per N (body weight ~ 0.9 m)
PUSH_SCALE = 2e-3  # m of arrow per N of disturbance
MIN_CONTACT_FZ = 5.0  # N, below this a foot draws no contact arrow
TRUTH_COLOR = (60, 200, 80, 160)  # the truth robot is a green wireframe over the solid estimate
SIDE_COLORS = {"left": (230, 60, 60), "right": (60, 120, 230)}
WIREFRAME = rr.components.FillMode.MajorWireframe
SOLID = rr.components.FillMode.Solid


def _colors(variant: str, rgba: list[np.ndarray]) -> np.ndarray:
    if variant == "truth":
        return np.tile(np.array(TRUTH_COLOR, dtype=np.uint8), (len(rgba), 1))
    return (np.asarray(rgba).reshape(-1, 4) * 255).astype(np.uint8)


def usable_quaternion(quat_wxyz) -> bool:
    norm = float(np.linalg.norm(quat_wxyz))
    return bool(np.isfinite(norm)) and abs(norm - 1.0) < 0.1


class Scene:
    def __init__(self, rec: rr.RecordingStream, series: SeriesBuffers, kinematics: RobotKinematics,
                 sole: SoleConfig):
        self.rec, self.series, self.kin, self.sole = rec, series, kinematics, sole
        self.sole_poses: dict[str, dict[str, object]] = {}  # variant -> side -> X_world_sole
        self._styled: set[str] = set()

    def log_static(self) -> None:
        rec = self.rec
        rec.log(paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(paths.FLOOR, rr.Boxes3D(half_sizes=[[15.0, 15.0, 0.005]], centers=[[0.0, 0.0, -0.005]],
                                        colors=[(120, 120, 120)], fill_mode=SOLID), static=True)
        rec.log(paths.FOOTSTEPS_PLANNED, rr.Points3D.from_fields(radii=[0.02], colors=[(255, 220, 0)]), static=True)
        rec.log(paths.FOOTSTEPS_ACTUAL, rr.Boxes3D.from_fields(
            half_sizes=[[self.sole.length / 2, self.sole.width / 2, 0.004]], fill_mode=WIREFRAME), static=True)
        for variant in paths.ROBOT_VARIANTS:
            self._log_static_robot(variant)

    def _log_static_robot(self, variant: str) -> None:
        shapes, rec = self.kin.shapes, self.rec
        fill = WIREFRAME if variant == "truth" else SOLID
        boxes, capsules, spheres = shapes["boxes"], shapes["capsules"], shapes["spheres"]
        rec.log(paths.robot_shapes(variant, "boxes"),
                rr.Boxes3D(half_sizes=np.asarray(boxes.sizes).reshape(-1, 3),
                           colors=_colors(variant, boxes.colors), fill_mode=fill), static=True)
        caps = np.asarray(capsules.sizes).reshape(-1, 2)
        rec.log(paths.robot_shapes(variant, "capsules"),
                rr.Capsules3D(radii=caps[:, 0], lengths=2 * caps[:, 1],
                              colors=_colors(variant, capsules.colors)), static=True)
        rec.log(paths.robot_shapes(variant, "spheres"),
                rr.Ellipsoids3D(half_sizes=np.asarray(spheres.sizes).reshape(-1, 3),
                                colors=_colors(variant, spheres.colors), fill_mode=fill), static=True)
        rec.log(paths.robot_base(variant), rr.TransformAxes3D(0.25), static=True)

    def log_robot(self, variant: str, utime: int, p_base_in_world, quat_wxyz, joint_names, q) -> None:
        """Pose the robot `variant` by forward kinematics and remember its sole poses.

        A message without a usable orientation (unset, zero quaternion) draws nothing.
        """
        if not usable_quaternion(quat_wxyz):
            return
        self.kin.update(p_base_in_world, quat_wxyz, joint_names, q)
        rows = self.series.rows
        boxes, capsules = self.kin.shape_poses("boxes"), self.kin.shape_poses("capsules")
        rows(paths.robot_shapes(variant, "boxes"), rr.Boxes3D).add(
            utime, centers=boxes.positions, quaternions=boxes.quat_xyzw)
        rows(paths.robot_shapes(variant, "capsules"), rr.Capsules3D).add(
            utime, translations=capsules.positions, quaternions=capsules.quat_xyzw)
        rows(paths.robot_shapes(variant, "spheres"), rr.Ellipsoids3D).add(
            utime, centers=self.kin.shape_poses("spheres").positions)
        X_world_base = self.kin.base_pose()
        rows(paths.robot_base(variant), rr.Transform3D).add(
            utime, translation=X_world_base.translation[None], mat3x3=X_world_base.rotation[None])
        self.sole_poses[variant] = {side: self.kin.sole_pose(side).copy() for side in SIDES}

    def primary_sole_poses(self) -> dict[str, object] | None:
        """Sole poses from the estimate if there is one (what a real robot has), else the truth."""
        return self.sole_poses.get("estimate") or self.sole_poses.get("truth")

    def log_contact_forces(self, utime: int, wrench_left_in_sole, wrench_right_in_sole) -> None:
        """Arrows of the ground reaction force at each loaded foot's CoP (posed by kinematics).

        The wrench is at the sole origin, so the CoP in the sole frame is (-τy/fz, τx/fz, 0).
        """
        soles = self.primary_sole_poses()
        if soles is None:
            return
        origins, vectors, colors = [], [], []
        for side, wrench in zip(SIDES, (wrench_left_in_sole, wrench_right_in_sole)):
            fx, fy, fz, tx, ty, _ = wrench
            if fz < MIN_CONTACT_FZ:
                continue
            half = max(self.sole.length, self.sole.width)
            p_cop_in_sole = np.clip([-ty / fz, tx / fz, 0.0], -half, half)
            X_world_sole = soles[side]
            origins.append(X_world_sole.act(p_cop_in_sole))
            vectors.append(X_world_sole.rotation @ np.array([fx, fy, fz]) * FORCE_SCALE)
            colors.append(SIDE_COLORS[side])
        self.series.rows(paths.CONTACT_FORCES, rr.Arrows3D).add(
            utime, origins=np.reshape(origins, (-1, 3)), vectors=np.reshape(vectors, (-1, 3)),
            colors=np.reshape(np.asarray(colors, dtype=np.uint8), (-1, 3)))

    def log_point(self, path: str, utime: int, position, color, radius: float = 0.025,
                  label: str | None = None) -> None:
        if path not in self._styled:
            self._styled.add(path)
            self.rec.log(path, rr.Points3D.from_fields(colors=[color], radii=[radius],
                                                       labels=None if label is None else [label]), static=True)
        self.series.rows(path, rr.Points3D).add(utime, positions=np.reshape(position, (1, 3)))

    def log_disturbance(self, utime: int, p_base_in_world, force_in_world) -> None:
        """The disturbance SIM_TRUTH reports, as an arrow at the base (no arrow when none)."""
        force = np.asarray(force_in_world, dtype=float)
        n = 1 if np.any(force) else 0
        self.series.rows(paths.DISTURBANCE, rr.Arrows3D).add(
            utime, origins=np.reshape(p_base_in_world, (1, 3))[:n], vectors=(force * PUSH_SCALE)[None][:n])

    def log_footsteps(self, utime: int, planned: list, actual: list) -> None:
        """Every landing so far: desired touchdown points and the sole where the foot landed."""
        if planned:
            self.series.rows(paths.FOOTSTEPS_PLANNED, rr.Points3D).add(utime, positions=np.reshape(planned, (-1, 3)))
        if actual:
            self.series.rows(paths.FOOTSTEPS_ACTUAL, rr.Boxes3D).add(
                utime, centers=np.array([X.translation for _, X in actual]),
                quaternions=np.array([quat_wxyz_to_xyzw(matrix_to_quat_wxyz(X.rotation)) for _, X in actual]),
                colors=np.array([SIDE_COLORS[side] for side, _ in actual], dtype=np.uint8),
                labels=[f"{i + 1} {side}" for i, (side, _) in enumerate(actual)])
