#!/usr/bin/env python3
"""Controller tick benchmark: state decoded → command encoded, QP included, with the split.

Drives the pure Quickster core with MuJoCo in-process (truth state, no LCM, so only the
controller is measured): stand, then walk at --vx. Each tick also does exactly the node's
message work, with the node's decoder and encoders (quickster_hil.wire, controller.messages):
decode + validate a STATE_ESTIMATE, build and encode JOINT_COMMAND and CONTROLLER_STATUS, timed
as "io". Prints p50/p99/max per stage in ms ("total_cpu": the tick's thread CPU time, which
leaves out the time the OS gave to other processes on a shared machine), then the QP's
iteration counts and statuses. Benchmark only: it asserts nothing.

    python tools/bench_controller.py [--seconds 10] [--vx 0.5]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import mujoco
import numpy as np

import lcmtypes
from controller import messages
from controller.core import Quickster, WalkingRequest
from controller.state import from_message
from controller.wbc.solver import QPStatus
from quickster_hil import validate, wire
from quickster_hil.model import load_model
from quickster_hil.robot import SIDES


def estimate_message(m, d, names, foot_geoms) -> bytes:
    """A STATE_ESTIMATE built from the simulator state (what the estimator would send)."""
    msg = lcmtypes.state_estimate_t()
    msg.utime, msg.valid, msg.status = int(round(d.time * 1e6)), True, "ok"
    msg.base_position_in_world, msg.base_quat_wxyz = d.qpos[:3].tolist(), d.qpos[3:7].tolist()
    msg.base_velocity_in_world, msg.base_angular_velocity_in_base = d.qvel[:3].tolist(), d.qvel[3:6].tolist()
    msg.num_joints, msg.joint_name = len(names), list(names)
    msg.q, msg.qd = d.qpos[7:].tolist(), d.qvel[6:].tolist()
    touching = {g for i in range(d.ncon) for g in (d.contact[i].geom1, d.contact[i].geom2)}
    msg.foot_contact = [foot_geoms[s] in touching for s in SIDES]
    msg.contact_probability = [float(c) for c in msg.foot_contact]
    msg.foot_position_in_world = [d.site(f"{s}_sole").xpos.tolist() for s in SIDES]
    msg.num_states, msg.state_name, msg.covariance_diagonal = 0, [], []
    msg.num_innovations, msg.innovation = 0, []
    return msg.encode()


def run(seconds: float, vx: float) -> tuple[dict[str, list[float]], list[int], Counter]:
    robot = load_model()
    core = Quickster(robot)
    m = mujoco.MjModel.from_xml_path(str(robot.files.scene_path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    foot_geoms = {s: m.geom(f"{s}_sole_geom").id for s in SIDES}
    check = validate.make_state_estimate(robot.joint_names)
    decoder = wire.StateEstimateDecoder(robot.joint_names)
    command_encoder, status_encoder = wire.JointCommandEncoder(robot.joint_names), messages.StatusEncoder()
    samples: dict[str, list[float]] = {}
    iterations: list[int] = []
    statuses: Counter = Counter()
    for k in range(int(seconds * 1000)):
        data = estimate_message(m, d, robot.joint_names, foot_geoms)
        t0, cpu0 = time.perf_counter(), time.thread_time()
        msg = decoder.decode(data)
        check(msg)
        state = from_message(msg, "estimate")
        t_in = time.perf_counter()
        out = core.step(state, WalkingRequest(walk=d.time > 1.0, v=np.array([vx, 0.0, 0.0])))
        t_core = time.perf_counter()
        messages.joint_command(command_encoder, out, msg.utime, msg.utime)
        status_encoder.encode(out.status, 0.0, {})
        t_out, cpu_out = time.perf_counter(), time.thread_time()
        if k > 500:  # skip warm-up
            for stage, ms in core.timing.last.items():
                samples.setdefault(stage, []).append(ms)
            samples.setdefault("io", []).append(((t_in - t0) + (t_out - t_core)) * 1e3)
            samples.setdefault("total", []).append((t_out - t0) * 1e3)
            samples.setdefault("total_cpu", []).append((cpu_out - cpu0) * 1e3)
            iterations.append(out.status.qp_iterations)
            statuses[QPStatus(out.status.qp_status).name] += 1
        d.ctrl[:] = out.tau if not out.damping else -out.kd * d.qvel[6:]
        for _ in range(2):
            mujoco.mj_step(m, d)
    if d.qpos[2] < 0.6:
        print(f"warning: the robot fell at t = {d.time:.2f} s; timings include the fall")
    return samples, iterations, statuses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--vx", type=float, default=0.5)
    args = parser.parse_args()
    samples, iterations, statuses = run(args.seconds, args.vx)
    print(f"controller tick, walking at {args.vx} m/s ({len(samples['total'])} ticks), ms:")
    print(f"  {'stage':14s} {'p50':>7s} {'p99':>7s} {'max':>7s}")
    for stage, values in samples.items():
        v = np.array(values)
        print(f"  {stage:14s} {np.percentile(v, 50):7.3f} {np.percentile(v, 99):7.3f} {v.max():7.3f}")
    it = np.array(iterations)
    print(f"QP iterations p50 {np.percentile(it, 50):.0f}, p99 {np.percentile(it, 99):.0f}, max {it.max()}; "
          f"status {dict(statuses)}")


if __name__ == "__main__":
    main()
