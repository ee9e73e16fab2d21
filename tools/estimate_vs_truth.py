#!/usr/bin/env python3
"""Which part of the state estimate costs the controller a walk? (in-process closed loop)

Runs MuJoCo (sim_server's backend, sensor noise on) → the estimator core → the controller core
in one process, no LCM, lockstep, one control tick per loop. The controller reads the estimate,
with the fields named by --truth replaced by the sim's truth before each tick. For each seed it
walks at --vx and prints whether and when the robot fell, the mean forward speed over the second
half, and how far the real stance sole moved while the controller held it (p95, per axis): the
same question as "truth vs estimate" in the integration tests, one input at a time.

    python tools/estimate_vs_truth.py --vx 1.4 --seconds 20 --seeds 1,2,3 --truth none,position \
        [--follow never]

--follow sets walking.follow_stance_foot (default "estimate": on, as the controller reads an
estimate here; "never" latches the references at touchdown).

--truth groups (comma-separated; each group is one row per seed; join fields with "+"):
none, position (base position), orientation, angular_velocity, velocity (base linear velocity),
joints (q and q̇), contact, all. Single runs at the edge of stability mean little: the gait is
chaotic there, so use several seeds. BLAS runs single-threaded so that a seed reproduces.
Benchmark-style diagnostic: it asserts nothing.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # multithreaded BLAS rounds differently run to run

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controller.core import Quickster, QuicksterConfig, WalkingRequest  # noqa: E402
from controller.state import from_message  # noqa: E402
from controller.walking import FOLLOW_MODES, WalkingConfig  # noqa: E402
from estimator.config import load_config  # noqa: E402
from estimator.core import Estimator  # noqa: E402
from quickster_hil.backend import JointCommandArrays  # noqa: E402
from quickster_hil.model import load_model  # noqa: E402
from quickster_hil.robot import SIDES, load_robot  # noqa: E402
from sim_server.config import SimConfig  # noqa: E402
from sim_server.mujoco_backend import MujocoBackend  # noqa: E402

FIELDS = {  # state_estimate_t fields that sim_truth_t carries under the same name
    "position": ("base_position_in_world",),
    "orientation": ("base_quat_wxyz",),
    "angular_velocity": ("base_angular_velocity_in_base",),
    "velocity": ("base_velocity_in_world",),
    "joints": ("q", "qd"),
    "contact": ("foot_contact",),
}
FIELDS["all"] = tuple(f for fields in FIELDS.values() for f in fields)
FALL_HEIGHT_M = 0.5  # base height below which the run counts as a fall
WALK_START_S = 1.0


def fields_of(group: str) -> tuple[str, ...]:
    if group == "none":
        return ()
    names = group.split("+")
    unknown = [n for n in names if n not in FIELDS]
    if unknown:
        raise SystemExit(f"unknown --truth field(s) {unknown}; choose from none, {', '.join(FIELDS)}")
    return tuple(f for n in names for f in FIELDS[n])


def walk(vx: float, seconds: float, seed: int, from_truth: tuple[str, ...], follow: str) -> dict:
    """One closed-loop walk; returns fall time (None), mean vx over the second half, stance slip."""
    robot = load_model()
    backend = MujocoBackend(load_robot(None), dataclasses.replace(SimConfig(), seed=seed))
    config = QuicksterConfig(walking=WalkingConfig(follow_stance_foot=follow))
    estimator, core = Estimator(load_config(), robot), Quickster(robot, config)
    zero = np.zeros(robot.num_joints)
    request = WalkingRequest(walk=False, v=np.array([vx, 0.0, 0.0]))
    t, vx_truth, slip, latched = [], [], [], {}
    fall_s = None
    for _ in range(int(round(seconds / backend.control_period))):
        sensors, truth = backend.read_sensors(), backend.read_truth()
        estimate = estimator.update(sensors)
        for name in from_truth:
            setattr(estimate, name, getattr(truth, name))
        command = JointCommandArrays(True, zero, zero, zero, zero, zero)
        if estimate.valid:
            request.walk = backend.time > WALK_START_S
            out = core.step(from_message(estimate, "estimate"), request)
            command = JointCommandArrays(out.damping, out.tau, zero, zero, zero, zero)
        slip += stance_slip(backend, core, latched)
        backend.write_command(command)
        backend.advance()
        t.append(backend.time)
        vx_truth.append(truth.base_velocity_in_world[0])
        if truth.base_position_in_world[2] < FALL_HEIGHT_M:
            fall_s = backend.time
            break
    t, vx_truth = np.array(t), np.array(vx_truth)
    second_half = t > seconds / 2
    slip_mm = np.percentile(np.abs(slip), 95, axis=0) * 1e3 if slip else np.full(3, np.nan)
    return {"fall_s": fall_s, "vx": float(vx_truth[second_half].mean()) if second_half.any() else None,
            "slip_p95_mm": slip_mm}


def stance_slip(backend, core: Quickster, latched: dict) -> list[np.ndarray]:
    """How far each held (stance) sole has really moved since the controller latched it [m]."""
    moved = []
    for side in SIDES:
        hold = core.walker.hold.get(side)
        if hold is None:
            latched.pop(side, None)
            continue
        p_sole = backend.data.site(f"{side}_sole").xpos.copy()
        if side not in latched or latched[side][0] is not hold:
            latched[side] = (hold, p_sole)
        moved.append(p_sole - latched[side][1])
    return moved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vx", type=float, default=1.4)
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--seeds", default="1,2,3")
    parser.add_argument("--truth", default="none,position", help="comma-separated field groups")
    parser.add_argument("--follow", default="estimate", choices=FOLLOW_MODES,
                        help="walking.follow_stance_foot")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"walking {args.vx} m/s for {args.seconds} s on the estimate (follow_stance_foot {args.follow}); columns: fields from truth, seed, "
          f"fell at [s], mean vx over the second half [m/s], p95 real stance-sole motion x/y/z [mm]")
    for group in args.truth.split(","):
        fields = fields_of(group)
        for seed in seeds:
            r = walk(args.vx, args.seconds, seed, fields, args.follow)
            fell = "-" if r["fall_s"] is None else f"{r['fall_s']:.2f}"
            vx = "-" if r["vx"] is None else f"{r['vx']:.3f}"
            print(f"{group:>24} {seed:>4} {fell:>7} {vx:>7}   " + "/".join(f"{v:.0f}" for v in r["slip_p95_mm"]),
                  flush=True)


if __name__ == "__main__":
    main()
