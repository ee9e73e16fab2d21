"""A synthetic walking run: messages of every channel at 1 kHz with known ground truth.

There is no controller yet, so tests of the recorder and of `inspect` use this stream. The run:
stand until `walk_start_s`, then walk at VX along +x with steps of STEP_TIME (single support
for SINGLE_TIME, then double support), one push at `push_at_s`, and optionally a fall at
`fall_at_s` (forward motion stops, the base sinks, the controller goes to damping). Every
quantity a test checks has a closed form here (distance, step count, fall, timing values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import lcmtypes
from quickster_hil import channels
from quickster_hil.integrity import Sealer
from quickster_hil.robot import load_robot

VX = 0.5  # m/s, commanded and true forward speed while walking
BASE_HEIGHT = 0.95  # m
STEP_TIME = 0.5  # s
SINGLE_TIME = 0.45  # s of single support per step, then double support
STEP_WIDTH = 0.275  # m
SINK_RATE = 1.5  # m/s, base descent after a fall starts
PUSH_FORCE = (0.0, 150.0, 0.0)  # N, toward +y (90 deg)
PUSH_DURATION = 0.1  # s
HEARTBEAT_PERIOD_TICKS = 100
PROCESSES = ("sim", "estimator", "controller")
STATE_NAMES = ("p_x", "p_y", "p_z", "v_x", "v_y", "v_z", "foot_l_z", "foot_r_z")
WEIGHT = 860.0  # N


SEALER = Sealer()  # the synthetic run's messages, sealed as one publisher would seal them


def controller_tick_ms(k: int) -> float:
    return 1.0 + 0.1 * (k % 10)


def qp_solve_ms(k: int) -> float:
    return 0.5 + 0.05 * (k % 10)


def estimator_tick_ms(k: int) -> float:
    return 0.2 + 0.01 * (k % 5)


@lru_cache(maxsize=1)
def joint_names() -> tuple[str, ...]:
    return load_robot().config.joint_names


@lru_cache(maxsize=1)
def nominal_posture() -> tuple[float, ...]:
    posture = load_robot().config.nominal_posture
    return tuple(posture[n] for n in joint_names())


def steps_after(walking_time: float) -> int:
    """Touchdowns after `walking_time` s of walking: one at the end of each single support."""
    if walking_time < SINGLE_TIME:
        return 0
    return int((walking_time - SINGLE_TIME) // STEP_TIME) + 1


@dataclass(frozen=True)
class SyntheticRun:
    duration_s: float = 4.0
    rate_hz: float = 1000.0
    walk_start_s: float = 1.0
    push_at_s: float | None = 2.0
    fall_at_s: float | None = None

    @property
    def num_ticks(self) -> int:
        return int(round(self.duration_s * self.rate_hz))

    def utime(self, k: int) -> int:
        """Tick k is at (k + 1) periods: no state message has utime 0."""
        return int(round((k + 1) * 1e6 / self.rate_hz))

    # ---- ground truth in closed form ------------------------------------------------------------
    def walking_time(self, t: float) -> float:
        end = t if self.fall_at_s is None else min(t, self.fall_at_s)
        return max(0.0, end - self.walk_start_s)

    def base_x(self, t: float) -> float:
        return VX * self.walking_time(t)

    def base_vx(self, t: float) -> float:
        return VX if self.walk_start_s < t and not self.fallen(t) else 0.0

    def base_z(self, t: float) -> float:
        if not self.fallen(t):
            return BASE_HEIGHT
        return max(0.2, BASE_HEIGHT - SINK_RATE * (t - self.fall_at_s))

    def fallen(self, t: float) -> bool:
        return self.fall_at_s is not None and t > self.fall_at_s

    def step_count(self, t: float) -> int:
        return steps_after(self.walking_time(t))

    def support_side(self, t: float) -> int:
        """0 double, 1 left, 2 right (the first step stands on the left), -1 after a fall."""
        if self.fallen(t):
            return -1
        if t <= self.walk_start_s:
            return 0
        w = self.walking_time(t)
        return 0 if w % STEP_TIME >= SINGLE_TIME else 1 + int(w // STEP_TIME) % 2

    def pushing(self, t: float) -> bool:
        return self.push_at_s is not None and self.push_at_s <= t < self.push_at_s + PUSH_DURATION

    def push_tick(self) -> int | None:
        return None if self.push_at_s is None else int(round(self.push_at_s * self.rate_hz)) - 1

    def message_counts(self) -> dict[str, int]:
        """How many messages of each channel `messages` yields."""
        n = self.num_ticks
        return {channels.ROBOT_STATE: n, channels.SIM_TRUTH: n, channels.STATE_ESTIMATE: n,
                channels.JOINT_COMMAND: n, channels.CONTROLLER_STATUS: n,
                channels.HEARTBEAT: len(PROCESSES) * len(range(0, n, HEARTBEAT_PERIOD_TICKS)),
                channels.WALKING_COMMAND: 1, channels.SIM_DISTURBANCE: int(self.push_at_s is not None)}

    def messages(self, k: int) -> list[tuple[str, object]]:
        """Every message of tick k, in publishing order."""
        t = self.utime(k) * 1e-6
        out = []
        if k == 0:
            out.append((channels.WALKING_COMMAND, walking_command()))
        if k == self.push_tick():
            out.append((channels.SIM_DISTURBANCE, push()))
        out += [(channels.ROBOT_STATE, robot_state(self, k, t)), (channels.SIM_TRUTH, sim_truth(self, k, t)),
                (channels.STATE_ESTIMATE, state_estimate(self, k, t)),
                (channels.CONTROLLER_STATUS, controller_status(self, k, t)),
                (channels.JOINT_COMMAND, joint_command(self, k, t))]
        if k % HEARTBEAT_PERIOD_TICKS == 0:
            out += [(channels.HEARTBEAT, heartbeat(self, k, t, p)) for p in PROCESSES]
        return out


def _joints(msg, k: int, t: float) -> None:
    names = joint_names()
    msg.num_joints, msg.joint_name = len(names), list(names)
    msg.q = [q0 + 0.1 * math.sin(2 * math.pi * t + j) for j, q0 in enumerate(nominal_posture())]
    msg.qd = [0.2 * math.pi * math.cos(2 * math.pi * t + j) for j in range(len(names))]


def _wrenches(run: SyntheticRun, t: float) -> tuple[list[float], list[float]]:
    side = run.support_side(t)
    fz = {-1: (0.0, 0.0), 0: (WEIGHT / 2, WEIGHT / 2), 1: (WEIGHT, 0.0), 2: (0.0, WEIGHT)}[side]
    return [0.0, 0.0, fz[0], 0.0, 0.0, 0.0], [0.0, 0.0, fz[1], 0.0, 0.0, 0.0]


def robot_state(run: SyntheticRun, k: int, t: float):
    msg = lcmtypes.robot_state_t()
    msg.utime = run.utime(k)
    _joints(msg, k, t)
    msg.tau_measured = [10.0 * math.sin(2 * math.pi * t + j) for j in range(msg.num_joints)]
    msg.imu_quat_wxyz, msg.imu_gyro, msg.imu_accel = [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.01], [0.0, 0.0, 9.81]
    msg.wrench_left_in_sole, msg.wrench_right_in_sole = _wrenches(run, t)
    return msg


def _foot_positions(run: SyntheticRun, t: float) -> list[list[float]]:
    x = run.base_x(t)
    return [[x, STEP_WIDTH / 2, 0.0], [x, -STEP_WIDTH / 2, 0.0]]


def sim_truth(run: SyntheticRun, k: int, t: float):
    msg = lcmtypes.sim_truth_t()
    msg.utime = run.utime(k)
    msg.base_position_in_world = [run.base_x(t), 0.0, run.base_z(t)]
    msg.base_quat_wxyz = [1.0, 0.0, 0.0, 0.0]
    msg.base_velocity_in_world = [run.base_vx(t), 0.0, -SINK_RATE if run.fallen(t) and run.base_z(t) > 0.2 else 0.0]
    msg.base_angular_velocity_in_base = [0.0, 0.0, 0.0]
    _joints(msg, k, t)
    msg.com_position_in_world = [run.base_x(t), 0.0, run.base_z(t) + 0.05]
    msg.com_velocity_in_world = list(msg.base_velocity_in_world)
    side = run.support_side(t)
    msg.foot_contact = [side in (0, 1), side in (0, 2)]
    msg.foot_position_in_world = _foot_positions(run, t)
    msg.disturbance_body = "pelvis" if run.pushing(t) else ""
    msg.disturbance_force_in_world = list(PUSH_FORCE) if run.pushing(t) else [0.0, 0.0, 0.0]
    msg.disturbance_torque_in_world = [0.0, 0.0, 0.0]
    return msg


def state_estimate(run: SyntheticRun, k: int, t: float):
    msg = lcmtypes.state_estimate_t()
    msg.utime, msg.valid, msg.status = run.utime(k), True, ""
    msg.base_position_in_world = [run.base_x(t) + 0.01, 0.0, run.base_z(t)]
    msg.base_quat_wxyz = [1.0, 0.0, 0.0, 0.0]
    msg.base_velocity_in_world = [0.98 * run.base_vx(t), 0.0, 0.0]
    msg.base_angular_velocity_in_base = [0.0, 0.0, 0.0]
    _joints(msg, k, t)
    side = run.support_side(t)
    msg.foot_contact = [side in (0, 1), side in (0, 2)]
    msg.contact_probability = [float(c) for c in msg.foot_contact]
    msg.foot_position_in_world = _foot_positions(run, t)
    msg.num_states, msg.state_name = len(STATE_NAMES), list(STATE_NAMES)
    msg.covariance_diagonal = [1e-4 * (i + 1) for i in range(len(STATE_NAMES))]
    msg.tick_time_ms = estimator_tick_ms(k)
    msg.num_innovations, msg.innovation = 6, [1e-3 * math.sin(t + i) for i in range(6)]
    return msg


def controller_status(run: SyntheticRun, k: int, t: float):
    msg = lcmtypes.controller_status_t()
    msg.utime, msg.tick = run.utime(k), k
    msg.state_source = "estimate"
    msg.safety_state = "damping" if run.fallen(t) else "armed"
    msg.fsm_state = "stand" if t <= run.walk_start_s else "fallen" if run.fallen(t) else "walk"
    msg.support_side, msg.step_count = run.support_side(t), run.step_count(t)
    msg.time_in_state, msg.step_duration = run.walking_time(t) % STEP_TIME, STEP_TIME
    x = run.base_x(t)
    msg.alip_x, msg.alip_y, msg.alip_L_x, msg.alip_L_y = 0.05 * math.sin(t), 0.1, 2.0, 40.0
    msg.alip_predicted = [0.1, -0.1, -2.0, 42.0]
    msg.pendulum_base_in_world = [x, 0.1, 0.0]
    msg.touchdown_desired_in_world = [x + 0.25, (-1) ** run.step_count(t) * STEP_WIDTH / 2, 0.0]
    msg.swing_foot_desired_in_world = [x + 0.1, -0.1, 0.05]
    stance_phase = (run.walking_time(t) % STEP_TIME) / STEP_TIME
    msg.leg_length_phase = "hold" if stance_phase < 0.3 else "straighten" if stance_phase < 0.7 else "collapse"
    msg.leg_length, msg.leg_length_desired_accel = 0.8 + 0.02 * stance_phase, 1.0
    msg.cop_desired_in_world = [x + 0.02, 0.1, 0.0]
    msg.cop_measured_in_world = [x + 0.01, 0.1, 0.0]
    msg.com_position_in_world = [x, 0.0, run.base_z(t) + 0.05]
    msg.com_velocity_in_world = [run.base_vx(t), 0.0, 0.0]
    msg.velocity_command = [VX if t > run.walk_start_s else 0.0, 0.0, 0.0]
    msg.qp_status, msg.qp_iterations = (3 if run.fallen(t) else 0), 5 + k % 3
    msg.qp_solve_time_ms, msg.tick_time_ms = qp_solve_ms(k), controller_tick_ms(k)
    msg.num_channels, msg.channel = 2, [channels.STATE_ESTIMATE, channels.WALKING_COMMAND]
    msg.received, msg.decode_errors = [k + 1, 1], [0, 0]
    return msg


def joint_command(run: SyntheticRun, k: int, t: float):
    msg = lcmtypes.joint_command_t()
    msg.utime, msg.state_utime = run.utime(k) + 300, run.utime(k)
    msg.mode = msg.MODE_DAMPING if run.fallen(t) else msg.MODE_TORQUE
    names = joint_names()
    msg.num_joints, msg.joint_name = len(names), list(names)
    msg.tau_ff = [5.0 * math.cos(2 * math.pi * t + j) for j in range(len(names))]
    msg.q_des, msg.qd_des = list(nominal_posture()), [0.0] * len(names)
    msg.kp, msg.kd = [100.0] * len(names), [5.0] * len(names)
    return msg


def walking_command():
    msg = lcmtypes.walking_command_t()
    msg.utime, msg.walk, msg.vx = 0, True, VX  # utime 0: applies at once
    return msg


def push():
    msg = lcmtypes.sim_disturbance_t()
    msg.kind, msg.body = msg.KIND_WRENCH, "pelvis"
    msg.force_in_world, msg.torque_in_world, msg.duration = list(PUSH_FORCE), [0.0, 0.0, 0.0], PUSH_DURATION
    return msg


def heartbeat(run: SyntheticRun, k: int, t: float, process: str):
    msg = lcmtypes.heartbeat_t()
    msg.utime, msg.wall_utime, msg.process, msg.pid, msg.seq = run.utime(k), k * 1000, process, 1000, k
    msg.status = "damping: fall detected" if process == "controller" and run.fallen(t) else "ok"
    msg.num_channels, msg.channel = 1, [channels.ROBOT_STATE]
    msg.received, msg.decode_errors = [k + 1], [0]
    return msg


BAD_ROBOT_STATE = b"\x00\x01 definitely not a robot_state_t \xff"
UNKNOWN_CHANNEL = "SOMEONE_ELSES_CHANNEL"
WALL_START_US = 1_700_000_000_000_000  # log timestamps: wall clock [us since epoch]


def write_log(run: SyntheticRun, path, bad: int = 0, unknown: int = 0, wall_per_sim: float = 2.0) -> dict:
    """Write the run as an lcm-logger log (wall time = wall_per_sim x sim time); returns counts."""
    import lcm  # noqa: PLC0415 - only the log writers need it

    counts: dict[str, int] = {}
    n = run.num_ticks
    bad_ticks = {int((i + 0.5) * n / bad) for i in range(bad)}
    unknown_ticks = {int((i + 0.5) * n / unknown) for i in range(unknown)}
    log = lcm.EventLog(str(path), "w", overwrite=True)
    for k in range(n):
        wall = WALL_START_US + int(run.utime(k) * wall_per_sim)
        events = [(ch, SEALER.encode(ch, msg)) for ch, msg in run.messages(k)]
        events += [(channels.ROBOT_STATE, BAD_ROBOT_STATE)] * (k in bad_ticks)
        events += [(UNKNOWN_CHANNEL, b"opaque")] * (k in unknown_ticks)
        for channel, data in events:
            log.write_event(wall, channel, data)
            counts[channel] = counts.get(channel, 0) + 1
    log.close()
    return counts
