#!/usr/bin/env python3
"""Controller tick benchmark: state decoded → command encoded, QP included, with the split.

Drives the pure Quickster core with MuJoCo in-process (truth state, no LCM, so only the
controller is measured): stand, then walk at --vx. Each tick also does exactly the node's
message work, as the node's bus does it (quickster_hil.integrity, codec, validate; controller.messages):
decode + validate a STATE_ESTIMATE, build and encode JOINT_COMMAND and CONTROLLER_STATUS, timed
as "io". Prints p50/p99/max per stage in ms ("total_cpu": the tick's thread CPU time, which
leaves out the time the OS gave to other processes on a shared machine), then the QP's
iteration counts and statuses. Benchmark only: it asserts nothing.

Two passes over the same ticks:
- closed loop: the tick above, with two MuJoCo steps in the same thread between ticks (a
  controller sharing its core, and its CPU caches, with the sim).
- replay: a fresh core fed the closed loop's STATE_ESTIMATE bytes, with nothing between ticks
  (a controller process with a core of its own, as on a robot). The core is deterministic, so
  it computes the same torques: the bench prints the difference, 0 in most runs. In some runs
  the first tick already differs by ~1e-13 N m (numpy's products can round differently with
  memory alignment) and the warm-started QP carries that on, up to ~0.2 N m at a contact switch.
On 2026-12-21 the replay's p50 was 0.86–0.95 ms against the closed loop's 0.89–1.04 ms in
back-to-back runs: on this host the run-to-run noise (±30 %) is larger than the difference.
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
from quickster_hil import integrity, validate
from quickster_hil.codec import codec_for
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
    return ESTIMATOR.encode("STATE_ESTIMATE", msg)


ESTIMATOR = integrity.Sealer()  # the bench's stand-in for the estimator process


def codec(robot):
    """What the node's bus does on the way in (CRC check, decode, validate with the joint limits,
    the jump check) and the node's message builders on the way out (encoded and sealed)."""
    limits = validate.JointLimits.of(robot)
    return (codec_for(lcmtypes.state_estimate_t), validate.make_state_estimate(robot.joint_names, limits), limits,
            messages.CommandBuilder(robot.joint_names), integrity.Sealer())


def tick(core: Quickster, node_codec, data: bytes, walk: bool, vx: float):
    """One node tick, timed: decode + validate → core.step → encode both messages.
    Returns (output, {stage: ms})."""
    decoder, check, limits, commands, sealer = node_codec
    t0, cpu0 = time.perf_counter(), time.thread_time()
    if integrity.check(data, decoder.fingerprint):
        raise ValueError("a state that fails its CRC")
    msg = decoder.decode(data)
    check(msg)
    if tick.previous is not None:
        limits.jump(tick.previous, msg)
    tick.previous = msg
    state = from_message(msg, "estimate")
    t_in = time.perf_counter()
    out = core.step(state, WalkingRequest(walk=walk, v=np.array([vx, 0.0, 0.0])))
    t_core = time.perf_counter()
    sealer.encode("JOINT_COMMAND", messages.joint_command(commands, out, msg.utime, msg.utime))
    sealer.encode("CONTROLLER_STATUS", messages.status_message(out.status, 0.0, {}))
    t_out, cpu_out = time.perf_counter(), time.thread_time()
    stages = dict(core.timing.last)
    stages["io"] = ((t_in - t0) + (t_out - t_core)) * 1e3
    stages["total"] = (t_out - t0) * 1e3
    stages["total_cpu"] = (cpu_out - cpu0) * 1e3
    return out, stages


tick.previous = None


class Samples:
    """Per-stage tick times [ms], QP iterations and statuses, after the warm-up."""

    WARM_UP = 500  # ticks

    def __init__(self):
        self.stages: dict[str, list[float]] = {}
        self.iterations: list[int] = []
        self.statuses: Counter = Counter()

    def add(self, k: int, out, stages: dict[str, float]) -> None:
        if k <= self.WARM_UP:
            return
        for stage, ms in stages.items():
            self.stages.setdefault(stage, []).append(ms)
        self.iterations.append(out.status.qp_iterations)
        self.statuses[QPStatus(out.status.qp_status).name] += 1


def closed_loop(seconds: float, vx: float):
    """Walk with MuJoCo stepped between ticks; returns (samples, [(message, walk)], torques)."""
    robot = load_model()
    core, node_codec = Quickster(robot), codec(robot)
    m = mujoco.MjModel.from_xml_path(str(robot.files.scene_path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    foot_geoms = {s: m.geom(f"{s}_sole_geom").id for s in SIDES}
    samples, inputs, taus = Samples(), [], []
    for k in range(int(seconds * 1000)):
        data, walk = estimate_message(m, d, robot.joint_names, foot_geoms), d.time > 1.0
        out, stages = tick(core, node_codec, data, walk, vx)
        samples.add(k, out, stages)
        inputs.append((data, walk))
        taus.append(out.tau)
        d.ctrl[:] = out.tau if not out.damping else -out.kd * d.qvel[6:]
        for _ in range(2):
            mujoco.mj_step(m, d)
    if d.qpos[2] < 0.6:
        print(f"warning: the robot fell at t = {d.time:.2f} s; timings include the fall")
    return samples, inputs, np.array(taus)


def replay(inputs, vx: float):
    """A fresh core fed the recorded messages back to back; returns (samples, torques)."""
    robot = load_model()
    core, node_codec = Quickster(robot), codec(robot)
    samples, taus = Samples(), []
    for k, (data, walk) in enumerate(inputs):
        out, stages = tick(core, node_codec, data, walk, vx)
        samples.add(k, out, stages)
        taus.append(out.tau)
    return samples, np.array(taus)


def report(title: str, samples: Samples) -> None:
    print(f"{title} ({len(samples.stages['total'])} ticks), ms:")
    print(f"  {'stage':14s} {'p50':>7s} {'p99':>7s} {'max':>7s}")
    for stage, values in samples.stages.items():
        v = np.array(values)
        print(f"  {stage:14s} {np.percentile(v, 50):7.3f} {np.percentile(v, 99):7.3f} {v.max():7.3f}")
    it = np.array(samples.iterations)
    print(f"QP iterations p50 {np.percentile(it, 50):.0f}, p99 {np.percentile(it, 99):.0f}, max {it.max()}; "
          f"status {dict(samples.statuses)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--vx", type=float, default=0.5)
    args = parser.parse_args()
    loop, inputs, taus = closed_loop(args.seconds, args.vx)
    report(f"controller tick, walking at {args.vx} m/s, closed loop (MuJoCo between ticks)", loop)
    again, taus_again = replay(inputs, args.vx)
    report("replay of the same ticks (nothing between ticks)", again)
    diff = np.abs(taus_again - taus).max(axis=1)
    print(f"replay vs closed loop, per-tick max |Δτ| [N m]: p50 {np.percentile(diff, 50):.3g}, "
          f"max {diff.max():.3g} (0 or rounding: the same computation)")


if __name__ == "__main__":
    main()
