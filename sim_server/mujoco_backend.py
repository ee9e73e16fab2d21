"""MuJoCo implementation of quickster_hil.backend.Backend: the only module that imports mujoco.

Rates. Physics runs at the model's timestep, 0.5 ms (2 kHz): MuJoCo's soft contacts need
solref's time constant (0.02 s) to span many steps, the 86 kg robot lands on 4-corner box
soles, and the light wrist joints (armature 0.005 kg m²) must stay stable under the explicit
PD update (k_d dt / I < 2). Control runs at 1 ms (1 kHz), the rate of IHMC-style whole-body
controllers and of the estimator; each control tick is 2 substeps and, like a joint drive's
inner loop, the command's PD is re-evaluated on every substep from the current q, q̇.

Evaluation order, so that sensors describe the state they are published with:
`read_sensors()` runs MuJoCo's position and velocity stages at the current state, applies the
tick's disturbance (its lever arm from that state) and then the acceleration stage with the
torque applied during the last substep (so accelerometer and contact forces are the ones
acting just before this instant, as a real IMU and F/T sensor would report). `advance()` then
sets the new torque and finishes the step (mj_step2) without recomputing positions; the
second substep is a full mj_step1 + mj_step2.
"""

from __future__ import annotations

import mujoco
import numpy as np

import lcmtypes
from quickster_hil.backend import JointCommandArrays
from quickster_hil.config import ConfigError
from quickster_hil.robot import SIDES, RobotFiles
from sim_server import control, messages
from sim_server.config import SimConfig
from sim_server.disturbance import Wrench
from sim_server.mismatch import MismatchReport, apply_mismatch
from sim_server.mujoco_index import ContactIndex, ModelIndex
from sim_server.sensors import NoiseModel, SensorReading, foot_wrenches_in_soles


class MujocoBackend:
    """The simulated robot: sensors in, torques out, plus ground truth and disturbances."""

    def __init__(self, robot: RobotFiles, cfg: SimConfig):
        self.cfg = cfg
        self.model = mujoco.MjModel.from_xml_path(str(robot.scene_path))
        self.data = mujoco.MjData(self.model)
        self.index = ModelIndex.build(self.model, robot.config)
        self.joint_names = robot.config.joint_names
        torque_limits = [robot.config.torque_limits[n] for n in self.joint_names]
        self.mismatch = self._apply_mismatch(torque_limits) if _mismatched(cfg) else None
        self.substeps = _substeps(cfg.control_period, self.model.opt.timestep)
        self.control_period = self.substeps * self.model.opt.timestep  # s
        self.period_utime = int(round(self.control_period * 1e6))  # µs
        self.kd_damping = control.damping_gains(torque_limits, cfg.damping.kd_per_torque_limit)
        self.viewer = None
        self.reset()

    # --- Backend protocol -------------------------------------------------------------

    def reset(self) -> None:
        """Stand keyframe, flat floor, no command (damping), noise re-seeded."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.index.stand_key)
        self.tick = 0
        self.command = JointCommandArrays.damping_only(len(self.joint_names))
        self.noise = NoiseModel(self.cfg.noise, np.random.default_rng(self.cfg.seed),
                                len(self.joint_names))
        self.set_disturbances([], 0.0)

    def read_sensors(self) -> lcmtypes.robot_state_t:
        """ROBOT_STATE at the current tick (noise drawn once per call)."""
        reading = self.noise.apply(self.exact_reading(), self.time)
        return messages.robot_state(self.utime, self.joint_names, reading)

    def write_command(self, command: JointCommandArrays) -> None:
        """Apply `command` from the next advance() on; a non-finite one raises CommandRejected
        and the previous command stays in force."""
        control.check_command(command, len(self.joint_names))
        self.command = command

    def advance(self) -> None:
        """Integrate one control period (self.substeps physics steps)."""
        m, d, ix = self.model, self.data, self.index
        for substep in range(self.substeps):
            if substep > 0 or not self._prepared:
                self._prepare()
            tau = control.joint_torque(self.command, d.qpos[ix.qpos_adr], d.qvel[ix.dof_adr],
                                       self.kd_damping, ix.tau_min, ix.tau_max)
            d.ctrl[ix.actuator_id] = tau / ix.gear
            mujoco.mj_step2(m, d)
        self._prepared = self._observed = False
        self.tick += 1

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = None

    # --- sim-only interface -----------------------------------------------------------

    @property
    def utime(self) -> int:
        return self.tick * self.period_utime

    @property
    def time(self) -> float:
        return self.utime * 1e-6

    def set_disturbances(self, wrenches: list[Wrench], terrain_height: float) -> None:
        """Pushes applied during the coming step and the floor surface height [m]."""
        self.wrenches = list(wrenches)
        self.terrain_height = float(terrain_height)
        self.data.mocap_pos[self.index.floor_mocap] = self.index.floor_home + [0.0, 0.0, terrain_height]
        self._prepared = self._observed = False

    def exact_reading(self) -> SensorReading:
        """Noise-free sensor values at the current state."""
        self._observe()
        d, ix = self.data, self.index
        adr = ix.sensor_adr
        return SensorReading(
            q=d.qpos[ix.qpos_adr].copy(), qd=d.qvel[ix.dof_adr].copy(),
            tau=d.qfrc_actuator[ix.dof_adr].copy(),
            imu_quat_wxyz=d.sensordata[adr["imu_quat"]:adr["imu_quat"] + 4].copy(),
            imu_gyro=d.sensordata[adr["imu_gyro"]:adr["imu_gyro"] + 3].copy(),
            imu_accel=d.sensordata[adr["imu_accel"]:adr["imu_accel"] + 3].copy(),
            wrench_left_in_sole=self._foot_wrench["left"], wrench_right_in_sole=self._foot_wrench["right"])

    def read_truth(self) -> lcmtypes.sim_truth_t:
        """SIM_TRUTH at the current tick (exact, no noise)."""
        return messages.sim_truth(self.utime, self.joint_names, self.truth(), self.wrenches)

    def truth(self) -> messages.Truth:
        self._observe()
        m, d, ix = self.model, self.data, self.index
        mujoco.mj_subtreeVel(m, d)
        return messages.Truth(
            p_base_in_world=d.qpos[ix.base_qpos:ix.base_qpos + 3].copy(),
            quat_wxyz_world_base=d.qpos[ix.base_qpos + 3:ix.base_qpos + 7].copy(),
            v_base_in_world=d.qvel[ix.base_dof:ix.base_dof + 3].copy(),
            omega_base_in_base=d.qvel[ix.base_dof + 3:ix.base_dof + 6].copy(),
            q=d.qpos[ix.qpos_adr].copy(), qd=d.qvel[ix.dof_adr].copy(),
            p_com_in_world=d.subtree_com[ix.base_body].copy(),
            v_com_in_world=d.subtree_linvel[ix.base_body].copy(),
            foot_contact=(self._foot_contact["left"], self._foot_contact["right"]),
            p_sole_in_world=tuple(d.site_xpos[site].copy() for site in ix.contacts.sole_sites),
            terrain_height=self.terrain_height)

    def open_viewer(self) -> None:
        """MuJoCo's passive viewer (needs a display); synced by sync_viewer()."""
        import mujoco.viewer

        self.viewer = mujoco.viewer.launch_passive(self.model, self.data)

    def sync_viewer(self) -> None:
        if self.viewer is not None and self.viewer.is_running():
            self.viewer.sync()

    # --- internals --------------------------------------------------------------------

    def _apply_mismatch(self, torque_limits) -> MismatchReport:
        """[mismatch]: change the simulated robot (seeded by `seed`, own stream), then recompute
        MuJoCo's derived constants (subtree masses, inverse weights) for it."""
        rng = np.random.default_rng([self.cfg.seed, 2])
        report = apply_mismatch(self.model, self.index.base_body, self.index.dof_adr, torque_limits,
                                self.cfg.mismatch, rng)
        mujoco.mj_setConst(self.model, self.data)
        return report

    def _prepare(self) -> None:
        """Position and velocity stages at the current state, then this tick's pushes."""
        mujoco.mj_step1(self.model, self.data)
        self._apply_wrenches()
        self._prepared = True

    def _observe(self) -> None:
        """Acceleration stage with the last applied torque; then per-foot contact wrenches."""
        if self._observed:
            return
        if not self._prepared:
            self._prepare()
        mujoco.mj_forwardSkip(self.model, self.data, mujoco.mjtStage.mjSTAGE_VEL, 0)
        wrenches, pushed = foot_contact_wrenches(self.model, self.data, self.index.contacts)
        self._foot_wrench = dict(zip(SIDES, wrenches))
        self._foot_contact = dict(zip(SIDES, pushed.tolist()))
        self._observed = True

    def _apply_wrenches(self) -> None:
        """xfrc_applied acts at the body CoM: move each push from the body origin there,
        t_com = t + (p_origin − p_com) × f (world frame)."""
        d = self.data
        d.xfrc_applied[:] = 0.0
        for w in self.wrenches:
            body = self.index.body_id[w.body]
            lever = d.xpos[body] - d.xipos[body]
            d.xfrc_applied[body, :3] += w.force_in_world
            d.xfrc_applied[body, 3:] += w.torque_in_world + np.cross(lever, w.force_in_world)


def foot_contact_wrenches(m, d, contacts: ContactIndex) -> tuple[np.ndarray, np.ndarray]:
    """Per foot: the ground's wrench on it [fx fy fz tx ty tz] in its sole frame about the
    sole origin (shape (feet, 6)), and whether the ground pushes on it (a positive normal
    force; shape (feet,)). Needs the acceleration stage (efc forces) of the current state."""
    contact = d.contact
    rows, foot, sign = contacts.foot_floor_contacts(contact.geom)
    forces = np.zeros((len(rows), 6))
    for k, row in enumerate(rows):
        mujoco.mj_contactForce(m, d, row, forces[k])  # geom1 on geom2, in the contact frame
    forces *= sign[:, None]
    R_world_contact = contact.frame[rows].reshape(-1, 3, 3).transpose(0, 2, 1)  # rows: axes
    sites = list(contacts.sole_sites)
    wrenches = foot_wrenches_in_soles(forces, R_world_contact, contact.pos[rows], foot,
                                      d.site_xpos[sites], d.site_xmat[sites].reshape(-1, 3, 3))
    pushed = np.zeros(len(sites), dtype=bool)
    pushed[foot[forces[:, 0] != 0.0]] = True
    return wrenches, pushed


def _mismatched(cfg: SimConfig) -> bool:
    mm = cfg.mismatch
    return mm.mass_scale > 0.0 or mm.frictionloss_per_torque_limit > 0.0 or mm.damping_per_torque_limit > 0.0


def _substeps(control_period: float, timestep: float) -> int:
    substeps = int(round(control_period / timestep))
    if substeps < 1 or abs(substeps * timestep - control_period) > 1e-9:
        raise ConfigError(f"'control_period' = {control_period} s must be a whole multiple of "
                          f"the model timestep {timestep} s")
    return substeps
