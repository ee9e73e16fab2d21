"""Offline replay: the same core over a recorded LCM log, STATE_ESTIMATE events to a new log.

    quickster-hil estimator --replay LOG.lcm --out OUT.lcm [--config C.toml] [--set K=V]

Each ROBOT_STATE event is validated exactly as the node does, run through the core, and its
estimate written with the source event's timestamp. SIM_TRUTH events, if any, are collected to
score the estimate (estimator/evaluation.py). Returns a summary dict; `format_summary` prints it.
"""

from __future__ import annotations

import time
from pathlib import Path

import lcm
import numpy as np

import lcmtypes
from estimator.core import BadInput, Estimator
from estimator.evaluation import Track, evaluate_tracks
from quickster_hil import channels
from quickster_hil.bus import MessageRejected
from quickster_hil.validate import make_robot_state


def replay(log_path: str | Path, out_path: str | Path, estimator: Estimator) -> dict:
    """Run `estimator` over every ROBOT_STATE of log_path; write STATE_ESTIMATE to out_path."""
    validate = make_robot_state(estimator.joint_names)
    estimates, truth = Track(), Track()
    tick_ms: list[float] = []
    rejected = written = 0
    source = lcm.EventLog(str(log_path), "r")
    out = lcm.EventLog(str(out_path), "w", overwrite=True)
    try:
        for event in source:
            if event.channel == channels.SIM_TRUTH:
                msg = _decode(lcmtypes.sim_truth_t, event.data)
                if msg is not None:
                    truth.add(msg)
            if event.channel != channels.ROBOT_STATE:
                continue
            t0 = time.perf_counter()
            msg = _decode(lcmtypes.robot_state_t, event.data)
            try:
                if msg is None:
                    raise BadInput("undecodable ROBOT_STATE")
                validate(msg)
                estimate = estimator.update(msg)
            except (BadInput, MessageRejected):
                rejected += 1
                continue
            estimate.tick_time_ms = (time.perf_counter() - t0) * 1e3
            tick_ms.append(estimate.tick_time_ms)
            out.write_event(event.timestamp, channels.STATE_ESTIMATE, estimate.encode())
            estimates.add(estimate)
            written += 1
    finally:
        source.close()
        out.close()
    d = estimator.diagnostics
    return {
        "robot_state_messages": written + rejected,
        "estimates_written": written,
        "rejected": rejected,
        "duplicates": d.duplicates,
        "resets": d.resets,
        "slip_events": dict(d.slip_events),
        "tick_time_ms": _percentiles(tick_ms),
        "truth_messages": len(truth),
        "error_vs_truth": evaluate_tracks(estimates, truth),
    }


def _decode(msg_type, data: bytes):
    """The decoded message, or None for bytes that are not one (as the bus drops them)."""
    try:
        return msg_type.decode(data)
    except Exception:  # noqa: BLE001 - wrong fingerprint, truncated, garbage
        return None


def _percentiles(values: list[float]) -> dict | None:
    if not values:
        return None
    p50, p99 = np.percentile(values, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(np.max(values))}


def format_summary(summary: dict, out_path: str | Path) -> str:
    lines = [f"replay: {summary['robot_state_messages']} ROBOT_STATE, "
             f"{summary['estimates_written']} STATE_ESTIMATE written to {out_path}, "
             f"{summary['rejected']} rejected, {summary['duplicates']} duplicate utimes, "
             f"{summary['resets']} resets, slip events {summary['slip_events']}"]
    if summary["tick_time_ms"]:
        t = summary["tick_time_ms"]
        lines.append(f"tick time: p50 {t['p50']:.3f} ms, p99 {t['p99']:.3f} ms")
    err = summary["error_vs_truth"]
    if err is None:
        lines.append("no SIM_TRUTH in the log (or none matched by utime): no error vs truth")
    else:
        lines.append(f"vs SIM_TRUTH ({err['samples']} matched): position rms {err['position_rms_m']:.4f} m, "
                     f"velocity rms {err['velocity_rms_mps']:.4f} m/s, orientation rms "
                     f"{err['orientation_rms_rad']:.4f} rad, horizontal drift {err['horizontal_drift_m']:.4f} m "
                     f"over {err['distance_m']:.2f} m and {err['steps']} steps")
    return "\n".join(lines)
