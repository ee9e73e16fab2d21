"""What a sweep row needs beyond summary.json, from the point's LCM log (log.lcm).

Over the summary's steady window (none for a run that fell: worker.py), from ROBOT_STATE's τ
(tau_measured) and q̇:
- `rms_power_w`: RMS over time of the summed joint mechanical power Σ_j τ_j q̇_j [W]
  (tools/bench_walking.py energy: "RMS joint mechanical power, all joints");
- `rms_power_leg_pitch_w`: the same over the hip pitch, knee and ankle pitch joints [W];
- `sum_rms_power_w`: Σ_j RMS(τ_j q̇_j) [W] (bench_walking.py straight-legs, the paper's Fig.
  rms_power_comparison);
- `com_positive_work_per_step_j` / `com_negative_work_per_step_j`: the positive / negative
  changes of the CoM's forward kinetic energy ½ m v_x² (SIM_TRUTH; m = mass_kg) per step
  (CONTROLLER_STATUS step_count) [J];
and `event_phase`: the gait phase at the push or terrain change, "<support side> +<time in that
gait state> s" of the first controller tick at or after it (tools/terrain_drops.py phase_at).
"""

from __future__ import annotations

import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import lcm
import numpy as np

import lcmtypes
from quickster_hil import channels, integrity
from quickster_hil.codec import codec_for

SUPPORT = {-1: "none", 0: "double", 1: "left", 2: "right"}
LEG_PITCH_JOINTS = ("hip_pitch", "knee", "ankle_pitch")  # name endings
UTIME = struct.Struct(">q")  # every message starts with int64 utime, after its 8-byte fingerprint


def utime_of(data: bytes) -> int:
    """A message's utime [us] without decoding the rest."""
    return UTIME.unpack_from(data, 8)[0]


def model_mass_kg(model_path: str | Path) -> float:
    """Total mass of an MJCF robot [kg]: the sum of its bodies' explicit <inertial> masses (every
    body has one, DESIGN §4; equal to pinocchio's computeTotalMass for the shipped model)."""
    return sum(float(e.get("mass", 0.0)) for e in ET.parse(model_path).getroot().iter("inertial"))


def log_metrics(log_path: Path, window_s: tuple[float, float] | None, event_s: float | None,
                mass_kg: float) -> dict:
    """The module's metrics for one run (None where there is nothing to measure)."""
    series = _read(log_path, window_s, event_s)
    out = {"event_phase": series["phase"]}
    out.update(power_metrics(series["names"], np.array(series["power"])))
    out.update(com_work_per_step(np.array(series["t_v"]), np.array(series["v_x"]), mass_kg, len(series["steps"])))
    return out


def _read(log_path: Path, window_s, event_s) -> dict:
    robot_state, sim_truth = codec_for(lcmtypes.robot_state_t).decode, codec_for(lcmtypes.sim_truth_t).decode
    lo, hi = (round(w * 1e6) for w in window_s) if window_s else (1, 0)
    s = {"names": [], "power": [], "t_v": [], "v_x": [], "steps": set(), "phase": None}
    for event in lcm.EventLog(str(log_path), "r"):
        channel = event.channel
        if channel not in (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.CONTROLLER_STATUS) or \
                integrity.check(event.data, channels.TYPES[channel]._get_packed_fingerprint()):
            continue  # not a whole message of ours: not believed
        utime = utime_of(event.data)
        if channel == channels.CONTROLLER_STATUS:
            _status(s, event.data, utime, lo, hi, event_s)
        elif lo <= utime <= hi and channel == channels.ROBOT_STATE:
            m = robot_state(event.data)
            s["names"] = m.joint_name
            s["power"].append(np.multiply(m.tau_measured, m.qd))
        elif lo <= utime <= hi:
            s["t_v"].append(utime * 1e-6)
            s["v_x"].append(sim_truth(event.data).com_velocity_in_world[0])
    return s


def _status(s: dict, data: bytes, utime: int, lo: int, hi: int, event_s: float | None) -> None:
    want_phase = s["phase"] is None and event_s is not None and utime >= event_s * 1e6
    if not (want_phase or lo <= utime <= hi):
        return
    m = lcmtypes.controller_status_t.decode(data)
    if want_phase:
        s["phase"] = f"{SUPPORT.get(m.support_side, '?')} +{m.time_in_state:.2f} s"
    if lo <= utime <= hi:
        s["steps"].add(m.step_count)


def power_metrics(names: list[str], power: np.ndarray) -> dict:
    """RMS joint power from samples of τ_j q̇_j, shape (N, joints) [W]."""
    if power.ndim != 2 or len(power) == 0:
        return {"rms_power_w": None, "rms_power_leg_pitch_w": None, "sum_rms_power_w": None}
    pitch = [i for i, n in enumerate(names) if n.endswith(LEG_PITCH_JOINTS)]
    return {"rms_power_w": float(np.sqrt(np.mean(power.sum(axis=1) ** 2))),
            "rms_power_leg_pitch_w": float(np.sqrt(np.mean(power[:, pitch].sum(axis=1) ** 2))),
            "sum_rms_power_w": float(np.sqrt(np.mean(power ** 2, axis=0)).sum())}


def com_work_per_step(t: np.ndarray, v_x: np.ndarray, mass_kg: float, step_ids: int) -> dict:
    """Positive and negative work of the CoM's forward kinetic energy per step [J] (duplicate
    SIM_TRUTH samples of one utime count once); steps = distinct step counts - 1, at least 1."""
    if len(t) < 2:
        return {"com_positive_work_per_step_j": None, "com_negative_work_per_step_j": None}
    _, first = np.unique(t, return_index=True)
    v = v_x[first]
    dE = mass_kg * v[1:] * np.diff(v)  # d(½ m v²) per sample [J]
    steps = max(step_ids - 1, 1)
    return {"com_positive_work_per_step_j": float(dE[dE > 0].sum() / steps),
            "com_negative_work_per_step_j": float(-dE[dE < 0].sum() / steps)}
