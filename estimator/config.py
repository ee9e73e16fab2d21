"""Estimator configuration: frozen dataclasses with units, loaded by quickster_hil.config.

Every default says where it comes from. "Sensor" numbers are per-sample standard deviations
at the ROBOT_STATE rate (1 kHz), for the sensor class the sim models (sim_server/config.py
derives them from datasheets: MicroStrain 3DM-GX5-class IMU, 16-bit absolute encoders);
replace them with the real robot's values. "Unmodelled" numbers are our assumptions for
effects no sensor model explains (vibration, compliance, sole rolling, model errors): they
keep the filter honest on a real robot and are deliberately larger than zero.

    quickster-hil estimator --config my.toml --set noise.gyro_std=0.003
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from estimator.watchdog import WatchdogConfig
from quickster_hil import config as qconfig
from quickster_hil.config import check


@dataclass(frozen=True)
class NoiseConfig:
    # Sensor noise, per sample (white).
    accel_std: float = 0.02  # m/s^2, accelerometer (100 µg/√Hz over a 500 Hz band)
    gyro_std: float = 0.003  # rad/s, gyro (0.005 °/s/√Hz over 500 Hz = 0.002, rounded up)
    ahrs_std: float = 0.001  # rad per axis, AHRS orientation jitter (0.06°)
    encoder_std: float = 5e-5  # rad, joint position (16-bit encoder LSB 9.6e-5 rad)
    encoder_velocity_std: float = 0.02  # rad/s, joint velocity as the drive reports it
    # Unmodelled effects (our assumptions). accel_process_density sets how much the filter
    # trusts leg kinematics over integrated acceleration: on the synthetic walk 0.002 gives
    # 1.0 mm/s velocity rms, 0.005 gives 1.5, 0.02 gives 3.2; we keep 0.005 as margin for the
    # vibration and AHRS tilt errors a real robot's accelerometer sees.
    accel_process_density: float = 0.005  # m/s^2/√Hz: vibration, AHRS tilt error, timing jitter
    foot_stance_density: float = 0.002  # m/√s: random walk of a stance foot (rolling, compliance)
    foot_swing_density: float = 2.0  # m/√s: a swing foot moves freely (≫ any foot speed · √dt)
    kinematics_model_std: float = 0.002  # m: link lengths, joint compliance, sole deformation
    zero_velocity_std: float = 0.005  # m/s: micro-motion of a stance foot

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            check(value >= 0.0, f"noise.{name}", f"must be >= 0, got {value}")


@dataclass(frozen=True)
class ContactConfig:
    # Hysteresis on the sole normal force Fz; ~14 % and ~7 % of the 86 kg robot's weight.
    force_on: float = 120.0  # N, contact becomes true above this
    force_off: float = 60.0  # N, contact becomes false below this
    # contact_probability = 1 / (1 + exp(-(Fz - (on + off)/2) / probability_scale))
    probability_scale: float = 15.0  # N, (on - off)/4: p = 0.12 at force_off, 0.88 at force_on
    # After touchdown a foot's zero-velocity weight ramps 0 -> 1 over this time (impact settle;
    # our assumption for a stiff sole); it drops to 0 at once at lift-off.
    touchdown_ramp_time: float = 0.03  # s
    min_weight: float = 1e-6  # R / w is capped at R / min_weight for feet in swing
    # Track each foot's centre of pressure (from the sole wrench; held while Fz < force_off)
    # instead of the sole origin: a foot that tilts about an edge (heel strike, toe-off, a CoP
    # pushed to the edge into a soft contact) turns about its CoP, while the sole origin moves by
    # up to half a foot length × the tilt. Measured, real stack, 20 s at 0.5 m/s: horizontal
    # drift 1.0 cm / 9.2 m (0.11 %) vs 2.2 cm (0.24 %) with the sole origin, vertical rms 1.7 vs
    # 2.4 cm. Off by default for now: with it on, the walk with four 30 N s pushes (the 270° one
    # is at the measured limit, 30-35 N s) falls at 17.6 s; its estimate errors were as small
    # as without (mm/s), the gait had drifted to a worse phase for that push.
    track_cop: bool = False

    def __post_init__(self) -> None:
        check(self.force_on > self.force_off >= 0.0, "contact.force_on",
              f"must be > force_off >= 0, got on={self.force_on} off={self.force_off}")
        check(self.probability_scale > 0.0, "contact.probability_scale", "must be > 0")
        check(self.touchdown_ramp_time >= 0.0, "contact.touchdown_ramp_time", "must be >= 0")
        check(0.0 < self.min_weight < 1.0, "contact.min_weight", "must be in (0, 1)")


@dataclass(frozen=True)
class SlipConfig:
    # Chi-square gate on each loaded foot's 3-D zero-velocity innovation, NIS = yᵀ S⁻¹ y with
    # S = P_vv + R. A foot that fails is treated as swinging for that tick (R / min_weight,
    # random walk open, touchdown ramp restarted); a settled foot failing is a slip.
    enabled: bool = True
    false_alarm_probability: float = 1e-4  # per foot per tick -> threshold chi2.ppf(1 - p, 3)

    def __post_init__(self) -> None:
        check(0.0 < self.false_alarm_probability < 0.5, "slip.false_alarm_probability",
              "must be in (0, 0.5)")


@dataclass(frozen=True)
class BiasConfig:
    # Gyro and accelerometer biases are averaged while the robot stands still after start
    # (it starts in the stand keyframe); the window ends early if it moves.
    init_time: float = 0.5  # s of standstill averaging; 0 disables bias estimation
    still_gyro_limit: float = 0.03  # rad/s: |gyro| above this means "not still" (≈ 10 σ of noise)
    still_accel_limit: float = 0.5  # m/s^2: | |f| - g | above this means "not still"

    def __post_init__(self) -> None:
        check(self.init_time >= 0.0, "bias.init_time", "must be >= 0")


@dataclass(frozen=True)
class InitConfig:
    position_xy: tuple[float, float] = (0.0, 0.0)  # m, base x, y at start (z from kinematics)
    position_std: float = 1e-3  # m, initial base and foot position uncertainty
    velocity_std: float = 0.01  # m/s, initial base velocity uncertainty (from the loaded feet, or at rest)


@dataclass(frozen=True)
class EstimatorConfig:
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    slip: SlipConfig = field(default_factory=SlipConfig)
    bias: BiasConfig = field(default_factory=BiasConfig)
    init: InitConfig = field(default_factory=InitConfig)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)  # stale / inconsistent sensors (node)
    # First-order low-pass on the joint velocities (published and used by the filter); 0 = off.
    joint_velocity_cutoff_hz: float = 0.0  # Hz

    def __post_init__(self) -> None:
        check(self.joint_velocity_cutoff_hz >= 0.0, "joint_velocity_cutoff_hz", "must be >= 0")


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> EstimatorConfig:
    """Defaults, then the optional TOML file, then dotted `--set` overrides (strict keys)."""
    return qconfig.load(EstimatorConfig, path, overrides)
