"""Test-only stand-in for the controller: answers every ROBOT_STATE with a PD hold of the
nominal posture (JOINT_COMMAND echoing the state's utime). Not a controller: the robot is a
stiff statue and will eventually tip over. Used to test the sim and the launcher alone.

    python tests/helpers/pd_responder.py --lcm-url URL [--duration S] [--kp 300] [--kd 10]
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import lcmtypes  # noqa: E402
from quickster_hil import channels  # noqa: E402
from quickster_hil.bus import Bus, Heartbeat  # noqa: E402
from quickster_hil.robot import load_robot  # noqa: E402


def make_command(names, posture, kp: float, kd: float) -> lcmtypes.joint_command_t:
    cmd = lcmtypes.joint_command_t()
    cmd.mode = cmd.MODE_TORQUE
    cmd.num_joints, cmd.joint_name = len(names), list(names)
    cmd.tau_ff = [0.0] * len(names)
    cmd.q_des = [posture[n] for n in names]
    cmd.qd_des = [0.0] * len(names)
    cmd.kp = [kp if "wrist" not in n else kp / 10 for n in names]
    cmd.kd = [kd if "wrist" not in n else kd / 10 for n in names]
    return cmd


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lcm-url", required=True)
    parser.add_argument("--model", default=None)
    parser.add_argument("--duration", type=float, default=1e9, help="wall seconds before exiting")
    parser.add_argument("--kp", type=float, default=300.0)
    parser.add_argument("--kd", type=float, default=10.0)
    parser.add_argument("--name", default="controller", help="heartbeat process name")
    args = parser.parse_args()
    robot = load_robot(args.model).config
    bus = Bus(args.lcm_url)
    cmd = make_command(robot.joint_names, robot.nominal_posture, args.kp, args.kd)
    last = {"utime": 0}

    def on_state(msg) -> None:
        cmd.utime = cmd.state_utime = msg.utime
        last["utime"] = msg.utime
        bus.publish(channels.JOINT_COMMAND, cmd)

    bus.subscribe(channels.ROBOT_STATE, on_state)
    heartbeat = Heartbeat(bus, args.name)
    stop = {"now": False}
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    deadline = time.monotonic() + args.duration
    while not stop["now"] and time.monotonic() < deadline:
        if bus.wait_readable(0.05):
            bus.drain()
        heartbeat.maybe_send(last["utime"])
    heartbeat.maybe_send(last["utime"], status="exiting", force=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
