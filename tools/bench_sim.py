"""Sim benchmarks (prints numbers, asserts nothing).

1. physics only: raw mj_step of the scene per second (robot standing under a PD hold), and
   the backend's control ticks per second without LCM (read_sensors + read_truth + advance);
2. lockstep loop: ticks per second of the real `quickster-hil sim` process against the PD
   responder (tests/helpers/pd_responder.py) over real LCM on a private port.

    python tools/bench_sim.py [--seconds 5]
"""

from __future__ import annotations

import argparse
import select
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import lcm
import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quickster_hil.backend import JointCommandArrays  # noqa: E402
from quickster_hil.bus import url_with_port  # noqa: E402
from quickster_hil.robot import load_robot  # noqa: E402
from sim_server.config import SimConfig  # noqa: E402
from sim_server.mujoco_backend import MujocoBackend  # noqa: E402

RESPONDER = ROOT / "tests" / "helpers" / "pd_responder.py"


def pd_hold(backend: MujocoBackend) -> JointCommandArrays:
    robot = load_robot().config
    n = len(backend.joint_names)
    q_des = np.array([robot.nominal_posture[j] for j in backend.joint_names])
    return JointCommandArrays(False, np.zeros(n), q_des, np.zeros(n), np.full(n, 300.0), np.full(n, 10.0))


def bench_physics(seconds: float) -> tuple[float, float]:
    """(mj_step per second, backend control ticks per second) over `seconds` of wall time."""
    backend = MujocoBackend(load_robot(), SimConfig())
    backend.write_command(pd_hold(backend))
    m, d = backend.model, backend.data
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds / 2:
        for _ in range(100):
            mujoco.mj_step(m, d)
        steps += 100
    steps_per_s = steps / (time.perf_counter() - start)
    backend.reset()
    backend.write_command(pd_hold(backend))
    ticks, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds / 2:
        backend.read_sensors(), backend.read_truth()
        backend.advance()
        ticks += 1
    return steps_per_s, ticks / (time.perf_counter() - start)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("", 0))
        return sock.getsockname()[1]


def bench_lockstep(sim_seconds: float) -> tuple[float, str]:
    """(ticks per wall second between the first stepped state and the last, sim summary)."""
    url = url_with_port(free_port())
    lc = lcm.LCM(url)
    arrivals: list[tuple[float, int]] = []
    lc.subscribe("ROBOT_STATE", lambda _c, data: arrivals.append(
        (time.perf_counter(), struct.unpack(">q", data[8:16])[0])))
    responder = subprocess.Popen([sys.executable, str(RESPONDER), "--lcm-url", url],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sim = subprocess.Popen([sys.executable, "-m", "quickster_hil", "sim", "--quiet", "--lcm-url", url,
                            "--duration", str(sim_seconds)], stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        while sim.poll() is None:
            if select.select([lc.fileno()], [], [], 0.05)[0]:
                lc.handle_timeout(10)
        summary = sim.stderr.read().strip().splitlines()[-1]
    finally:
        for proc in (sim, responder):
            proc.terminate()
            proc.wait(5)
    stepped = [a for a in arrivals if a[1] > 0]
    if len(stepped) < 2:
        raise SystemExit(f"bench_sim: the sim never stepped against {RESPONDER} ({summary})")
    (t0, u0), (t1, u1) = stepped[0], stepped[-1]
    return (u1 - u0) / 1000 / (t1 - t0), summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="wall/sim seconds per benchmark")
    args = parser.parse_args()
    steps_per_s, ticks_per_s = bench_physics(args.seconds)
    print(f"physics only: {steps_per_s:,.0f} mj_step/s ({steps_per_s / 2000:.1f}x real time at 2 kHz)")
    print(f"backend, no LCM: {ticks_per_s:,.0f} control ticks/s (2 substeps + sensors + truth)")
    rate, summary = bench_lockstep(args.seconds)
    print(f"lockstep over LCM vs PD responder: {rate:,.0f} ticks/s ({rate / 1000:.2f}x real time)")
    print(f"  sim: {summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
