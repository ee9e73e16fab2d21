#!/usr/bin/env python3
"""Walking benchmarks through the real stack (`quickster-hil run`, separate processes, lockstep).

    python tools/bench_walking.py top-speed [--speeds 1.0,1.2,1.4,1.6] [--duration 20]
    python tools/bench_walking.py height-accel [--vx 0.7]
    python tools/bench_walking.py energy [--vx 0.7]          # rolling contact on vs off
    python tools/bench_walking.py straight-legs [--speeds 0.3,0.5,0.7]

top-speed: walks at each speed for the duration (ramping at the controller's slew limit), and
reports the mean speed over the second half and whether it fell. height-accel: the peak CoM
height acceleration over the steady window (the paper: < 0.1 g at 0.7 m/s). energy: the paper's
rolling-contact comparison — RMS joint mechanical power (all joints; hip, knee, ankle pitch) and
the positive / negative work of the CoM's forward kinetic energy per step, over the steady
window, with rolling contact on and off. straight-legs: the paper's straight-leg
comparison (Fig. rms_power_comparison) against walks of the same controller at a constant pelvis
height (walking.height_control = "pelvis_height" instead of the stance leg length; at the
standing height and 3 cm lower) — the sum over joints of each joint's RMS mechanical power (all
joints; hip pitch, knee, ankle pitch), with the mean pelvis height, the stance knee angle and
the peak CoM height acceleration. Prints tables; asserts nothing.
"""

from __future__ import annotations

import argparse
import concurrent.futures as futures
import tempfile
from pathlib import Path

import lcm
import numpy as np

import lcmtypes
import trials


def run_walk(out: Path, vx: float, duration: float, *extra: str) -> dict:
    """One walk on the real stack, on the estimator (tools/trials.py); returns its summary.json."""
    return trials.walk(out, vx, duration, "estimate", *extra)


def top_speed(args) -> None:
    speeds = [float(v) for v in args.speeds.split(",")]
    with tempfile.TemporaryDirectory() as tmp, futures.ThreadPoolExecutor(args.jobs) as pool:
        jobs = {v: pool.submit(run_walk, Path(tmp) / f"v{v}", v, args.duration) for v in speeds}
        print(f"{'commanded m/s':>14} {'achieved m/s':>13} {'fell at s':>10} {'steps':>6}")
        for v, job in jobs.items():
            s = job.result()
            achieved = s["achieved"]["vx"]  # None if it fell before the steady window
            achieved_text = "-" if achieved is None else f"{achieved:.3f}"
            fell_text = f"{s['fall_time_s']:.1f}" if s["fell"] else "-"
            print(f"{v:14.2f} {achieved_text:>13} {fell_text:>10} {s['steps'] or 0:>6}")


def height_accel(args) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        s = run_walk(Path(tmp) / "w", args.vx, args.duration)
    print(f"walking {args.vx} m/s: achieved {s['achieved']['vx']:.3f} m/s, fell {s['fell']}, "
          f"max CoM height acceleration {s['max_com_height_accel_g']:.3f} g over {s['steady_window_s']} s")


def log_series(log: Path, window: tuple[float, float]):
    """(t, joint power per joint [W], CoM forward velocity [m/s], touchdown count) in the window."""
    power, t_p, vcom, t_v = [], [], [], []
    steps = set()
    for event in lcm.EventLog(str(log), "r"):
        if event.channel == "ROBOT_STATE":
            m = lcmtypes.robot_state_t.decode(event.data)
            if window[0] <= m.utime * 1e-6 <= window[1]:
                t_p.append(m.utime * 1e-6)
                power.append(np.array(m.tau_measured) * np.array(m.qd))
        elif event.channel == "SIM_TRUTH":
            m = lcmtypes.sim_truth_t.decode(event.data)
            if window[0] <= m.utime * 1e-6 <= window[1]:
                t_v.append(m.utime * 1e-6)
                vcom.append(m.com_velocity_in_world[0])
        elif event.channel == "CONTROLLER_STATUS":
            m = lcmtypes.controller_status_t.decode(event.data)
            if window[0] <= m.utime * 1e-6 <= window[1]:
                steps.add(m.step_count)
    return np.array(t_p), np.array(power), np.array(t_v), np.array(vcom), max(len(steps) - 1, 1)


def energy_metrics(out: Path, summary: dict, mass: float, names: list[str]) -> dict:
    window = tuple(summary["steady_window_s"])
    t_p, power, t_v, vcom, steps = log_series(out / "log.lcm", window)
    _, idx = np.unique(t_v, return_index=True)
    t_v, vcom = t_v[idx], vcom[idx]
    dE = mass * vcom[1:] * np.diff(vcom)  # d(½ m v²) per sample [J]
    pitch = [i for i, n in enumerate(names) if n.endswith(("hip_pitch", "knee", "ankle_pitch"))]
    return {
        "achieved_vx": summary["achieved"]["vx"],
        "rms_power_all_W": float(np.sqrt(np.mean(power.sum(axis=1) ** 2))),
        "rms_power_leg_pitch_W": float(np.sqrt(np.mean(power[:, pitch].sum(axis=1) ** 2))),
        "com_positive_work_per_step_J": float(dE[dE > 0].sum() / steps),
        "com_negative_work_per_step_J": float(-dE[dE < 0].sum() / steps),
    }


def energy(args) -> None:
    from quickster_hil.model import load_model

    robot = load_model()
    names = list(robot.joint_names)
    cases = {"rolling on": (), "rolling off": ("--controller-set", "walking.rolling_contact.enabled=false")}
    with tempfile.TemporaryDirectory() as tmp, futures.ThreadPoolExecutor(args.jobs) as pool:
        jobs = {k: pool.submit(run_walk, Path(tmp) / k.replace(" ", "_"), args.vx, args.duration, *extra)
                for k, extra in cases.items()}
        rows = {k: energy_metrics(Path(tmp) / k.replace(" ", "_"), j.result(), robot.total_mass, names)
                for k, j in jobs.items()}
    keys = list(next(iter(rows.values())))
    print(f"walking {args.vx} m/s, steady window:")
    print(f"  {'':32s}" + "".join(f"{k:>14s}" for k in rows))
    for key in keys:
        print(f"  {key:32s}" + "".join(f"{rows[k][key]:14.3f}" for k in rows))


HEIGHT_VARIANTS = {  # name: controller overrides
    "leg length": (),
    "leg length, damping 0.2": ("wbc.weights.angular_momentum=0.2",),  # the default until 2026-12-24
    "leg length, task weight 300": ("wbc.weights.leg_length=300",),
    "constant height, standing": ('walking.height_control="pelvis_height"',),
    "constant height, 3 cm lower": ('walking.height_control="pelvis_height"',
                               "walking.baseline_pelvis_height=0.93"),
}
JOINT_GROUPS = {"all": ("",), "hip pitch": ("hip_pitch",), "knee": ("knee",), "ankle pitch": ("ankle_pitch",)}


def gait_metrics(out: Path, summary: dict, names: list[str]) -> dict:
    """Σ_j RMS(τ_j q̇_j) per joint group [W], mean pelvis height [m], mean of the straighter
    knee (the stance leg's, in single support) [rad] over the steady window."""
    window = tuple(summary["steady_window_s"])
    power, z, knee = [], [], []
    knees = [i for i, n in enumerate(names) if n.endswith("knee")]
    for event in lcm.EventLog(str(out / "log.lcm"), "r"):
        if event.channel not in ("ROBOT_STATE", "SIM_TRUTH"):
            continue
        m = (lcmtypes.robot_state_t if event.channel == "ROBOT_STATE" else lcmtypes.sim_truth_t).decode(event.data)
        if not window[0] <= m.utime * 1e-6 <= window[1]:
            continue
        if event.channel == "ROBOT_STATE":
            power.append(np.array(m.tau_measured) * np.array(m.qd))
            knee.append(min(m.q[i] for i in knees))
        else:
            z.append(m.base_position_in_world[2])
    rms = np.sqrt(np.mean(np.array(power) ** 2, axis=0))
    row = {f"RMS power, {g} [W]": float(sum(rms[i] for i, n in enumerate(names) if n.endswith(ends)))
           for g, ends in JOINT_GROUPS.items()}
    return {"achieved vx [m/s]": summary["achieved"]["vx"], **row, "pelvis height [m]": float(np.mean(z)),
            "straighter knee [rad]": float(np.mean(knee)),
            "peak CoM z accel [g]": summary["max_com_height_accel_g"]}


def _cell(value) -> str:
    """A table cell: numbers to 3 decimals, words as they are ("no fall"; "-": not measured, fell)."""
    return f"{value:.3f}" if isinstance(value, (int, float)) else str(value)


def straight_legs(args) -> None:
    from quickster_hil.model import load_model

    names = list(load_model().joint_names)
    speeds = [float(v) for v in args.speeds.split(",")]
    cases = {(v, k): extra for v in speeds for k, extra in HEIGHT_VARIANTS.items()}
    with tempfile.TemporaryDirectory() as tmp, futures.ThreadPoolExecutor(args.jobs) as pool:
        folder = {c: Path(tmp) / f"v{c[0]}_{i}" for i, c in enumerate(cases)}
        jobs = {c: pool.submit(run_walk, folder[c], c[0], args.duration,
                               *trials.overrides(extra)) for c, extra in cases.items()}
        for v in speeds:
            print(f"walking {v} m/s, steady window:")
            print(f"  {'':28s}" + "".join(f"{k:>30s}" for k in HEIGHT_VARIANTS))
            rows = {}
            for k in HEIGHT_VARIANTS:
                s = jobs[(v, k)].result()
                rows[k] = {"fell at [s]": s["fall_time_s"] if s["fell"] else "no fall"}
                if not s["fell"]:
                    rows[k].update(gait_metrics(folder[(v, k)], s, names))
            keys = max(rows.values(), key=len)
            for key in keys:
                print(f"  {key:28s}" + "".join(f"{_cell(rows[k].get(key, '-')):>30s}" for k in rows))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    p = sub.add_parser("top-speed")
    p.add_argument("--speeds", default="1.0,1.2,1.4,1.6")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--jobs", type=int, default=2)
    p.set_defaults(fn=top_speed)
    p = sub.add_parser("straight-legs")
    p.add_argument("--speeds", default="0.3,0.5,0.7")
    p.add_argument("--duration", type=float, default=20.0)
    p.add_argument("--jobs", type=int, default=2)
    p.set_defaults(fn=straight_legs)
    for name, fn in (("height-accel", height_accel), ("energy", energy)):
        p = sub.add_parser(name)
        p.add_argument("--vx", type=float, default=0.7)
        p.add_argument("--duration", type=float, default=20.0)
        p.add_argument("--jobs", type=int, default=2)
        p.set_defaults(fn=fn)
    args = parser.parse_args()
    args.fn(args)


if __name__ == "__main__":
    main()
