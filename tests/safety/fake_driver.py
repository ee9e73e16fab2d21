"""Test-only robot driver: publishes ROBOT_STATE of a robot at rest (nominal posture, IMU level,
half the weight on each foot, a little sensor noise) at a fixed wall-clock rate, optionally
broken in one way, so that bus-check and the controller's arming can be tested against it.
It does not read commands.

    python tests/safety/fake_driver.py --lcm-url URL [--rate-hz 1000] [--fault wrong_names|zero_quat|nan_imu]
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import lcmtypes  # noqa: E402
from quickster_hil import channels  # noqa: E402
from quickster_hil.bus import Bus  # noqa: E402
from quickster_hil.robot import load_robot  # noqa: E402

FAULTS = ("none", "wrong_names", "zero_quat", "nan_imu")
MASS = 86.0  # kg, about the Nadia-like robot


def at_rest(names, posture, rng, fault: str) -> lcmtypes.robot_state_t:
    msg = lcmtypes.robot_state_t()
    n = len(names)
    msg.num_joints = n
    msg.joint_name = [f"joint_{i}" for i in range(n)] if fault == "wrong_names" else list(names)
    msg.q = (np.array([posture[j] for j in names]) + rng.normal(0, 5e-5, n)).tolist()
    msg.qd = rng.normal(0, 0.02, n).tolist()
    msg.tau_measured = rng.normal(0, 0.5, n).tolist()
    msg.imu_quat_wxyz = [0.0, 0.0, 0.0, 0.0] if fault == "zero_quat" else [1.0, 0.0, 0.0, 0.0]
    msg.imu_gyro = rng.normal(0, 0.003, 3).tolist()
    msg.imu_accel = ([math.nan, 0.0, 9.81] if fault == "nan_imu" else
                     (np.array([0.0, 0.0, 9.81]) + rng.normal(0, 0.02, 3)).tolist())
    half = [0.0, 0.0, MASS * 9.81 / 2, 0.0, 0.0, 0.0]
    msg.wrench_left_in_sole, msg.wrench_right_in_sole = half, list(half)
    return msg


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lcm-url", required=True)
    parser.add_argument("--rate-hz", type=float, default=1000.0)
    parser.add_argument("--fault", choices=FAULTS, default="none")
    parser.add_argument("--duration", type=float, default=1e9, help="wall seconds before exiting")
    args = parser.parse_args()
    robot = load_robot().config
    bus, rng = Bus(args.lcm_url), np.random.default_rng(0)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    period, t0 = 1.0 / args.rate_hz, time.monotonic()
    k = 0
    while not stop["now"] and time.monotonic() - t0 < args.duration:
        msg = at_rest(robot.joint_names, robot.nominal_posture, rng, args.fault)
        msg.utime = int(time.monotonic() * 1e6)  # a robot's monotonic clock
        bus.publish(channels.ROBOT_STATE, msg)
        k += 1
        time.sleep(max(0.0, t0 + k * period - time.monotonic()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
