"""Synthetic ROBOT_STATE streams with known truth, for the estimator tests.

Truth: a `Motion` (tests/estimator/estimator_trajectory.py) gives the base pose and both sole positions;
joint angles come from numerical leg IK with Pinocchio (the same model file), so stance feet
stay exactly where the motion puts them while the base moves. Velocities are exact, not
differenced from q: the base twist comes from central differences of the analytic pose
(error ~1e-9), and the leg joint velocities solve J_sole q̇_leg = relative sole twist.
Sensors are then computed from the exact kinematics, independently of the estimator's own
formulas: the accelerometer differentiates the IMU *point* p_base + R r_imu twice (lever arm
included), the gyro is ω at the IMU, the AHRS is R_world_imu; foot wrenches follow the load
schedule. `sensor_messages` adds noise and biases.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

import lcmtypes
from quickster_hil.model import RobotModel, neutral_standing
from quickster_hil.rotations import log_so3, matrix_to_quat_wxyz, rotation_z
from estimator_trajectory import SIDES, Gait, Motion

H_POSE = 1e-5  # s, central-difference step for velocities
H_ACCEL = 1e-4  # s, for the IMU point's acceleration


@dataclass(frozen=True)
class Noise:
    """Per-sample sensor noise and biases added to the exact readings (0: exact sensors)."""

    accel_std: float = 0.02  # m/s^2 (the sim's default, sim_server/config.py)
    accel_bias: tuple[float, float, float] = (0.03, -0.02, 0.04)  # m/s^2, IMU frame (~2σ of the sim's)
    gyro_std: float = 0.003  # rad/s
    gyro_bias: tuple[float, float, float] = (0.004, -0.003, 0.002)  # rad/s, IMU frame
    ahrs_std: float = 0.001  # rad per axis, small rotation in the IMU frame
    ahrs_yaw_drift: float = 0.0  # rad/s, about world z
    encoder_std: float = 5e-5  # rad
    encoder_velocity_std: float = 0.02  # rad/s
    force_std: float = 1.0  # N

    @classmethod
    def exact(cls) -> "Noise":
        return cls(0.0, (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass
class Truth:
    """Exact trajectory sampled every dt; arrays have one row per tick."""

    dt: float
    utime: np.ndarray  # (N,) us
    p_base: np.ndarray  # (N, 3) m, world
    R_world_base: np.ndarray  # (N, 3, 3)
    v_base: np.ndarray  # (N, 3) m/s, world
    omega_base_in_base: np.ndarray  # (N, 3) rad/s
    q: np.ndarray  # (N, nj) rad
    qd: np.ndarray  # (N, nj) rad/s
    p_sole: np.ndarray  # (N, 2, 3) m, [left, right]
    load_share: np.ndarray  # (N, 2)
    f_imu: np.ndarray  # (N, 3) m/s^2, exact specific force in the IMU frame
    omega_imu: np.ndarray  # (N, 3) rad/s, exact gyro
    R_world_imu: np.ndarray  # (N, 3, 3)
    fz_total: np.ndarray  # (N,) N
    joint_names: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.utime)


class LegIK:
    """Gauss-Newton IK of both soles (6-D pose each) relative to a base held at the identity."""

    def __init__(self, robot: RobotModel):
        self.robot, self.model = robot, robot.model
        self.data = self.model.createData()
        self.cols = {s: np.array([robot.joint_v_index(n) for n in robot.files.config.legs[s].joints])
                     for s in SIDES}
        self.q = pin.neutral(self.model)
        self.q[7:] = robot.nominal_joint_positions()

    def sole_in_base(self, q_joints) -> dict[str, pin.SE3]:
        self.q[7:] = q_joints
        pin.framesForwardKinematics(self.model, self.data, self.q)
        return {s: self.data.oMf[self.robot.sole_frame[s]].copy() for s in SIDES}

    def solve(self, targets: dict[str, pin.SE3], tol: float = 1e-11, iters: int = 20) -> np.ndarray:
        """Leg joint angles (warm-started from the last solve) reaching X_base_sole targets."""
        for side, X_target in targets.items():
            fid, cols = self.robot.sole_frame[side], self.cols[side]
            for _ in range(iters):
                pin.forwardKinematics(self.model, self.data, self.q)
                pin.updateFramePlacement(self.model, self.data, fid)
                X = self.data.oMf[fid]
                err = pin.log6(X.actInv(X_target)).vector
                if np.linalg.norm(err) < tol:
                    break
                pin.computeJointJacobians(self.model, self.data, self.q)
                J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL)[:, cols]
                self.q[cols + 1] += np.linalg.solve(J, err)
            else:
                raise RuntimeError(f"leg IK did not converge for {side}: |err| = {np.linalg.norm(err):.2e}")
        return self.q[7:].copy()

    def joint_velocities(self, twists_in_base: dict[str, np.ndarray]) -> np.ndarray:
        """q̇ of the leg joints for the sole twists [v; ω] relative to the base, in base frame."""
        pin.computeJointJacobians(self.model, self.data, self.q)
        qd = np.zeros(self.robot.num_joints)
        for side, twist in twists_in_base.items():
            fid, cols = self.robot.sole_frame[side], self.cols[side]
            J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)[:, cols]
            qd[cols - 6] = np.linalg.solve(J, twist)
        return qd


def standing_motion(robot: RobotModel, gait: Gait) -> Motion:
    """The motion starting from the stand keyframe (soles from forward kinematics)."""
    q, _ = neutral_standing(robot)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    soles = {s: data.oMf[robot.sole_frame[s]].translation.copy() for s in SIDES}
    return Motion(gait, q[:3], soles)


def _omega_in_base(motion: Motion, t: float) -> np.ndarray:
    """ω_base_in_base = vee(Rᵀ Ṙ), Ṙ by central difference."""
    R_minus, R_plus = motion.base_pose(t - H_POSE)[1], motion.base_pose(t + H_POSE)[1]
    return log_so3(R_minus.T @ R_plus) / (2 * H_POSE)


def generate_truth(robot: RobotModel, gait: Gait, duration: float, dt: float = 1e-3) -> Truth:
    motion = standing_motion(robot, gait)
    ik = LegIK(robot)
    X = pin.SE3(robot.model.frames[robot.imu_frame].placement)  # IMU on the base body
    R_base_imu, r_imu = X.rotation, X.translation
    n = int(round(duration / dt)) + 1
    mass, g = robot.total_mass, -robot.model.gravity.linear[2]
    cols = {k: [] for k in ("p", "R", "v", "w", "q", "qd", "sole", "share", "f", "gyro", "Rimu", "fz")}
    for i in range(n):
        t = i * dt
        p, R = motion.base_pose(t)
        v = (motion.base_pose(t + H_POSE)[0] - motion.base_pose(t - H_POSE)[0]) / (2 * H_POSE)
        w = _omega_in_base(motion, t)
        soles = {s: motion.sole_position(t, s) for s in SIDES}
        q = ik.solve({s: pin.SE3(R.T, R.T @ (soles[s] - p)) for s in SIDES})
        twists = {}
        for s in SIDES:
            v_sole = (motion.sole_position(t + H_POSE, s) - motion.sole_position(t - H_POSE, s)) / (2 * H_POSE)
            v_rel = R.T @ (v_sole - v - np.cross(R @ w, soles[s] - p))
            twists[s] = np.concatenate([v_rel, -w])  # soles keep a fixed orientation in world
        qd = ik.joint_velocities(twists)
        a_imu = _imu_point_acceleration(motion, t, r_imu)
        R_imu = R @ R_base_imu
        a_base_z = (motion.base_pose(t + H_ACCEL)[0][2] - 2 * p[2] + motion.base_pose(t - H_ACCEL)[0][2]) / H_ACCEL ** 2
        vals = (p, R, v, w, q, qd, np.array([soles["left"], soles["right"]]),
                [motion.load_share(t, s) for s in SIDES], R_imu.T @ (a_imu - robot.model.gravity.linear),
                R_base_imu.T @ w, R_imu, mass * (g + a_base_z))
        for key, val in zip(cols, vals):
            cols[key].append(val)
    a = {k: np.array(v) for k, v in cols.items()}
    return Truth(dt, np.round(np.arange(n) * dt * 1e6).astype(np.int64), a["p"], a["R"], a["v"], a["w"],
                 a["q"], a["qd"], a["sole"], a["share"], a["f"], a["gyro"], a["Rimu"], a["fz"],
                 list(robot.joint_names))


def _imu_point_acceleration(motion: Motion, t: float, r_imu_in_base: np.ndarray) -> np.ndarray:
    """p̈ of the IMU point p_base + R_world_base r_imu by a central second difference."""
    def p_imu(tt):
        p, R = motion.base_pose(tt)
        return p + R @ r_imu_in_base
    return (p_imu(t + H_ACCEL) - 2 * p_imu(t) + p_imu(t - H_ACCEL)) / H_ACCEL ** 2


def _small_rotation(rng, std: float) -> np.ndarray:
    if std == 0.0:
        return np.eye(3)
    return pin.exp3(rng.normal(0.0, std, 3))


def robot_state(truth: Truth, i: int, noise: Noise, rng: np.random.Generator) -> lcmtypes.robot_state_t:
    """The ROBOT_STATE of tick i with noise and biases (rng advanced)."""
    nj = len(truth.joint_names)
    msg = lcmtypes.robot_state_t()
    msg.utime = int(truth.utime[i])
    msg.num_joints, msg.joint_name = nj, list(truth.joint_names)
    msg.q = (truth.q[i] + rng.normal(0.0, noise.encoder_std, nj)).tolist()
    msg.qd = (truth.qd[i] + rng.normal(0.0, noise.encoder_velocity_std, nj)).tolist()
    msg.tau_measured = [0.0] * nj  # not used by the estimator
    drift = rotation_z(noise.ahrs_yaw_drift * truth.utime[i] * 1e-6)
    R_ahrs = drift @ truth.R_world_imu[i] @ _small_rotation(rng, noise.ahrs_std)
    msg.imu_quat_wxyz = matrix_to_quat_wxyz(R_ahrs).tolist()
    msg.imu_gyro = (truth.omega_imu[i] + noise.gyro_bias + rng.normal(0.0, noise.gyro_std, 3)).tolist()
    msg.imu_accel = (truth.f_imu[i] + noise.accel_bias + rng.normal(0.0, noise.accel_std, 3)).tolist()
    fz = truth.fz_total[i] * truth.load_share[i] + rng.normal(0.0, noise.force_std, 2)
    msg.wrench_left_in_sole = [0.0, 0.0, float(fz[0]), 0.0, 0.0, 0.0]
    msg.wrench_right_in_sole = [0.0, 0.0, float(fz[1]), 0.0, 0.0, 0.0]
    return msg


def sensor_messages(truth: Truth, noise: Noise, seed: int = 0) -> list[lcmtypes.robot_state_t]:
    rng = np.random.default_rng(seed)
    return [robot_state(truth, i, noise, rng) for i in range(len(truth))]


def sim_truth(truth: Truth, i: int) -> lcmtypes.sim_truth_t:
    """SIM_TRUTH of tick i (what the sim would publish) for replay/evaluation tests."""
    msg = lcmtypes.sim_truth_t()
    msg.utime = int(truth.utime[i])
    msg.base_position_in_world = truth.p_base[i].tolist()
    msg.base_quat_wxyz = matrix_to_quat_wxyz(truth.R_world_base[i]).tolist()
    msg.base_velocity_in_world = truth.v_base[i].tolist()
    msg.base_angular_velocity_in_base = truth.omega_base_in_base[i].tolist()
    msg.num_joints, msg.joint_name = len(truth.joint_names), list(truth.joint_names)
    msg.q, msg.qd = truth.q[i].tolist(), truth.qd[i].tolist()
    msg.com_position_in_world = truth.p_base[i].tolist()  # not used by the estimator tests
    msg.com_velocity_in_world = truth.v_base[i].tolist()
    msg.foot_contact = [bool(x > 0.0) for x in truth.load_share[i]]
    msg.foot_position_in_world = truth.p_sole[i].tolist()
    return msg


def orientation_error(R_est: np.ndarray, R_true: np.ndarray) -> float:
    return float(np.linalg.norm(log_so3(R_true.T @ R_est)))



@dataclass
class Run:
    """The estimates of one run of the estimator over a synthetic stream, as arrays."""

    estimator: object
    p_base: np.ndarray  # (N, 3)
    v_base: np.ndarray  # (N, 3)
    quat_wxyz: np.ndarray  # (N, 4)
    p_sole: np.ndarray  # (N, 2, 3)
    contact: np.ndarray  # (N, 2) bool
    covariance: np.ndarray  # (N, 12)
    status: list[str]

    def position_error(self, truth: Truth) -> np.ndarray:
        return self.p_base - truth.p_base

    def velocity_error(self, truth: Truth) -> np.ndarray:
        return self.v_base - truth.v_base


def run_estimator(robot: RobotModel, truth: Truth, noise: Noise, seed: int = 0,
                  overrides: dict | None = None) -> Run:
    from estimator.config import load_config
    from estimator.core import Estimator

    est = Estimator(load_config(None, overrides), robot)
    out = [est.update(m) for m in sensor_messages(truth, noise, seed)]
    return Run(est, np.array([o.base_position_in_world for o in out]),
               np.array([o.base_velocity_in_world for o in out]),
               np.array([o.base_quat_wxyz for o in out]),
               np.array([o.foot_position_in_world for o in out]),
               np.array([o.foot_contact for o in out], dtype=bool),
               np.array([o.covariance_diagonal for o in out]),
               [o.status for o in out])
