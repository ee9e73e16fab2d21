"""Run scenarios through the real `quickster-hil run` (separate processes, real LCM, real
MuJoCo) and read back what they wrote: summary.json and the LCM log."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import lcm
import numpy as np

import lcmtypes
from helpers.procs import fresh_url, run_cli

RUN_TIMEOUT_S = 1500.0  # wall, a safety net: a 20 s lockstep walk takes 2-4 min here, the 60 s stand up to 13


@dataclass
class Run:
    out: Path
    summary: dict
    exit_code: int

    def truth(self) -> dict[str, np.ndarray]:
        """SIM_TRUTH from the LCM log: t [s], com [m], base_position [m], terrain [m] (floor height)."""
        rows = []
        for event in lcm.EventLog(str(self.out / "log.lcm"), "r"):
            if event.channel == "SIM_TRUTH":
                msg = lcmtypes.sim_truth_t.decode(event.data)
                rows.append((msg.utime * 1e-6, *msg.com_position_in_world, *msg.base_position_in_world,
                             msg.terrain_height_offset))
        a = np.unique(np.array(rows), axis=0)
        return {"t": a[:, 0], "com": a[:, 1:4], "base_position": a[:, 4:7], "terrain": a[:, 7]}


def run(tmp_path: Path, scenario: str, *args: str, recorder: bool = False) -> Run:
    out = tmp_path / "run"
    cli = ["run", scenario, "--out", str(out), "--lcm-url", fresh_url(), "--quiet", *args]
    if not recorder:
        cli.append("--no-recorder")
    code = run_cli(cli, RUN_TIMEOUT_S, tmp_path / "launcher.log")
    summary_path = out / "summary.json"
    assert summary_path.exists(), (tmp_path / "launcher.log").read_text()[-3000:]
    return Run(out, json.loads(summary_path.read_text()), code)


def describe(r: Run) -> str:
    """A short line for assertion messages (floats to 3 decimals)."""
    s = r.summary
    return (f"fell={s['fell']} at {_short(s['fall_time_s'])}, commanded={_short(s['commanded'])}, "
            f"achieved={_short(s['achieved'])}, steps={s['steps']}, "
            f"peak CoM z̈={_short(s.get('max_com_height_accel_g'))} g, error={s.get('error')}, "
            f"logs in {r.out / 'logs'}")


def _short(value):
    """value with every float rounded to 3 decimals (dicts and lists too)."""
    if isinstance(value, float):
        return round(value, 3)
    if isinstance(value, dict):
        return {k: _short(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_short(v) for v in value]
    return value
