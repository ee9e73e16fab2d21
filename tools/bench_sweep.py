#!/usr/bin/env python3
"""Sweep throughput: points per hour of a reduced push_map at 1 and 2 workers, with and without
recording, the wall time per simulated second of a point and where it goes (real stack, Ray).

    python tools/bench_sweep.py [--workers 1,2] [--record none,full] [--directions 0,90,180,270]
                                [--profile-only] [--keep DIR]

The reduced push_map is the shipped spec's point (0.5 m/s on the estimator, one 0.1 s push at
8.0 s, 11.6 s of sim time) with the bisection replaced by a fixed 40 N s from each direction, so
every worker has a point to run the whole time. For each (workers, record) it runs a fresh sweep
and prints points per hour, the wall time per simulated second of a point, and its split: the
run's start-up (processes up), simulation, shutdown (stop, and the recorder's flush), the log
metrics, and the rest (interpreter start-up of `run`, Ray). The profile runs one unrecorded point
alone and samples the CPU time of each of its processes from /proc: in lockstep the pipeline is
serial (sim -> estimator -> controller -> sim), so CPU-s per simulated second per process, against
the wall time, shows who computes and how much of each tick is spent waiting on the bus.
A benchmark: it prints numbers and asserts nothing. The machine is shared: note its load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quickster_hil.sweep.backends import RayBackend  # noqa: E402
from quickster_hil.sweep.engine import Sweep  # noqa: E402
from quickster_hil.sweep.spec import load_spec  # noqa: E402

SPEC = """scenario = "walk"
[args]
vx = 0.5
duration = 11.6
state_source = "estimate"
push_time_s = 8.0
push_impulse_ns = 40
push_duration_s = 0.1
[grid]
push_direction_deg = [{directions}]
"""
TICKS = os.sysconf("SC_CLK_TCK")


def sweep_once(folder: Path, directions: str, workers: int, record: str) -> dict:
    spec_path = folder / "bench_push_map.toml"
    spec_path.write_text(SPEC.format(directions=directions))
    out = folder / f"w{workers}_{record}"
    start = time.monotonic()
    result = Sweep(load_spec(spec_path), out, RayBackend(workers), record, retries=0).run()
    wall = time.monotonic() - start
    points = [r for r in result.records if r["status"] == "ok"]
    split = {k: 0.0 for k in ("startup", "sim", "shutdown", "metrics", "rest", "point")}
    for r in points:
        s = json.loads((out / "points" / r["folder"] / "summary.json").read_text())
        split["startup"] += s["startup_wall_time_s"]
        split["sim"] += s["wall_time_s"]
        split["shutdown"] += s["total_wall_time_s"] - s["startup_wall_time_s"] - s["wall_time_s"]
        split["metrics"] += r.get("metrics_s", 0.0)
        split["rest"] += r["wall_s"] - s["total_wall_time_s"] - r.get("metrics_s", 0.0)
        split["point"] += r["wall_s"]
    sim_s = sum(r["summary"]["sim_time_s"] for r in points)
    return {"workers": workers, "record": record, "points": len(points), "failed": result.failed, "wall_s": wall,
            "points_per_hour": 3600.0 * len(points) / wall, "sim_s": sim_s,
            **{f"{k}_per_sim_s": v / sim_s for k, v in split.items()}}


def descendants(root: int) -> dict[int, tuple[str, float]]:
    """pid -> (name, CPU s) of root and every process below it (a /proc scan)."""
    stats = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                text = Path(f"/proc/{entry}/stat").read_text()
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            fields = text[text.rindex(")") + 2:].split()
            stats[int(entry)] = (int(fields[1]), _name(cmdline), (int(fields[11]) + int(fields[12])) / TICKS)
    found, frontier = {}, [root]
    while frontier:
        pid = frontier.pop()
        if pid in stats:
            found[pid] = (stats[pid][1], stats[pid][2])
        frontier += [p for p, (ppid, _, _) in stats.items() if ppid == pid]
    return found


def _name(cmdline: list[bytes]) -> str:
    words = [w.decode(errors="replace") for w in cmdline if w]
    if words and words[0].endswith("lcm-logger"):
        return "logger"
    if "quickster_hil" in words:
        return words[words.index("quickster_hil") + 1] if words.index("quickster_hil") + 1 < len(words) else "?"
    return Path(words[0]).name if words else "?"


def profile(folder: Path) -> None:
    out = folder / "profile"
    cmd = [sys.executable, "-m", "quickster_hil", "run", "walk", "--vx", "0.5", "--duration", "11.6", "--push",
           "8.0,400,90,0.1", "--out", str(out), "--quiet", "--no-recorder"]
    start = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT)
    cpu: dict[int, tuple[str, float]] = {}
    while proc.poll() is None:
        for pid, (name, seconds) in descendants(proc.pid).items():  # a zombie has no command line left
            cpu[pid] = (cpu[pid][0] if pid in cpu and name == "?" else name, seconds)
        time.sleep(0.2)
    wall = time.monotonic() - start
    s = json.loads((out / "summary.json").read_text())
    by_name: dict[str, float] = {}
    for name, seconds in cpu.values():
        by_name[name] = by_name.get(name, 0.0) + seconds
    sim_s, ticks = s["sim_time_s"], s["messages"]["JOINT_COMMAND"]["count"]
    print(f"\nprofile: one unrecorded point alone, {sim_s:.1f} s of sim in {wall:.1f} s of wall "
          f"({wall / sim_s:.2f} wall s per sim s; simulating alone {s['wall_time_s'] / sim_s:.2f}); "
          f"start-up {s['startup_wall_time_s']:.1f} s, shutdown "
          f"{s['total_wall_time_s'] - s['startup_wall_time_s'] - s['wall_time_s']:.1f} s")
    print(f"  {'process':12s} {'CPU s':>7s} {'CPU s / sim s':>14s}")
    for name, seconds in sorted(by_name.items(), key=lambda kv: -kv[1]):
        print(f"  {name:12s} {seconds:7.1f} {seconds / sim_s:14.2f}")
    t = s["timing_ms"]
    tick_ms = 1000.0 * s["wall_time_s"] / ticks
    print(f"  per control tick ({ticks} ticks): {tick_ms:.2f} ms of wall; controller tick p50 "
          f"{t['controller_tick']['p50']:.2f} ms (QP {t['qp_solve']['p50']:.2f}), estimator tick p50 "
          f"{t['estimator_tick']['p50']:.2f} ms; the rest is the sim step and waiting on the bus")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--record", default="none,full")
    parser.add_argument("--directions", default="0,90,180,270")
    parser.add_argument("--profile-only", action="store_true")
    parser.add_argument("--keep", type=Path, help="keep the sweeps in this folder")
    args = parser.parse_args()
    folder = args.keep or Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    folder.mkdir(parents=True, exist_ok=True)
    print(f"host: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the start")
    if not args.profile_only:
        rows = [sweep_once(folder, args.directions, int(w), r) for r in args.record.split(",")
                for w in args.workers.split(",")]
        print(f"\n{'workers':>7} {'record':>6} {'points':>6} {'wall s':>7} {'points/h':>9} {'wall s per sim s':>17} "
              f"{'startup':>8} {'sim':>6} {'shutdown':>9} {'metrics':>8} {'rest':>6}")
        for r in rows:
            print(f"{r['workers']:>7} {r['record']:>6} {r['points']:>6} {r['wall_s']:>7.0f} "
                  f"{r['points_per_hour']:>9.1f} {r['point_per_sim_s']:>17.2f} {r['startup_per_sim_s']:>8.2f} {r['sim_per_sim_s']:>6.2f} "
                  f"{r['shutdown_per_sim_s']:>9.2f} {r['metrics_per_sim_s']:>8.2f} {r['rest_per_sim_s']:>6.2f}")
        print("(wall s per sim s: of one point, while the others ran; split per sim s of the point)")
    profile(folder)
    print(f"host: load average {os.getloadavg()[0]:.1f} at the end; folders in {folder}")


if __name__ == "__main__":
    main()
