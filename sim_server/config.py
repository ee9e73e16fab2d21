"""SimConfig: every tunable number of the sim server, loaded by quickster_hil.config.load.

Sections: [noise] (sensor models), [command] (staleness), [lockstep], [realtime], [damping],
[faults] (dropped states, command latency) and [mismatch] (link masses, joint friction): the
last two are sim-only test conditions, off by default, seeded by `seed` (own random streams,
so switching them on does not change the sensor noise). Defaults live here with their units
and reasons; `--config sim.toml` and `--set KEY=VALUE` override them, unknown keys are rejected
and out-of-range values raise a ConfigError that names the dotted key.

Noise defaults are per-sample standard deviations at the 1 kHz control rate:

- joint position 5e-5 rad: a 16-bit absolute encoder has an LSB of 2π/65536 ≈ 9.6e-5 rad
  (quantisation σ ≈ 2.8e-5 rad) plus a little electrical noise.
- joint velocity 0.02 rad/s: drives report a filtered derivative; the raw difference of the
  encoder above at 1 kHz would be ≈ 0.07 rad/s.
- joint torque 0.5 N m: current-based torque estimate of a 150-350 N m actuator (≈ 0.2 %).
- IMU (MicroStrain 3DM-GX5 class, the IMU used on IHMC's robots): gyro noise density
  0.005 °/s/√Hz over a 500 Hz bandwidth → 0.11 °/s ≈ 0.002 rad/s, we use 0.003 rad/s;
  accelerometer 100 µg/√Hz → 2.2 mg ≈ 0.022 m/s², we use 0.02 m/s². Turn-on biases left after
  calibration, drawn once per run from N(0, σ²): 0.002 rad/s (0.1 °/s) and 0.02 m/s² (2 mg).
  AHRS orientation jitter 1e-3 rad (0.06°) per axis; its static accuracy is ±0.25° in
  roll/pitch. Yaw drift is off by default (an AHRS without magnetometer drifts ~1e-3 rad/s).
- foot 6-axis F/T 1.0 N and 0.05 N m: foot load cells of ~2 kN range at 0.05 % of range
  (ATI Mini85-class sensors resolve 1/4 N and 1/100 N m).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from quickster_hil.config import check


@dataclass(frozen=True)
class NoiseConfig:
    enabled: bool = True
    joint_position_std: float = 5e-5  # rad
    joint_velocity_std: float = 0.02  # rad/s
    joint_torque_std: float = 0.5  # N m
    imu_orientation_std: float = 1e-3  # rad, per axis, small rotation in the IMU frame
    imu_yaw_drift_rate: float = 0.0  # rad/s, reported yaw drifts by this rate about world z
    gyro_std: float = 3e-3  # rad/s
    gyro_bias_std: float = 2e-3  # rad/s, constant per run
    accel_std: float = 0.02  # m/s^2
    accel_bias_std: float = 0.02  # m/s^2, constant per run
    foot_force_std: float = 1.0  # N
    foot_torque_std: float = 0.05  # N m

    def __post_init__(self) -> None:
        for name in ("joint_position_std", "joint_velocity_std", "joint_torque_std",
                     "imu_orientation_std", "gyro_std", "gyro_bias_std", "accel_std",
                     "accel_bias_std", "foot_force_std", "foot_torque_std"):
            value = getattr(self, name)
            check(0.0 <= value <= 100.0, f"noise.{name}", f"must be in [0, 100], got {value}")
        check(abs(self.imu_yaw_drift_rate) <= 1.0, "noise.imu_yaw_drift_rate",
              f"must be in [-1, 1] rad/s, got {self.imu_yaw_drift_rate}")

    def off(self) -> "NoiseConfig":
        return replace(self, enabled=False)


@dataclass(frozen=True)
class CommandConfig:
    # s of SIM time: a command answering a state older than this is stale -> damping.
    # 20 control ticks: a controller that misses that many is not controlling the robot.
    timeout: float = 0.02

    def __post_init__(self) -> None:
        check(0.001 <= self.timeout <= 1.0, "command.timeout",
              f"must be in [0.001, 1] s, got {self.timeout}")


@dataclass(frozen=True)
class LockstepConfig:
    startup_timeout: float = 60.0  # s wall: give up if no command ever arrives
    republish_period: float = 0.05  # s wall: re-send the first state for late subscribers
    tick_wait: float = 0.05  # s wall: wait for the answer to one tick before holding
    damping_tick_wait: float = 0.002  # s wall: shorter wait per tick while in damping

    def __post_init__(self) -> None:
        check(0.1 <= self.startup_timeout <= 3600.0, "lockstep.startup_timeout",
              f"must be in [0.1, 3600] s, got {self.startup_timeout}")
        check(0.001 <= self.republish_period <= 1.0, "lockstep.republish_period",
              f"must be in [0.001, 1] s, got {self.republish_period}")
        check(0.0001 <= self.tick_wait <= 10.0, "lockstep.tick_wait",
              f"must be in [0.0001, 10] s, got {self.tick_wait}")
        check(0.0 <= self.damping_tick_wait <= self.tick_wait, "lockstep.damping_tick_wait",
              f"must be in [0, lockstep.tick_wait] s, got {self.damping_tick_wait}")


@dataclass(frozen=True)
class RealtimeConfig:
    # ticks run back to back to catch up after a late tick; beyond that the schedule is
    # re-anchored (the lost wall time is reported, sim time does not jump). 50 ticks = 50 ms:
    # rides out a scheduler stall on a busy machine, yet never bursts for long.
    max_catchup_ticks: int = 50
    # Niceness of the process in real-time mode: a deadline-driven loop needs the CPU when
    # its deadline comes, before batch jobs on the same machine. Only a privileged user may
    # go below 0; otherwise the sim says so and keeps its niceness. (Not SCHED_FIFO: a bug
    # that spins would then freeze the machine.)
    nice: int = -10

    def __post_init__(self) -> None:
        check(0 <= self.max_catchup_ticks <= 1000, "realtime.max_catchup_ticks",
              f"must be in [0, 1000], got {self.max_catchup_ticks}")
        check(-20 <= self.nice <= 19, "realtime.nice", f"must be in [-20, 19], got {self.nice}")


@dataclass(frozen=True)
class DampingConfig:
    # kd_i = kd_per_torque_limit * torque_limit_i  [N m s/rad]: a joint saturates at
    # 1/kd_per_torque_limit = 10 rad/s, near the velocity limits, and the small wrist joints
    # (20 N m -> kd 2) stay stable under the explicit 0.5 ms update.
    kd_per_torque_limit: float = 0.1  # s/rad

    def __post_init__(self) -> None:
        check(0.0 < self.kd_per_torque_limit <= 1.0, "damping.kd_per_torque_limit",
              f"must be in (0, 1] s/rad, got {self.kd_per_torque_limit}")


@dataclass(frozen=True)
class FaultConfig:
    # Fraction of ROBOT_STATE publications dropped (SIM_TRUTH is still published): a lossy link.
    # In lockstep a dropped tick is stepped after lockstep.tick_wait on the held command.
    state_drop_fraction: float = 0.0
    # Extra latency before a received JOINT_COMMAND is applied, uniform in [0, max] (real time:
    # the transport and the drive; in lockstep it only delays the answer).
    command_latency_max: float = 0.0  # s

    def __post_init__(self) -> None:
        check(0.0 <= self.state_drop_fraction <= 0.5, "faults.state_drop_fraction",
              f"must be in [0, 0.5], got {self.state_drop_fraction}")
        check(0.0 <= self.command_latency_max <= 0.01, "faults.command_latency_max",
              f"must be in [0, 0.01] s, got {self.command_latency_max}")


@dataclass(frozen=True)
class MismatchConfig:
    # Each robot link's mass and rotational inertia are scaled together (the link's density) by
    # its own factor drawn uniformly from [1 - mass_scale, 1 + mass_scale]; the controller and
    # the estimator keep the nominal model.
    mass_scale: float = 0.0  # fraction
    # Added per actuated joint, proportional to its torque limit: Coulomb friction
    # (MuJoCo frictionloss) and viscous damping (added to the model's own 0.5 N m s/rad).
    frictionloss_per_torque_limit: float = 0.0  # fraction: 0.01 = 3.5 N m on a knee
    damping_per_torque_limit: float = 0.0  # s/rad: 0.005 = 1.75 N m s/rad on a knee

    def __post_init__(self) -> None:
        check(0.0 <= self.mass_scale <= 0.5, "mismatch.mass_scale",
              f"must be in [0, 0.5], got {self.mass_scale}")
        check(0.0 <= self.frictionloss_per_torque_limit <= 0.1, "mismatch.frictionloss_per_torque_limit",
              f"must be in [0, 0.1], got {self.frictionloss_per_torque_limit}")
        check(0.0 <= self.damping_per_torque_limit <= 0.05, "mismatch.damping_per_torque_limit",
              f"must be in [0, 0.05] s/rad, got {self.damping_per_torque_limit}")


@dataclass(frozen=True)
class SimConfig:
    seed: int = 0  # seeds every noise draw: a lockstep run is a pure function of it
    control_period: float = 0.001  # s; physics substeps = control_period / model timestep
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    command: CommandConfig = field(default_factory=CommandConfig)
    lockstep: LockstepConfig = field(default_factory=LockstepConfig)
    realtime: RealtimeConfig = field(default_factory=RealtimeConfig)
    damping: DampingConfig = field(default_factory=DampingConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    mismatch: MismatchConfig = field(default_factory=MismatchConfig)

    def __post_init__(self) -> None:
        check(0 <= self.seed < 2**63, "seed", f"must be in [0, 2^63), got {self.seed}")
        check(1e-4 <= self.control_period <= 0.01, "control_period",
              f"must be in [1e-4, 0.01] s, got {self.control_period}")
        check(self.command.timeout >= self.control_period, "command.timeout",
              "must be at least one control_period")
