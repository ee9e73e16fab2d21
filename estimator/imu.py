"""IMU processing: frames, standstill bias estimation, and the lever arm to the base origin.

Frames: the AHRS reports R_world_imu; the model gives X_base_imu (R_base_imu, r_imu_in_base).
    R_world_base = R_world_imu R_imu_base
    ω_base_in_base = R_base_imu (ω_gyro − b_g)                               [rad/s]
    a_imu_in_world = R_world_imu (f − b_a) + g                               [m/s^2]
where f is the accelerometer's specific force (a − g) in the IMU frame and g = (0, 0, −9.81).

Lever arm. The accelerometer measures the acceleration of the IMU point, not of the base
origin: a_base = a_imu − α × ℓ − ω × (ω × ℓ). Rather than differentiating the gyro for α, the
filter integrates the IMU point itself (exact: estimator/kalman.py) and the base origin is the
rigid-body offset of it, with ℓ = R_world_base r_imu_in_base:
    p_base = p_imu − ℓ,      v_base = v_imu − ω_world × ℓ                    [m, m/s]
This way gyro and AHRS noise reach the base estimate only through this instantaneous offset
(σ_ω |ℓ|, σ_θ |ℓ|: ~2e-4 m/s and ~7e-5 m here) and never accumulate.

Biases: the robot starts standing still, where ω = 0 and f = R_world_imuᵀ (−g). Averaging
over the first `init_time` seconds gives b_g = mean(ω_gyro) and b_a = mean(f − R_world_imuᵀ(−g))
(b_a also absorbs a constant AHRS tilt error, which is what we want). The running mean is used
while the window is open; the window closes early if the robot is seen moving.
"""

from __future__ import annotations

import numpy as np

from estimator.config import BiasConfig


def quat_wxyz_to_matrix_fast(w: float, x: float, y: float, z: float) -> np.ndarray:
    """R from a quaternion [w, x, y, z], normalised. Same as quickster_hil.rotations
    .quat_wxyz_to_matrix in scalar arithmetic: 1.7 µs instead of 5.6 µs on the hot path."""
    n = (w * w + x * x + y * y + z * z) ** -0.5
    w, x, y, z = w * n, x * n, y * n, z * n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for 3-vectors (np.cross costs ~10x more for one pair)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


class StandstillBias:
    """Running-mean gyro and accelerometer biases over the initial standstill window."""

    def __init__(self, cfg: BiasConfig, gravity: float):
        self.cfg, self.gravity = cfg, gravity
        self.b_g = np.zeros(3)  # rad/s, IMU frame
        self.b_a = np.zeros(3)  # m/s^2, IMU frame
        self.count = 0
        self.elapsed = 0.0
        self.open = cfg.init_time > 0.0
        self.closed_reason = "" if self.open else "disabled"

    def add(self, omega_gyro: np.ndarray, f_imu: np.ndarray, R_world_imu: np.ndarray,
            dt: float) -> None:
        """Feed one standstill sample (no-op once the window is closed)."""
        if not self.open:
            return
        if (np.abs(omega_gyro).max() > self.cfg.still_gyro_limit
                or abs(np.linalg.norm(f_imu) - self.gravity) > self.cfg.still_accel_limit):
            self.open, self.closed_reason = False, "moved"
            return
        self.count += 1
        f_rest = R_world_imu[2] * self.gravity  # R_world_imuᵀ (0, 0, g): row 2 of R_world_imu
        self.b_g += (omega_gyro - self.b_g) / self.count
        self.b_a += (f_imu - f_rest - self.b_a) / self.count
        self.elapsed += dt
        if self.elapsed >= self.cfg.init_time:
            self.open, self.closed_reason = False, "done"


def base_from_imu_point(p_imu: np.ndarray, v_imu: np.ndarray, ell: np.ndarray,
                        omega_in_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p_base, v_base) = (p_imu − ℓ, v_imu − ω × ℓ),  ℓ = R_world_base r_imu_in_base  [m, m/s]."""
    return p_imu - ell, v_imu - cross3(omega_in_world, ell)


def lever_arm_variance(ell: np.ndarray, ahrs_var: float, gyro_var: float) -> np.ndarray:
    """Variance the offset adds to the 12 published states: Cov(δ × ℓ) = σ² (|ℓ|² I − ℓ ℓᵀ) on
    the diagonal of p_base (δ: AHRS rotation jitter) and of v_base (δ: gyro noise); 0 for feet."""
    d = np.dot(ell, ell) - ell * ell
    return np.concatenate([ahrs_var * d, gyro_var * d, np.zeros(6)])
