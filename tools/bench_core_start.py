#!/usr/bin/env python3
"""How long a fresh controller core takes to start: `Quickster(robot, config)`, and its first tick.

The node replaces its core after an exception (issue 25): if construction is slow it has to
build a spare one ahead of time. This times, in one process: loading the robot model (once per
process, not per core), constructing a core (the first one, then --repeat more), and a core's
first `step()` — the catch, on a robot found walking — against its later ticks. The states come
from an in-process walk (sim_server's MuJoCo backend, truth) at --vx. Benchmark only: it prints
wall times (perf_counter), and the constructor's thread CPU time (what it takes on a core of
its own), and asserts nothing; wall times on a shared machine are noisy.

    python tools/bench_core_start.py [--repeat 20] [--vx 0.5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller.core import Quickster, QuicksterConfig, WalkingRequest
from controller.state import from_message
from quickster_hil.backend import JointCommandArrays
from quickster_hil.model import load_model
from quickster_hil.robot import load_robot
from sim_server.config import SimConfig
from sim_server.mujoco_backend import MujocoBackend


def ms(seconds: float) -> str:
    return f"{seconds * 1e3:8.2f} ms"


def walking_states(robot, vx: float, seconds: float = 6.0, keep: int = 200):
    """The last `keep` SIM_TRUTH messages of an in-process walk from standing."""
    backend, core = MujocoBackend(load_robot(None), SimConfig()), Quickster(robot)
    zero, states = np.zeros(robot.num_joints), []
    request = WalkingRequest(walk=True, v=np.array([vx, 0.0, 0.0]))
    for _ in range(int(seconds / backend.control_period)):
        truth = backend.read_truth()
        out = core.step(from_message(truth, "truth"), request)
        backend.write_command(JointCommandArrays(out.damping, out.tau, zero, zero, zero, zero))
        backend.advance()
        states = (states + [truth])[-keep:]
    return states


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20)
    parser.add_argument("--vx", type=float, default=0.5)
    args = parser.parse_args()
    t0 = time.perf_counter()
    robot = load_model()
    print(f"load_model()                 {ms(time.perf_counter() - t0)}  (once per process)")
    config = QuicksterConfig()
    t0 = time.perf_counter()
    Quickster(robot, config)
    print(f"Quickster(robot, config)     {ms(time.perf_counter() - t0)}  (the first in this process)")
    wall, cpu = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.thread_time()
        Quickster(robot, config)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    print(f"Quickster(robot, config)     p50 {ms(np.percentile(wall, 50))}, max {ms(max(wall))}  ({args.repeat} more; "
          f"thread CPU p50 {ms(np.percentile(cpu, 50)).strip()}, what it costs on an idle core)")
    states = walking_states(robot, args.vx)
    request = WalkingRequest(walk=True, v=np.array([args.vx, 0.0, 0.0]))
    first, later = [], []
    for k in range(0, len(states) - 20, 20):
        core = Quickster(robot, config)
        for j, msg in enumerate(states[k:k + 20]):
            t0 = time.perf_counter()
            out = core.step(from_message(msg, "truth"), request)
            (first if j == 0 else later).append(time.perf_counter() - t0)
        assert not out.damping
    print(f"first step() (the catch)     p50 {ms(np.percentile(first, 50))}, max {ms(max(first))}  "
          f"({len(first)} fresh cores on a robot walking at {args.vx} m/s)")
    print(f"later step()                 p50 {ms(np.percentile(later, 50))}, max {ms(max(later))}")


if __name__ == "__main__":
    main()
