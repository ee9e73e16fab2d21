"""Test-only stand-ins for the sim and the estimator, so the launcher can be tested before (and
independently of) the real processes. Not physics: a kinematic robot that moves exactly as its
WALKING_COMMAND asks, and "falls" (base drops and tips over) when a push's impulse exceeds
FALL_IMPULSE_NS. They speak the real channels, the sim in lockstep like sim_server.

    python tests/launcher/fake_nodes.py sim --lcm-url URL [--dt 0.001]
    python tests/launcher/fake_nodes.py estimator --lcm-url URL [--offset-x 0.01]
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import lcmtypes  # noqa: E402
from quickster_hil import channels  # noqa: E402
from quickster_hil.bus import Bus, Heartbeat  # noqa: E402
from quickster_hil.robot import load_robot  # noqa: E402

FALL_IMPULSE_NS = 40.0  # N s: a push with more impulse than this knocks the fake robot over
FALL_DURATION_S = 0.5  # s from the end of such a push to lying on the floor
# The stand-in sim runs at most this much faster than real time. A real lockstep stack runs at
# 0.15-0.3x; unpaced, the stand-in ran so fast on a loaded 2-core machine that the launcher fell
# more than its 0.5 s of sim-time lead behind it and a scheduled push arrived after its start
# (the CI failure of 4bdadea: pushes[0].applied_at_s None).
MAX_REAL_TIME_FACTOR = 2.0


class KinematicRobot:
    def __init__(self, robot):
        self.names, self.posture = robot.joint_names, robot.nominal_posture
        self.height = robot.standing_base_height
        self.x = self.y = self.heading = self.vx = self.vy = 0.0
        self.commands: list = []  # WALKING_COMMANDs, applied from their utime
        self.pushes: list = []  # SIM_DISTURBANCE wrenches
        self.terrain = 0.0
        self.fall_start_s: float | None = None

    def command_at(self, utime: int):
        due = [c for c in self.commands if c.utime <= utime]
        return max(due, key=lambda c: c.utime) if due else None

    def force_at(self, t_s: float) -> list[float]:
        for p in self.pushes:
            if p.kind == p.KIND_WRENCH and p.utime * 1e-6 <= t_s < p.utime * 1e-6 + p.duration:
                return list(p.force_in_world)
        return [0.0, 0.0, 0.0]

    def step(self, utime: int, dt: float) -> None:
        t = utime * 1e-6
        cmd = self.command_at(utime)
        walking = cmd is not None and cmd.walk and self.fall_start_s is None
        forward, left, rate = (cmd.vx, cmd.vy, cmd.yaw_rate) if walking else (0.0, 0.0, 0.0)
        c, s = math.cos(self.heading), math.sin(self.heading)
        self.vx, self.vy = c * forward - s * left, s * forward + c * left
        self.x, self.y, self.heading = self.x + self.vx * dt, self.y + self.vy * dt, self.heading + rate * dt
        for p in self.pushes:
            end = p.utime * 1e-6 + p.duration
            if p.kind == p.KIND_WRENCH and self.fall_start_s is None and t >= end \
                    and math.hypot(*p.force_in_world[:2]) * p.duration > FALL_IMPULSE_NS:
                self.fall_start_s = end
            if p.kind == p.KIND_TERRAIN and p.utime * 1e-6 <= t:
                self.terrain = p.terrain_height

    def fallen_fraction(self, t_s: float) -> float:
        if self.fall_start_s is None or t_s < self.fall_start_s:
            return 0.0
        return min(1.0, (t_s - self.fall_start_s) / FALL_DURATION_S)

    def truth(self, utime: int) -> lcmtypes.sim_truth_t:
        k = self.fallen_fraction(utime * 1e-6)
        tilt = k * math.radians(85)
        msg = lcmtypes.sim_truth_t()
        msg.utime = utime
        msg.base_position_in_world = [self.x, self.y, self.terrain + self.height * (1 - 0.8 * k)]
        # heading about z, then the fall tilts it about its own y axis
        cy, sy, ct, st = math.cos(self.heading / 2), math.sin(self.heading / 2), math.cos(tilt / 2), math.sin(tilt / 2)
        msg.base_quat_wxyz = [cy * ct, -sy * st, cy * st, sy * ct]
        msg.base_velocity_in_world = [self.vx, self.vy, 0.0]
        msg.num_joints, msg.joint_name = len(self.names), list(self.names)
        msg.q = [self.posture[n] for n in self.names]
        msg.qd = [0.0] * len(self.names)
        msg.com_position_in_world = [self.x, self.y, msg.base_position_in_world[2] + 0.05]
        msg.com_velocity_in_world = [self.vx, self.vy, 0.0]
        msg.foot_contact = [k == 0.0, k == 0.0]
        msg.foot_position_in_world = [[self.x, self.y + 0.1, self.terrain], [self.x, self.y - 0.1, self.terrain]]
        msg.disturbance_body = ""
        msg.disturbance_force_in_world = self.force_at(utime * 1e-6)
        msg.terrain_height_offset = self.terrain
        return msg

    def robot_state(self, utime: int) -> lcmtypes.robot_state_t:
        msg = lcmtypes.robot_state_t()
        msg.utime = utime
        msg.num_joints, msg.joint_name = len(self.names), list(self.names)
        msg.q = [self.posture[n] for n in self.names]
        msg.qd = [0.0] * len(self.names)
        msg.tau_measured = [0.0] * len(self.names)
        msg.imu_quat_wxyz = [math.cos(self.heading / 2), 0.0, 0.0, math.sin(self.heading / 2)]
        msg.imu_accel = [0.0, 0.0, 9.81]
        return msg


def run_sim(args, robot, bus: Bus, stop: dict) -> None:
    body = KinematicRobot(robot)
    answered = {"utime": -1}
    bus.subscribe(channels.WALKING_COMMAND, body.commands.append)
    bus.subscribe(channels.SIM_DISTURBANCE, body.pushes.append)
    bus.subscribe(channels.JOINT_COMMAND, lambda m: answered.update(utime=m.state_utime))
    heartbeat = Heartbeat(bus, "sim")
    utime, dt_us, first = 0, round(args.dt * 1e6), True
    while not stop["now"]:
        state, truth = body.robot_state(utime), body.truth(utime)
        deadline = None if first else time.monotonic() + 0.5  # lockstep; wait for the first forever
        republish = 0.0
        while answered["utime"] != utime and not stop["now"]:
            now = time.monotonic()
            if deadline is not None and now > deadline:
                break
            if now >= republish:  # the first state again and again, for late subscribers (as the sim)
                bus.publish(channels.ROBOT_STATE, state)
                bus.publish(channels.SIM_TRUTH, truth)
                republish = now + 0.05 if first else math.inf
            if bus.wait_readable(0.01):
                bus.drain()
            heartbeat.maybe_send(utime, "ok" if not first else "waiting")
        if first:
            first, t0_wall = False, time.monotonic()
        heartbeat.maybe_send(utime)
        body.step(utime, args.dt)
        utime += dt_us
        ahead = utime * 1e-6 / MAX_REAL_TIME_FACTOR - (time.monotonic() - t0_wall)
        if ahead > 0.002:
            time.sleep(ahead)
    heartbeat.maybe_send(utime, "exiting", force=True)


def run_estimator(args, robot, bus: Bus, stop: dict) -> None:
    def on_truth(truth) -> None:
        start = time.perf_counter()
        est = lcmtypes.state_estimate_t()
        est.utime, est.valid, est.status = truth.utime, True, ""
        est.base_position_in_world = [truth.base_position_in_world[0] + args.offset_x,
                                      *truth.base_position_in_world[1:]]
        est.base_quat_wxyz = truth.base_quat_wxyz
        est.base_velocity_in_world = truth.base_velocity_in_world
        est.base_angular_velocity_in_base = [0.0, 0.0, 0.0]
        est.num_joints, est.joint_name, est.q, est.qd = truth.num_joints, truth.joint_name, truth.q, truth.qd
        est.foot_contact, est.contact_probability = truth.foot_contact, [1.0, 1.0]
        est.foot_position_in_world = truth.foot_position_in_world
        est.tick_time_ms = (time.perf_counter() - start) * 1e3
        bus.publish(channels.STATE_ESTIMATE, est)
        last["utime"] = truth.utime

    last = {"utime": 0}
    bus.subscribe(channels.SIM_TRUTH, on_truth)
    heartbeat = Heartbeat(bus, "estimator")
    while not stop["now"]:
        if bus.wait_readable(0.05):
            bus.drain()
        heartbeat.maybe_send(last["utime"])
    heartbeat.maybe_send(last["utime"], "exiting", force=True)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=("sim", "estimator"))
    parser.add_argument("--lcm-url", required=True)
    parser.add_argument("--model", default=None)
    parser.add_argument("--dt", type=float, default=0.001, help="s per lockstep tick (sim)")
    parser.add_argument("--offset-x", type=float, default=0.01, help="m, estimate minus truth in x (estimator)")
    args = parser.parse_args()
    robot = load_robot(args.model).config
    bus = Bus(args.lcm_url)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    (run_sim if args.role == "sim" else run_estimator)(args, robot, bus, stop)
    return 0


if __name__ == "__main__":
    sys.exit(main())
