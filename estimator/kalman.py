"""The linear Kalman filter for legged robots (Bloesch et al. 2013; MIT Cheetah 3, Bledt 2018).

State (world frame, 12):  x = [p, v, p_L, p_R]
    p, v   position and velocity of the IMU point, the point whose acceleration the
           accelerometer measures, so that integrating it is exact (the base origin is an
           exact rigid-body offset from it: estimator/imu.py, `base_from_imu_point`);
    p_L/R  sole frame origins.
Input (3):  u = ½ (a_k−1 + a_k),  a = R_world_imu (f − b_a) + g
            the IMU-point acceleration in world [m/s²], averaged over the step (trapezoid: the
            IMU samples both ends of dt; this removes the half-sample lag of using a_k alone)
Process  x⁺ = F x + B u + w,  w ~ N(0, Q):
    F = [[I, dt I, 0, 0],      B = [[½dt² I],
         [0, I,    0, 0],           [dt I  ],
         [0, 0,    I, 0],           [0     ],
         [0, 0,    0, I]]           [0     ]]
    Q_pv = [[dt⁴/4 Σ_a, dt³/2 Σ_a], [dt³/2 Σ_a, dt² Σ_a]] = B Σ_a Bᵀ   (white acceleration
           held over dt; Σ_a: accelerometer noise, AHRS tilt, unmodelled terms)
    Q_foot = (q_stance + (1 − w) q_swing) dt I    (w ∈ [0, 1]: contact weight of that foot)
Measurements (12):  z = H x + n,  n ~ N(0, R), in the order of MEASUREMENT_NAMES, with
ρ_i = r_sole_in_base,i − r_imu_in_base the IMU-to-sole vector in the base frame:
    kinematics     z_i = R_world_base ρ_i                          = p_i − p
    zero velocity  z_i = −R_world_base (J_leg,i q̇_leg,i + ω × ρ_i)  = v   (foot i at rest)
    H = [[−I, 0, I, 0], [−I, 0, 0, I], [0, I, 0, 0], [0, I, 0, 0]]
    R: see `measurement_noise` (encoders, gyro, AHRS jitter, model terms; the zero-velocity
       rows of foot i scaled by 1/w_i, so swinging or gated feet carry ~no information).
The filter object is filterpy's KalmanFilter (update in Joseph form); F, B, Q, R are
preallocated and refreshed in place each tick so no matrices are re-allocated on the hot path.

Known approximation: the AHRS jitter of one tick enters both the process (δθ × f, tilted
gravity) and the measurements (δθ × z) but the filter treats them as independent, and the
trapezoidal input makes successive process noises correlated. With the sim's white 1 mrad
jitter this leaves the velocity covariance up to ~25 % optimistic (Monte-Carlo NEES 3.4–3.7
for 3 dof; 3.0–3.1 without jitter): tests/estimator/test_estimator_consistency.py.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

AXES = ("x", "y", "z")
# Names of the *published* states: the base origin (transformed from the IMU point) and soles.
STATE_NAMES = tuple(f"{name}_{a}" for name in ("base_position", "base_velocity", "left_foot_position",
                                               "right_foot_position") for a in AXES)
MEASUREMENT_NAMES = tuple(f"{name}_{a}" for name in (
    "left_foot_kinematics", "right_foot_kinematics",
    "left_foot_zero_velocity", "right_foot_zero_velocity") for a in AXES)
P_IMU, V_IMU = slice(0, 3), slice(3, 6)
P_FOOT = {"left": slice(6, 9), "right": slice(9, 12)}
Z_KIN = {"left": slice(0, 3), "right": slice(3, 6)}
Z_VEL = {"left": slice(6, 9), "right": slice(9, 12)}
I3 = np.eye(3)


def measurement_matrix() -> np.ndarray:
    """H (12 × 12): sole-minus-IMU-point kinematics for both feet, then the IMU-point velocity
    twice (once per foot's zero-velocity row block)."""
    H = np.zeros((12, 12))
    for side in ("left", "right"):
        H[Z_KIN[side], P_IMU] = -I3
        H[Z_KIN[side], P_FOOT[side]] = I3
        H[Z_VEL[side], V_IMU] = I3
    return H


def fill_transition(F: np.ndarray, B: np.ndarray, dt: float) -> None:
    """Write the dt-dependent entries of F (12 × 12, else identity) and B (12 × 3) in place."""
    for i in range(3):
        F[i, 3 + i] = dt
        B[i, i] = 0.5 * dt * dt
        B[3 + i, i] = dt


def fill_process_noise(Q: np.ndarray, dt: float, Sigma_a: np.ndarray,
                       q_foot_left: float, q_foot_right: float) -> None:
    """Q in place: Σ_a (3 × 3) [m²/s⁴] acceleration covariance per sample, q_foot [m²/s]
    densities of each foot's random walk."""
    Q[0:3, 0:3] = Sigma_a * (dt ** 4 / 4)
    Q[0:3, 3:6] = Q[3:6, 0:3] = Sigma_a * (dt ** 3 / 2)
    Q[3:6, 3:6] = Sigma_a * (dt * dt)
    for i in range(6, 9):
        Q[i, i] = q_foot_left * dt
        Q[i + 3, i + 3] = q_foot_right * dt


def acceleration_covariance(f_in_world: np.ndarray, accel_var: float, ahrs_var: float,
                            unmodelled_density2: float, dt: float) -> np.ndarray:
    """Σ_a of a = R̃ f + g per sample:  (σ_a² + q_u/dt) I + σ_θ² (|f|² I − f fᵀ)   [m²/s⁴].
    The AHRS jitter δθ tilts the specific force f (world frame): δa = δθ × f, so gravity leaks
    into the horizontal axes only."""
    Sigma_a = f_in_world[:, None] * (-ahrs_var * f_in_world)
    Sigma_a.flat[::4] += accel_var + unmodelled_density2 / dt + ahrs_var * np.dot(f_in_world, f_in_world)
    return Sigma_a


def skew(w: np.ndarray) -> np.ndarray:
    """[w]× such that [w]× a = w × a."""
    x, y, z = w
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def skew_rows(a: np.ndarray) -> np.ndarray:
    """[a_k]× for each row of a (n, 3) -> (n, 3, 3)."""
    S = np.zeros((len(a), 3, 3))
    S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
    S[:, 1, 0], S[:, 2, 0], S[:, 2, 1] = a[:, 2], -a[:, 1], a[:, 0]
    return S


def diagonal_blocks(R: np.ndarray) -> np.ndarray:
    """Writable (4, 3, 3) view of the 3 × 3 diagonal blocks of a (12, 12) R, in row order."""
    return np.einsum("iaib->iab", R.reshape(4, 3, 4, 3))


def measurement_noise(R: np.ndarray, R_blocks: np.ndarray, RJ: np.ndarray, z_kin: np.ndarray,
                      z_vel: np.ndarray, var: dict[str, float], joint_velocity_var: float) -> None:
    """R = G Σ Gᵀ (12 × 12, in place; R_blocks = diagonal_blocks(R)) over the noise sources of z,
    linearised:
        encoders q, q̇ (independent per leg)   ∂z_kin,i/∂q_i = R J_i,   ∂z_vel,i/∂q̇_i = −R J_i
        gyro δω (one for both feet)            ∂z_vel,i/∂δω = [z_kin,i]×
        AHRS δθ (one for every row)            ∂z/∂δθ = −[z]×        (R̃ a = z + δθ × z)
        model errors (independent)            σ_model² I on z_kin,  σ_zv² I on z_vel
    so R = σ_θ² G_θ G_θᵀ + σ_ω² G_ω G_ωᵀ + blkdiag(σ_q² RJ RJᵀ …, σ_q̇² RJ RJᵀ …) + model terms.
    The gyro and AHRS terms correlate the rows of both feet: averaging two feet does not
    average out a common orientation or rate error. var: variances keyed encoder, gyro, ahrs,
    kinematics_model, zero_velocity; joint_velocity_var: of q̇ as used (after any low-pass)."""
    JJ = RJ @ RJ.transpose(0, 2, 1)
    G_theta = -skew_rows(np.concatenate([z_kin, z_vel])).reshape(12, 3)
    np.matmul(G_theta, G_theta.T, out=R)
    R *= var["ahrs"]
    G_omega = G_theta[0:6]  # −[z_kin,i]×; the sign cancels in G Gᵀ
    R[6:, 6:] += var["gyro"] * (G_omega @ G_omega.T)
    R_blocks[0:2] += var["encoder"] * JJ + var["kinematics_model"] * I3
    R_blocks[2:4] += joint_velocity_var * JJ + var["zero_velocity"] * I3


def nis(y: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Normalised innovation squared yᵀ S⁻¹ y per row (y (n, m), S (n, m, m)); χ²_m if consistent."""
    return (y * np.linalg.solve(S, y[:, :, None])[:, :, 0]).sum(axis=1)


class LeggedKF:
    """filterpy KalmanFilter with the matrices above, refreshed in place each tick."""

    def __init__(self):
        self.kf = KalmanFilter(dim_x=12, dim_z=12, dim_u=3)
        self.kf.F, self.kf.B = np.eye(12), np.zeros((12, 3))
        self.kf.H = measurement_matrix()
        self.kf.Q = np.zeros((12, 12))
        self.kf.R = np.eye(12)
        self.kf.x = np.zeros(12)
        self.innovation = np.zeros(12)
        self._dt = 0.0

    def initialise(self, x0: np.ndarray, P0_diagonal: np.ndarray) -> None:
        self.kf.x = np.array(x0, dtype=float)
        self.kf.P = np.diag(P0_diagonal).astype(float)

    @property
    def x(self) -> np.ndarray:
        return self.kf.x

    @property
    def P(self) -> np.ndarray:
        return self.kf.P

    def move_foot(self, side: str, delta_in_world: np.ndarray) -> None:
        """p_side += δ [m]: the foot state now tracks another point of the same rigid foot."""
        self.kf.x[P_FOOT[side]] += delta_in_world

    def predict(self, u: np.ndarray, dt: float, Sigma_a: np.ndarray, q_foot: dict[str, float]) -> None:
        if dt != self._dt:  # F and B only depend on dt, which is constant at a fixed rate
            fill_transition(self.kf.F, self.kf.B, dt)
            self._dt = dt
        fill_process_noise(self.kf.Q, dt, Sigma_a, q_foot["left"], q_foot["right"])
        self.kf.predict(u=u)

    def prior_velocity_nis(self, z_vel: np.ndarray, R_vel: np.ndarray) -> np.ndarray:
        """NIS of each foot's zero-velocity block against the prior, S = P_vv + R_vel:
        z_vel (n, 3), R_vel (n, 3, 3) -> (n,)."""
        return nis(z_vel - self.kf.x[V_IMU], self.kf.P[V_IMU, V_IMU] + R_vel)

    def update(self, z: np.ndarray, R: np.ndarray) -> None:
        self.kf.update(z, R=R)
        self.innovation = self.kf.y
