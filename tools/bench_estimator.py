"""Benchmark the estimator core: update time per ROBOT_STATE, and odometry drift per 10 steps.

    python tools/bench_estimator.py [--duration 22] [--seeds 3] [--set noise.gyro_std=0.004]

Runs the pure core (no LCM) over the synthetic walk of the estimator tests (known truth, the
sim's sensor noise and biases: tests/estimator/estimator_synthetic.py): 1 s standing, 1 s speed
ramp, then 0.5 m/s with alternating stance feet. Prints update-time percentiles over all
ticks of all seeds (goal: p50 <= 0.2 ms on the 2-core dev machine) and, per seed, the
horizontal drift of the base position against truth and that drift per 10 steps
(a published proprioceptive result is ~2 cm per 10 steps).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "tests" / "estimator"))

from estimator.config import load_config  # noqa: E402
from estimator.core import Estimator  # noqa: E402
from estimator.evaluation import Track, evaluate_tracks  # noqa: E402
from estimator_synthetic import Gait, Noise, generate_truth, sensor_messages, sim_truth  # noqa: E402
from quickster_hil.cli_common import parse_overrides  # noqa: E402
from quickster_hil.model import load_model  # noqa: E402


def run_seed(robot, config, truth, seed: int) -> tuple[np.ndarray, dict]:
    """Update times [ms] of every tick, and the error summary vs truth."""
    est = Estimator(config, robot)
    estimates, truths = Track(), Track()
    times = np.empty(len(truth))
    for i, msg in enumerate(sensor_messages(truth, Noise(), seed)):
        t0 = time.perf_counter()
        estimate = est.update(msg)
        times[i] = time.perf_counter() - t0
        estimates.add(estimate)
        truths.add(sim_truth(truth, i))
    return times * 1e3, evaluate_tracks(estimates, truths)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=22.0, help="s of synthetic walk")
    parser.add_argument("--seeds", type=int, default=3, help="noise seeds")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="estimator config override (repeatable)")
    args = parser.parse_args()
    robot = load_model()
    config = load_config(None, parse_overrides(args.set))
    t0 = time.perf_counter()
    truth = generate_truth(robot, Gait(), args.duration)
    print(f"synthetic walk: {args.duration:.1f} s, {len(truth)} ticks "
          f"(generated in {time.perf_counter() - t0:.1f} s)")
    all_times = []
    for seed in range(args.seeds):
        times, err = run_seed(robot, config, truth, seed)
        all_times.append(times[10:])  # the first ticks include lazy numpy/pinocchio set-up
        print(f"seed {seed}: {err['steps']} steps over {err['distance_m']:.2f} m, horizontal drift "
              f"{100 * err['horizontal_drift_m']:.2f} cm = {100 * err['horizontal_drift_per_10_steps_m']:.2f} "
              f"cm per 10 steps; rms position {1000 * err['position_rms_m']:.1f} mm, velocity "
              f"{1000 * err['velocity_rms_mps']:.1f} mm/s, orientation {1000 * err['orientation_rms_rad']:.2f} mrad")
    times = np.concatenate(all_times)
    p50, p99 = np.percentile(times, [50, 99])
    print(f"core update time over {len(times)} ticks: p50 {p50:.3f} ms, p99 {p99:.3f} ms, "
          f"max {times.max():.3f} ms (goal p50 <= 0.2 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
