"""MuJoCo and a controller core in one process, lockstep at 1 kHz, no LCM (tests only).

The sim is sim_server's own backend; the core reads SIM_TRUTH, optionally re-expressed in a
world frame W' = (p_offset, yaw_offset) of its own, as an estimator restarted mid-walk would
report it (its world frame starts wherever the robot is): p' = R_z(ψ₀) p + p₀, q' = q_z(ψ₀) q,
v' = R_z(ψ₀) v, body rates unchanged. `snapshot()` / `restore()` save and restore the sim's
full integration state, so several tests start from one walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from controller.core import Quickster, WalkingRequest
from controller.state import from_message
from quickster_hil.backend import JointCommandArrays
from quickster_hil.robot import load_robot
from quickster_hil.rotations import quat_multiply_wxyz, quat_wxyz_to_matrix, rotation_z, yaw_of
from sim_server.config import SimConfig
from sim_server.mujoco_backend import MujocoBackend

STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass(frozen=True)
class WorldOffset:
    """Pose of the true world frame in the core's world frame."""

    p: tuple[float, float] = (0.0, 0.0)  # m
    yaw: float = 0.0  # rad

    def apply(self, msg) -> None:
        """Re-express a sim_truth_t in the core's world frame, in place."""
        R = rotation_z(self.yaw)
        p0 = np.array([self.p[0], self.p[1], 0.0])
        q_yaw = np.array([math.cos(self.yaw / 2), 0.0, 0.0, math.sin(self.yaw / 2)])
        msg.base_position_in_world = (R @ np.asarray(msg.base_position_in_world) + p0).tolist()
        msg.base_quat_wxyz = quat_multiply_wxyz(q_yaw, msg.base_quat_wxyz).tolist()
        msg.base_velocity_in_world = (R @ np.asarray(msg.base_velocity_in_world)).tolist()


@dataclass
class Sample:
    t: float  # s
    p_com_in_world: np.ndarray  # true world
    v_com_in_world: np.ndarray
    base_height: float  # m
    tilt: float  # rad, angle of the base z axis from vertical
    base_yaw: float  # rad
    fsm_state: str
    support_side: int
    time_in_state: float  # s


class ClosedLoop:
    def __init__(self, robot, core: Quickster, offset: WorldOffset = WorldOffset(), source: str = "truth"):
        self.robot, self.core, self.offset, self.source = robot, core, offset, source
        self.backend = MujocoBackend(load_robot(None), SimConfig())
        self.zero = np.zeros(robot.num_joints)
        self.samples: list[Sample] = []

    @property
    def time(self) -> float:
        return self.backend.time

    def tick(self, request: WalkingRequest, damping: bool = False, utime_shift: int = 0):
        """One 1 kHz tick: the core's torques, or the sim's own damping (τ = −k_d q̇). The core
        sees the state's utime shifted by utime_shift [µs]. Returns the core's output (None: damping)."""
        truth = self.backend.read_truth()
        command = JointCommandArrays.damping_only(self.robot.num_joints)
        out = None
        if not damping:
            msg = self.backend.read_truth()  # the core's copy, in its own frame and clock
            self.offset.apply(msg)
            msg.utime += utime_shift
            out = self.core.step(from_message(msg, self.source), request)
            command = JointCommandArrays(out.damping, out.tau, self.zero, self.zero, self.zero, self.zero)
        self.samples.append(sample(truth, out))
        self.backend.write_command(command)
        self.backend.advance()
        return out

    def run(self, seconds: float, request: WalkingRequest, damping: bool = False) -> None:
        for _ in range(int(round(seconds / self.backend.control_period))):
            self.tick(request, damping)

    def snapshot(self):
        b = self.backend
        state = np.empty(mujoco.mj_stateSize(b.model, STATE_SPEC))
        mujoco.mj_getState(b.model, b.data, state, STATE_SPEC)
        return state, b.tick, b.command

    def restore(self, snap) -> None:
        b = self.backend
        state, b.tick, b.command = snap
        mujoco.mj_setState(b.model, b.data, state, STATE_SPEC)
        b._prepared = b._observed = False
        self.samples = []


def sample(truth, out) -> Sample:
    """What a tick did, in the true world frame (out None: a damping tick)."""
    R = quat_wxyz_to_matrix(truth.base_quat_wxyz)
    status = out.status if out is not None else None
    return Sample(truth.utime * 1e-6, np.array(truth.com_position_in_world), np.array(truth.com_velocity_in_world),
                  float(truth.base_position_in_world[2]), float(math.acos(min(1.0, R[2, 2]))), yaw_of(R),
                  status.fsm_state if status else "damping", status.support_side if status else -1,
                  status.time_in_state if status else 0.0)
