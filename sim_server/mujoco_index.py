"""Where each named thing of the robot config lives in a MuJoCo model: addresses and ids.

Built once per model from the robot config (joint order, base body, IMU sensors, sole sites,
foot bodies) so that the backend never looks anything up by name in its loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quickster_hil.config import ConfigError
from quickster_hil.robot import SIDES, RobotConfig

IMU_SENSORS = ("imu_quat", "imu_gyro", "imu_accel")  # framequat, gyro, accelerometer at the IMU site
FLOOR_BODY = "floor"  # mocap body of the scene, moved for terrain height changes
FREE_JOINT, JOINT_TRANSMISSION = 0, 0  # mjJNT_FREE, mjTRN_JOINT


@dataclass(frozen=True)
class ContactIndex:
    """What the foot wrench computation needs: each foot's colliding geoms, the floor's,
    and the sole sites (one entry per foot, in the order given to build)."""

    foot_geoms: tuple[frozenset[int], ...]
    floor_geoms: frozenset[int]
    sole_sites: tuple[int, ...]

    @classmethod
    def build(cls, m, foot_bodies: tuple[str, ...], sole_sites: tuple[str, ...],
              floor_body: str = FLOOR_BODY) -> "ContactIndex":
        return cls(
            foot_geoms=tuple(_colliding_geoms(m, _named(m.body, b, "body").id) for b in foot_bodies),
            floor_geoms=_colliding_geoms(m, _named(m.body, floor_body, "body").id),
            sole_sites=tuple(_named(m.site, s, "site").id for s in sole_sites))

    def foot_floor_contacts(self, geoms: np.ndarray) -> tuple[list[int], np.ndarray, np.ndarray]:
        """Rows of d.contact between a foot and the floor, given its (ncon, 2) geom pairs:
        (rows, foot index, sign), where sign turns 'force of geom1 on geom2' (what
        mj_contactForce returns) into 'force of the floor on the foot'."""
        floor, found = self.floor_geoms, []
        for row, (g1, g2) in enumerate(geoms.tolist()):
            for foot, foot_geoms in enumerate(self.foot_geoms):
                if g2 in foot_geoms and g1 in floor:
                    found.append((row, foot, 1.0))
                elif g1 in foot_geoms and g2 in floor:
                    found.append((row, foot, -1.0))
        return ([row for row, _, _ in found], np.array([f for _, f, _ in found], dtype=int),
                np.array([s for _, _, s in found], dtype=float))


@dataclass(frozen=True)
class ModelIndex:
    qpos_adr: np.ndarray  # per actuated joint, robot-config order
    dof_adr: np.ndarray
    actuator_id: np.ndarray
    gear: np.ndarray  # joint torque = gear * ctrl
    tau_min: np.ndarray  # N m, actuator ctrlrange times gear
    tau_max: np.ndarray
    base_body: int
    base_qpos: int  # free joint: [p (3), quat_wxyz (4)]
    base_dof: int  # free joint: [v_in_world (3), omega_in_base (3)]
    sensor_adr: dict[str, int]
    contacts: ContactIndex
    floor_mocap: int
    floor_home: np.ndarray  # m, floor mocap position in the model
    stand_key: int
    body_id: dict[str, int]

    @classmethod
    def build(cls, m, robot: RobotConfig) -> "ModelIndex":
        joints = [_named(m.joint, name, "joint") for name in robot.joint_names]
        actuators = [_actuator_of(m, j.id, j.name) for j in joints]
        gear = m.actuator_gear[actuators, 0].copy()
        ctrl_range = m.actuator_ctrlrange[actuators]
        base = _named(m.body, robot.base_body, "body").id
        free = _free_joint_of(m, base, robot.base_body)
        floor = _named(m.body, FLOOR_BODY, "body").id
        if m.body_mocapid[floor] < 0:
            raise ConfigError(f"body '{FLOOR_BODY}' must be a mocap body (terrain changes move it)")
        return cls(
            qpos_adr=np.array([m.jnt_qposadr[j.id] for j in joints]),
            dof_adr=np.array([m.jnt_dofadr[j.id] for j in joints]),
            actuator_id=np.array(actuators), gear=gear,
            tau_min=ctrl_range[:, 0] * gear, tau_max=ctrl_range[:, 1] * gear,
            base_body=base, base_qpos=int(m.jnt_qposadr[free]), base_dof=int(m.jnt_dofadr[free]),
            sensor_adr={n: int(m.sensor_adr[_named(m.sensor, n, "sensor").id]) for n in IMU_SENSORS},
            contacts=ContactIndex.build(m, tuple(robot.legs[s].foot_body for s in SIDES),
                                        tuple(robot.legs[s].sole_site for s in SIDES)),
            floor_mocap=int(m.body_mocapid[floor]), floor_home=m.body_pos[floor].copy(),
            stand_key=_named(m.key, robot.stand_keyframe, "keyframe").id,
            body_id={m.body(i).name: i for i in range(m.nbody)},
        )


def _named(accessor, name: str, kind: str):
    try:
        return accessor(name)
    except KeyError as exc:
        raise ConfigError(f"the MuJoCo model has no {kind} named '{name}'") from exc


def _actuator_of(m, joint_id: int, joint_name: str) -> int:
    for a in range(m.nu):
        if m.actuator_trntype[a] == JOINT_TRANSMISSION and m.actuator_trnid[a, 0] == joint_id:
            return a
    raise ConfigError(f"joint '{joint_name}' has no actuator with a joint transmission")


def _free_joint_of(m, body_id: int, body_name: str) -> int:
    for j in range(m.njnt):
        if m.jnt_bodyid[j] == body_id and m.jnt_type[j] == FREE_JOINT:
            return j
    raise ConfigError(f"base body '{body_name}' has no free joint")


def _colliding_geoms(m, body_id: int) -> frozenset[int]:
    return frozenset(g for g in range(m.ngeom) if m.geom_bodyid[g] == body_id
                     and (m.geom_contype[g] or m.geom_conaffinity[g]))
