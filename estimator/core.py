"""The estimator core: ROBOT_STATE in, STATE_ESTIMATE out. Pure: no I/O, no clock.

    est = Estimator(load_config(), load_model())
    estimate = est.update(robot_state)        # lcmtypes.state_estimate_t, same utime

Per tick (dt from consecutive utimes):
 1. orientation  R_world_base = R_world_imu R_imu_base (AHRS); ω from the bias-corrected gyro;
 2. contacts     hysteresis/probability/settle ramp on each sole's Fz (estimator/contact.py);
 3. predict      the IMU point with u = R_world_imu (f − b_a) + g (estimator/kalman.py);
 4. gate        each loaded foot's zero-velocity NIS against χ²₃(1 − p_fa): a foot that
                 fails is treated as swinging this tick and fades back in; a settled foot
                 failing is flagged as slipping;
 5. update       with both feet's kinematics and zero-velocity rows (estimator/kalman.py);
 6. publish      the base origin = IMU point − lever arm (estimator/imu.py).
A repeated utime returns the previous estimate unchanged; a utime that goes backwards resets
the filter (status says so). Non-finite or mis-sized input raises BadInput and changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.stats import chi2

import lcmtypes
from estimator.config import EstimatorConfig
from estimator.contact import ContactDetector
from estimator.imu import StandstillBias, base_from_imu_point, lever_arm_variance, \
    quat_wxyz_to_matrix_fast
from estimator.inputs import BadInput, Sample, read_robot_state
from estimator.kalman import P_FOOT, Z_VEL, LeggedKF, acceleration_covariance, diagonal_blocks, \
    measurement_noise, skew
from estimator.kinematics import LegKinematics, cop_in_sole
from estimator.output import Snapshot, build_estimate
from quickster_hil.model import RobotModel
from quickster_hil.robot import SIDES
from quickster_hil.rotations import matrix_to_quat_wxyz

__all__ = ["BadInput", "Diagnostics", "Estimator"]


class Frame(NamedTuple):
    """Orientation and angular velocity of one tick."""

    R_world_imu: np.ndarray
    R_world_base: np.ndarray
    omega_in_world: np.ndarray  # rad/s, bias-corrected
    omega_in_base: np.ndarray  # rad/s


@dataclass
class Diagnostics:
    """Counters a node can print or publish (they survive resets)."""

    ticks: int = 0  # estimates computed (not counting duplicates)
    duplicates: int = 0  # messages with the previous utime, answered with the previous estimate
    resets: int = 0  # utime went backwards
    bad_inputs: int = 0  # BadInput raised
    slip_ticks: dict[str, int] = field(default_factory=lambda: {s: 0 for s in SIDES})
    gated_ticks: dict[str, int] = field(default_factory=lambda: {s: 0 for s in SIDES})  # not slips
    slip_events: dict[str, int] = field(default_factory=lambda: {s: 0 for s in SIDES})


class Estimator:
    """Linear KF over [p_imu, v_imu, p_L, p_R] fusing IMU, leg kinematics and foot contact."""

    def __init__(self, config: EstimatorConfig, robot: RobotModel):
        self.config = config
        self.joint_names = list(robot.joint_names)
        self.kinematics = LegKinematics(robot)
        self.gravity = float(-robot.model.gravity.linear[2])  # m/s^2
        self.g_in_world = np.array([0.0, 0.0, -self.gravity])
        X = self.kinematics.X_base_imu
        self.R_imu_base = X.rotation.T.copy()
        self.quat_imu_base = matrix_to_quat_wxyz(self.R_imu_base)
        self.r_imu_in_base = X.translation.copy()
        self.slip_threshold = float(chi2.ppf(1.0 - config.slip.false_alarm_probability, 3))
        self.diagnostics = Diagnostics()
        n = config.noise
        self._var = {  # variances [SI²] (and squared densities) used on the hot path
            "accel": n.accel_std ** 2, "gyro": n.gyro_std ** 2, "ahrs": n.ahrs_std ** 2,
            "encoder": n.encoder_std ** 2, "kinematics_model": n.kinematics_model_std ** 2,
            "zero_velocity": n.zero_velocity_std ** 2, "accel_unmodelled": n.accel_process_density ** 2}
        self._reset()

    # -- public ---------------------------------------------------------------------------
    def update(self, robot_state) -> lcmtypes.state_estimate_t:
        """One filter step for one ROBOT_STATE; returns the estimate with the same utime."""
        try:
            sample = read_robot_state(robot_state, self.joint_names)
        except BadInput:
            self.diagnostics.bad_inputs += 1
            raise
        note = ""
        if self._last is not None:
            if sample.utime == self._last.utime:
                self.diagnostics.duplicates += 1
                return lcmtypes.state_estimate_t.decode(self._last.encode())
            if sample.utime < self._last.utime:
                note = f"reset: utime went backwards ({self._last.utime} -> {sample.utime})"
                self.diagnostics.resets += 1
                self._reset()
        frame = self._initialise(sample) if self._last is None else self._step(sample)
        self.diagnostics.ticks += 1
        self._last = build_estimate(self._snapshot(sample, frame), self.joint_names,
                                    self.quat_imu_base, note)
        return self._last

    @property
    def filter(self) -> LeggedKF:
        return self._kf

    @property
    def bias(self) -> StandstillBias:
        return self._bias

    # -- steps ----------------------------------------------------------------------------
    def _reset(self) -> None:
        self._kf = LeggedKF()
        self._contacts = {s: ContactDetector(self.config.contact) for s in SIDES}
        self._bias = StandstillBias(self.config.bias, self.gravity)
        self._slipping = {s: False for s in SIDES}
        self._rejected = {s: False for s in SIDES}
        self._nis = {s: 0.0 for s in SIDES}
        self._qd = None
        self._a_prev = None
        self._c_in_sole = [np.zeros(3), np.zeros(3)]  # m, the tracked point of each foot, sole frame
        self._R_base_sole = np.tile(np.eye(3), (2, 1, 1))  # of the last measurement_model() call
        self._R = np.zeros((12, 12))  # nominal measurement covariance, refilled in place each tick
        self._R_blocks = diagonal_blocks(self._R)
        self._last: lcmtypes.state_estimate_t | None = None

    def _frame(self, s: Sample, dt: float) -> Frame:
        """Orientation and bias-corrected angular velocity of this tick (feeds the bias window)."""
        R_world_imu = quat_wxyz_to_matrix_fast(*s.quat_wxyz)
        self._bias.add(s.omega_gyro, s.f_imu, R_world_imu, dt)
        omega_imu = s.omega_gyro - self._bias.b_g
        return Frame(R_world_imu, R_world_imu @ self.R_imu_base, R_world_imu @ omega_imu,
                     self.R_imu_base.T @ omega_imu)

    def _initialise(self, s: Sample) -> Frame:
        """Base x, y from the config; z such that the lowest sole is on z = 0; the velocity the
        loaded feet's kinematics give (at rest if none is loaded): a filter started on a robot in
        motion (a restarted estimator mid-walk) must not report it standing still."""
        self._qd = s.qd.copy()
        f = self._frame(s, 0.0)
        for side, fz in zip(SIDES, s.fz):
            self._contacts[side].reset(fz)
        rho = self.kinematics.legs(s.q).r_sole_in_base - self.r_imu_in_base  # IMU to soles, (2, 3)
        z_kin = rho @ f.R_world_base.T
        x0, y0 = self.config.init.position_xy
        p_imu = np.array([x0, y0, 0.0]) + f.R_world_base @ self.r_imu_in_base
        p_imu[2] = -z_kin[:, 2].min()
        x = np.concatenate([p_imu, self._velocity_from_feet(s, f), p_imu + z_kin[0], p_imu + z_kin[1]])
        ini = self.config.init
        P0 = np.r_[np.full(3, ini.position_std ** 2), np.full(3, ini.velocity_std ** 2),
                   np.full(6, ini.position_std ** 2)]
        self._kf.initialise(x, P0)
        self._a_prev = self._acceleration(s, f)
        return f

    def _velocity_from_feet(self, s: Sample, f: Frame) -> np.ndarray:
        """v_imu_in_world = −R (J_leg q̇ + ω × ρ), averaged over the feet above contact.force_on
        (zero velocity of a loaded foot) [m/s]; zeros if no foot is loaded."""
        loaded = [i for i, fz in enumerate(s.fz) if fz > self.config.contact.force_on]
        if not loaded:
            return np.zeros(3)
        legs = self.kinematics.legs(s.q)
        rho = legs.r_sole_in_base - self.r_imu_in_base
        qd_leg = s.qd[self.kinematics.leg_joint_rows]
        v_rel_in_base = (legs.J_leg @ qd_leg[:, :, None])[:, :, 0] + rho @ skew(f.omega_in_base).T
        return -(v_rel_in_base[loaded] @ f.R_world_base.T).mean(axis=0)

    def _acceleration(self, s: Sample, f: Frame) -> np.ndarray:
        """a_imu_in_world = R_world_imu (f − b_a) + g  [m/s²]."""
        return f.R_world_imu @ (s.f_imu - self._bias.b_a) + self.g_in_world

    def _step(self, s: Sample) -> Frame:
        """One predict/update of the filter."""
        dt = (s.utime - self._last.utime) * 1e-6
        qd = self._filter_joint_velocity(s.qd, dt)
        f = self._frame(s, dt)
        a_imu_in_world = self._acceleration(s, f)
        contacts = {side: self._contacts[side].update(fz, dt) for side, fz in zip(SIDES, s.fz)}
        n = self.config.noise
        q_foot = {side: n.foot_stance_density ** 2 + (1.0 - c.weight) * n.foot_swing_density ** 2
                  for side, c in contacts.items()}
        u = 0.5 * (self._a_prev + a_imu_in_world)  # trapezoid: samples at both ends of dt
        self._a_prev = a_imu_in_world
        v = self._var
        Sigma_a = acceleration_covariance(u - self.g_in_world, v["accel"], v["ahrs"],
                                          v["accel_unmodelled"], dt)
        self._kf.predict(u, dt, Sigma_a, q_foot)
        if self.config.contact.track_cop:
            self._move_contact_points(s, f.R_world_base)
        z = self.measurement_model(s.q, qd, f.omega_in_base, f.R_world_base, dt)
        self._gate_slips(z, contacts, dt)
        self._kf.update(z, self._weighted_R(contacts))
        return f

    def _move_contact_points(self, s: Sample, R_world_base: np.ndarray) -> None:
        """Track each foot's CoP c: its foot state moves to the new material point of the rigid
        foot, p_i += R_world_base R_base_sole (c_new − c_old), exactly (no added uncertainty)."""
        cfg, box = self.config.contact, self.kinematics.sole_box
        for i, (side, fz) in enumerate(zip(SIDES, s.fz)):
            c = cop_in_sole(fz, s.tau_xy[i], box[i], cfg.force_off, self._c_in_sole[i])
            if c is not self._c_in_sole[i]:  # a new CoP (an unloaded foot keeps its point)
                self._kf.move_foot(side, R_world_base @ (self._R_base_sole[i] @ (c - self._c_in_sole[i])))
                self._c_in_sole[i] = c

    def _snapshot(self, s: Sample, f: Frame) -> Snapshot:
        """The base origin from the IMU point (estimator/imu.py) and what the estimate reports."""
        x, P = self._kf.x, self._kf.P
        ell = f.R_world_base @ self.r_imu_in_base
        p_base, v_base = base_from_imu_point(x[0:3], x[3:6], ell, f.omega_in_world)
        covariance = P.diagonal() + lever_arm_variance(ell, self._var["ahrs"], self._var["gyro"])
        return Snapshot(s, p_base, v_base, f.omega_in_base, self._qd, x[6:12].reshape(2, 3),
                        covariance, self._kf.innovation,
                        {side: d.state for side, d in self._contacts.items()},
                        self._slipping, self._nis, self._bias.open)

    def _filter_joint_velocity(self, qd: np.ndarray, dt: float) -> np.ndarray:
        """q̇_f ← q̇_f + α (q̇ − q̇_f),  α = 1 − exp(−2π f_c dt); identity when f_c = 0."""
        fc = self.config.joint_velocity_cutoff_hz
        if fc == 0.0:
            self._qd = qd
        else:
            self._qd = self._qd + (1.0 - np.exp(-2.0 * np.pi * fc * dt)) * (qd - self._qd)
        return self._qd

    def _joint_velocity_variance(self, dt: float) -> float:
        """Var of q̇_f: σ² α / (2 − α) for the first-order low-pass (σ² when off)."""
        fc = self.config.joint_velocity_cutoff_hz
        alpha = 1.0 if fc == 0.0 else 1.0 - np.exp(-2.0 * np.pi * fc * dt)
        return self.config.noise.encoder_velocity_std ** 2 * alpha / (2.0 - alpha)

    def measurement_model(self, q, qd, omega_in_base, R_world_base, dt: float) -> np.ndarray:
        """z (12) in MEASUREMENT_NAMES order from joint angles/velocities [rad, rad/s], the
        bias-corrected ω_base_in_base [rad/s] and R_world_base; fills `self.R_nominal` with its
        covariance before contact weights. ρ = r_c_in_base − r_imu_in_base, rows [left, right], c the
        tracked point of each foot (its CoP with contact.track_cop, else the sole origin)."""
        if self.config.contact.track_cop:
            legs = self.kinematics.contact_points(q, self._c_in_sole)
            self._R_base_sole = legs.R_base_sole
        else:
            legs = self.kinematics.legs(q)
        rho = legs.r_sole_in_base - self.r_imu_in_base
        RJ = R_world_base @ legs.J_leg
        z_kin = rho @ R_world_base.T
        qd_leg = qd[self.kinematics.leg_joint_rows]
        v_rel_in_base = (legs.J_leg @ qd_leg[:, :, None])[:, :, 0] + rho @ skew(omega_in_base).T
        z_vel = -(v_rel_in_base @ R_world_base.T)
        measurement_noise(self._R, self._R_blocks, RJ, z_kin, z_vel, self._var,
                          self._joint_velocity_variance(dt))
        return np.concatenate([z_kin.ravel(), z_vel.ravel()])

    def _weighted_R(self, contacts) -> np.ndarray:
        """R with each foot's zero-velocity rows scaled by 1/√w (R_ii / w on the block, cross
        terms / √(w_i w_j): still a covariance); w = 0 for swinging or gated feet."""
        d = np.ones(12)
        for side, c in contacts.items():
            w = 0.0 if self._rejected[side] else c.weight
            d[Z_VEL[side]] = max(w, self.config.contact.min_weight) ** -0.5
        return self._R * d[:, None] * d[None, :]

    def _gate_slips(self, z: np.ndarray, contacts, dt: float) -> None:
        """χ² gate on each loaded foot's zero-velocity innovation against the prior (nominal R).

        A foot that fails is dropped this tick (w = 0), its position random walk opened and its
        touchdown ramp restarted, so it fades back in only once it is consistently at rest.
        A *settled* foot failing starts a slip episode (flagged until the foot is settled
        again, counted); a foot failing during its touchdown ramp is a landing transient."""
        nis = self._kf.prior_velocity_nis(z[6:12].reshape(2, 3), self._R_blocks[2:4])
        q_swing = self.config.noise.foot_swing_density ** 2
        d = self.diagnostics
        for i, side in enumerate(SIDES):
            c = contacts[side]
            self._nis[side] = float(nis[i])
            rejected = self.config.slip.enabled and c.in_contact and nis[i] > self.slip_threshold
            if rejected and c.settled and not self._slipping[side]:
                self._slipping[side] = True
                d.slip_events[side] += 1
            elif not c.in_contact or (c.settled and not rejected):
                self._slipping[side] = False
            if rejected:
                self._contacts[side].restart_ramp()
                self._kf.P[P_FOOT[side], P_FOOT[side]] += q_swing * dt * np.eye(3)
                d.gated_ticks[side] += not self._slipping[side]
            d.slip_ticks[side] += self._slipping[side]
            self._rejected[side] = rejected

    @property
    def R_nominal(self) -> np.ndarray:
        """R of the last measurement_model() call, before contact weights (12 × 12)."""
        return self._R

    @property
    def slipping(self) -> dict[str, bool]:
        return dict(self._slipping)

    @property
    def nis(self) -> dict[str, float]:
        """Latest zero-velocity NIS per foot (prior, nominal R)."""
        return dict(self._nis)
