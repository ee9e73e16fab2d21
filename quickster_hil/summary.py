"""summary.json (contract: DESIGN §8): pure functions over the monitor's arrays, plus the
assembly of the dict. Null where the part that produces the data does not exist yet.

Definitions (the contract keys' meaning, made precise):
- `sim_time_s`: the last SIM_TRUTH time; `wall_time_s`: wall time between the first and the
  last SIM_TRUTH the launcher saw (the simulated part of the run, without start-up and
  shutdown); `real_time_factor`: sim time over wall time across that same span.
- `achieved`: means over the steady window (cut at a fall). vx, vy: the world base velocity
  rotated into the heading frame of the same sample, then averaged over time (trapezoidal, so
  SIM_TRUTH samples the launcher lost under load do not weight the mean); yaw_rate: the change of the
  unwrapped heading (yaw of the base x axis) over the window, divided by its duration.
- `distance_m`: horizontal path length of the base, sampled every DISTANCE_SAMPLE_S of sim
  time: coarse enough that the lateral sway of walking (±3 cm at 0.2-0.4 m/s) adds < 1 %,
  fine enough that a 0.35 rad/s turn is cut short by < 1 %.
- `pushes[].survived`: False if the robot fell between the push and PUSH_RECOVERY_S after it
  ended, True if it was still up then, null if the run ended first or it had fallen before.
- null until the producer exists: `steps` and timing_ms.controller_tick / qp_solve need
  CONTROLLER_STATUS; timing_ms.estimator_tick and `estimator_error` need STATE_ESTIMATE.
Extra keys here: steady_window_s (as used: cut at a fall), estimator_samples_matched,
max_com_height_accel_g, pushes[].sent/applied/applied_at_s/peak_force_n/direction_world_deg;
launch_session.py adds outcome, error, failed_process, processes, clean_shutdown, wall times.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import lcm
import numpy as np

from quickster_hil import channels
from quickster_hil.state_error import error_vs_truth
from quickster_hil.monitor import (EstimateSeries, FallCriteria, StatusSeries, TruthSeries,
                                   cos_tilt_of, fallen)
from quickster_hil.scenarios import Push, Scenario

G = 9.81  # m/s^2
DISTANCE_SAMPLE_S = 1.0  # s
PUSH_RECOVERY_S = 3.0  # s after a push ends during which a fall counts against it
COM_ACCEL_BIN_S = 0.02  # s, CoM vertical velocity averaged over bins this long before differencing
ESTIMATOR_ERROR_KEYS = ("position_rms_m", "velocity_rms_mps", "orientation_rms_rad")
TIMING_KEYS = ("p50", "p99", "max")


def heading_of(quat_wxyz: np.ndarray) -> np.ndarray:
    """Yaw of the base x axis projected on the ground [rad], per row of (N, 4) quat_wxyz."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=float).T
    return np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))


def velocity_in_heading_frame(v_in_world: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """(N, 2) [forward, left] velocity: R_z(heading)ᵀ v_in_world, row by row."""
    c, s = np.cos(heading), np.sin(heading)
    vx, vy = v_in_world[:, 0], v_in_world[:, 1]
    return np.stack([c * vx + s * vy, -s * vx + c * vy], axis=1)


def fall_time(truth: TruthSeries, criteria: FallCriteria) -> float | None:
    """Sim time of the first sample where the robot has fallen, None if it never did."""
    height = truth.p_base_in_world[:, 2] - truth.terrain_height
    down = fallen(height, cos_tilt_of(*truth.quat_wxyz.T), criteria)
    return float(truth.t[np.argmax(down)]) if down.any() else None


def window_mask(t: np.ndarray, start: float, end: float) -> np.ndarray:
    return (t >= start) & (t <= end)


def achieved_velocity(truth: TruthSeries, window: tuple[float, float]) -> dict:
    """{vx, vy, yaw_rate} over the window (see the module docstring), nulls if < 2 samples."""
    mask = window_mask(truth.t, *window)
    if mask.sum() < 2:
        return {"vx": None, "vy": None, "yaw_rate": None}
    t = truth.t[mask]
    heading = heading_of(truth.quat_wxyz[mask])
    v = velocity_in_heading_frame(truth.v_base_in_world[mask], heading)
    unwrapped = np.unwrap(heading)
    yaw_rate = (unwrapped[-1] - unwrapped[0]) / (t[-1] - t[0])
    v_mean = time_mean(t, v)
    return {"vx": float(v_mean[0]), "vy": float(v_mean[1]), "yaw_rate": float(yaw_rate)}


def time_mean(t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(1/(t_N − t_0)) ∫ values dt by the trapezoid rule, per column; t strictly increasing."""
    dt = np.diff(t)[:, None]
    return ((values[1:] + values[:-1]) * 0.5 * dt).sum(axis=0) / (t[-1] - t[0])


def path_length(t: np.ndarray, xy: np.ndarray, sample_s: float = DISTANCE_SAMPLE_S) -> float:
    """Length of the horizontal path through samples taken every sample_s (and the last one)."""
    if len(t) < 2:
        return 0.0
    grid = np.arange(t[0], t[-1], sample_s)
    idx = np.unique(np.append(np.searchsorted(t, grid), len(t) - 1))
    return float(np.linalg.norm(np.diff(xy[idx], axis=0), axis=1).sum())


def percentiles(values) -> dict:
    """{p50, p99, max} of the finite values, nulls if there are none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return dict.fromkeys(TIMING_KEYS)
    return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "max": float(v.max())}


def max_com_height_accel_g(t: np.ndarray, com_vz: np.ndarray, window: tuple[float, float],
                           bin_s: float = COM_ACCEL_BIN_S) -> float | None:
    """Peak |z̈_com| / g over the window, from bin-averaged CoM vertical velocity [g]."""
    mask = window_mask(t, *window)
    if mask.sum() < 2:
        return None
    bins = np.floor((t[mask] - window[0]) / bin_s).astype(int)
    counts = np.bincount(bins)
    sums = np.bincount(bins, weights=com_vz[mask])
    full = counts > 0
    if full.sum() < 2:
        return None
    centres = (np.nonzero(full)[0] + 0.5) * bin_s
    accel = np.diff(sums[full] / counts[full]) / np.diff(centres)
    return float(np.abs(accel).max() / G)


def push_outcome(push: Push, sim_end_s: float | None, fall_s: float | None) -> bool | None:
    if sim_end_s is None or sim_end_s < push.t_s or (fall_s is not None and fall_s < push.t_s):
        return None
    judged_until = push.t_s + push.duration_s + PUSH_RECOVERY_S
    if fall_s is not None and fall_s <= judged_until:
        return False
    return True if sim_end_s >= judged_until else None


def push_report(push: Push, truth: TruthSeries, fall_s: float | None,
                world_angle_rad: float | None) -> dict:
    """One `pushes` entry. From SIM_TRUTH's disturbance: `applied_at_s` (first sample with at
    least half the force, within the push or 0.5 s after its scheduled end: a late push shows
    here) and `peak_force_n`."""
    t = truth.t
    during = window_mask(t, push.t_s, push.t_s + push.duration_s + 0.5)
    force = truth.disturbance_force_n[during]
    hit = np.nonzero(force >= 0.5 * push.force_n)[0]
    sim_end = float(t[-1]) if len(t) else None
    return {"t_s": push.t_s, "force_n": push.force_n, "direction_deg": push.direction_deg,
            "duration_s": push.duration_s, "survived": push_outcome(push, sim_end, fall_s),
            "sent": world_angle_rad is not None, "applied": len(hit) > 0,
            "applied_at_s": float(t[during][hit[0]]) if len(hit) else None,
            "peak_force_n": float(force.max()) if len(force) else 0.0,
            "direction_world_deg": None if world_angle_rad is None else math.degrees(world_angle_rad)}


def steps_taken(step_count: np.ndarray) -> int:
    """Steps over the run from CONTROLLER_STATUS step counts [-]: a count that drops is a
    restarted controller counting from 0 again, so each run of counts adds its largest."""
    counts = np.asarray(step_count, dtype=int)
    ends = np.flatnonzero(np.diff(counts) < 0)
    starts = np.concatenate(([0], ends + 1))
    return int(sum(counts[a:b].max() for a, b in zip(starts, np.concatenate((ends + 1, [len(counts)])))))


def log_counts(log_path: Path) -> dict[str, int]:
    """Messages per channel in an LCM log (the archival count of what was on the bus)."""
    return dict(Counter(event.channel for event in lcm.EventLog(str(log_path), "r")))


def decode_errors(final_heartbeats: dict[str, object]) -> dict[str, int]:
    """Per channel, the sum over receiving processes of their (final) heartbeat decode_errors."""
    total: Counter = Counter()
    for msg in final_heartbeats.values():
        for channel, errors in zip(msg.channel, msg.decode_errors):
            total[channel] += errors
    return dict(total)


def messages(counts: dict[str, int] | None, errors: dict[str, int]) -> dict:
    names = sorted(set(channels.ALL) | set(counts or {}) | set(errors))
    return {ch: {"count": None if counts is None else counts.get(ch, 0), "decode_errors": errors.get(ch, 0)}
            for ch in names}


@dataclass
class MatchedStates:
    """Truth and estimate samples with the same utime, row by row."""

    utime: np.ndarray
    p_true: np.ndarray
    p_est: np.ndarray
    v_true: np.ndarray
    v_est: np.ndarray
    quat_true_wxyz: np.ndarray
    quat_est_wxyz: np.ndarray


def match_by_utime(truth: TruthSeries, est: EstimateSeries) -> MatchedStates:
    utime, i, j = np.intersect1d(truth.utime, est.utime, assume_unique=False, return_indices=True)
    return MatchedStates(utime, truth.p_base_in_world[i], est.p_base_in_world[j], truth.v_base_in_world[i],
                         est.v_base_in_world[j], truth.quat_wxyz[i], est.quat_wxyz[j])


def estimator_error(matched: MatchedStates) -> dict:
    """The contract's estimator_error from quickster_hil.state_error.error_vs_truth (its extra
    keys, e.g. horizontal_drift_m, come along). All null without matched samples."""
    if len(matched.utime) == 0:
        return dict.fromkeys(ESTIMATOR_ERROR_KEYS)

    result = error_vs_truth(p_true=matched.p_true, p_est=matched.p_est, v_true=matched.v_true,
                            v_est=matched.v_est, quat_true_wxyz=matched.quat_true_wxyz,
                            quat_est_wxyz=matched.quat_est_wxyz)
    out = {key: float(result[key]) for key in ESTIMATOR_ERROR_KEYS}
    out.update({k: _plain(v) for k, v in result.items() if k not in out})
    return out


def _plain(value):
    """A JSON-ready scalar (numpy numbers become Python ones)."""
    return value.item() if isinstance(value, np.generic) else value


@dataclass
class RunRecord:
    """Everything the summary is computed from."""

    scenario: Scenario
    state_source: str
    truth: TruthSeries
    estimates: EstimateSeries
    statuses: StatusSeries
    fall: FallCriteria
    truth_wall_span_s: float | None  # s, wall time from the first to the last SIM_TRUTH
    push_angles_rad: dict[float, float]  # push t_s -> world direction it was sent with
    final_heartbeats: dict[str, object]
    log_counts: dict[str, int] | None  # None if DIR/log.lcm could not be read
    lcm_log: Path
    recording: Path | None


def summarize(r: RunRecord) -> dict:
    truth, scenario = r.truth, r.scenario
    t = truth.t
    fall_s = fall_time(truth, r.fall) if len(truth) else None
    window = (scenario.steady_window_s[0], min(scenario.steady_window_s[1], math.inf if fall_s is None else fall_s))
    sim_span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    cmd = scenario.commanded
    matched = match_by_utime(truth, r.estimates)
    return {
        "scenario": scenario.name,
        "sim_time_s": float(t[-1]) if len(t) else None,
        "wall_time_s": r.truth_wall_span_s,
        "real_time_factor": sim_span / r.truth_wall_span_s if r.truth_wall_span_s else None,
        "state_source": r.state_source,
        "fell": fall_s is not None,
        "fall_time_s": fall_s,
        "commanded": {"vx": cmd.vx, "vy": cmd.vy, "yaw_rate": cmd.yaw_rate},
        "achieved": achieved_velocity(truth, window),
        "steady_window_s": list(window),
        "distance_m": path_length(t, truth.p_base_in_world[:, :2]) if len(t) else None,
        "steps": steps_taken(r.statuses.step_count) if len(r.statuses.t) else None,
        "timing_ms": {"controller_tick": percentiles(r.statuses.tick_time_ms),
                      "qp_solve": percentiles(r.statuses.qp_solve_time_ms),
                      "estimator_tick": percentiles(r.estimates.tick_time_ms)},
        "estimator_error": estimator_error(matched),
        "estimator_samples_matched": len(matched.utime),
        "pushes": [push_report(p, truth, fall_s, r.push_angles_rad.get(p.t_s)) for p in scenario.push_list],
        "max_com_height_accel_g": max_com_height_accel_g(t, truth.com_vz, window),
        "messages": messages(r.log_counts, decode_errors(r.final_heartbeats)),
        "recording": None if r.recording is None else str(r.recording),
        "lcm_log": str(r.lcm_log),
    }


def human_summary(s: dict, out_dir: Path) -> str:
    """A few lines for the terminal at the end of a run."""
    def num(v, fmt="+.2f"):
        return "-" if v is None else format(v, fmt)

    lines = [f"{s['scenario']}: {s['outcome']}, {num(s['sim_time_s'], '.2f')} s sim in "
             f"{num(s['wall_time_s'], '.1f')} s wall (real-time factor {num(s['real_time_factor'], '.2f')}), "
             + (f"FELL at {s['fall_time_s']:.2f} s" if s["fell"] else "did not fall")]
    c, a = s["commanded"], s["achieved"]
    lines.append(f"  commanded vx {num(c['vx'])} vy {num(c['vy'])} yaw {num(c['yaw_rate'])} | achieved "
                 f"vx {num(a['vx'])} vy {num(a['vy'])} yaw {num(a['yaw_rate'])} (m/s, rad/s)")
    tick = s["timing_ms"]["controller_tick"]["p99"]
    lines.append(f"  steps {num(s['steps'], 'd')}, distance {num(s['distance_m'], '.2f')} m, "
                 f"controller tick p99 {num(tick, '.2f')} ms")
    for p in s["pushes"]:
        verdict = {True: "survived", False: "FELL", None: "undecided"}[p["survived"]]
        lines.append(f"  push at {p['t_s']:.2f} s, {p['force_n']:.0f} N toward {p['direction_deg']:.0f} deg "
                     f"for {p['duration_s']:.2f} s: {verdict}")
    outputs = [out_dir / "summary.json", s["lcm_log"]] + ([s["recording"]] if s["recording"] else [])
    lines.append("  outputs: " + ", ".join(str(p) for p in outputs) + f" (process logs in {out_dir / 'logs'})")
    return "\n".join(lines)
