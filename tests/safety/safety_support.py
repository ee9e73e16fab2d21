"""Shared helpers of the safety integration tests: running `quickster-hil run`, reading its LCM
log, and the controller's safe-mode messages in it."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import lcm

import lcmtypes
from helpers.procs import ROOT, quickster, stop
from quickster_hil import channels, integrity
from quickster_hil.integrity import ReplayGuard

SAFE_STATES = ("hold", "damping")


def run_argv(url: str, out: Path, scenario: str, *extra: str) -> list[str]:
    return quickster("run", scenario, "--out", str(out), "--lcm-url", url, "--quiet",
                     "--startup-timeout", "60", *extra)


def launch(argv: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)


def finish(proc: subprocess.Popen, timeout_s: float) -> int:
    """Wait for the launcher; whatever happens, nothing of it is left running."""
    try:
        return proc.wait(timeout=timeout_s)
    finally:
        stop(proc)


def run(tmp_path: Path, url: str, scenario: str, *extra: str, timeout_s: float = 900.0) -> tuple[int, dict, Path]:
    out = tmp_path / "run"
    code = finish(launch(run_argv(url, out, scenario, *extra), tmp_path / "launcher.log"), timeout_s)
    summary_path = out / "summary.json"
    assert summary_path.exists(), (tmp_path / "launcher.log").read_text()
    return code, json.loads(summary_path.read_text()), out


def events(log_path: Path) -> list:
    return list(lcm.EventLog(str(log_path), "r"))


def decoded(log: list, channel: str) -> list:
    """The messages of `channel` in the log that are whole (their CRC holds) and not replays: what
    the stack itself believed (a fuzzed run's log holds corrupted copies that still decode)."""
    msg_type, guard = channels.TYPES[channel], ReplayGuard(capacity=1024)
    out = []
    for event in log:
        if event.channel != channel or integrity.check(event.data, msg_type._get_packed_fingerprint()):
            continue
        _, publisher, seq = integrity.header(event.data)
        if guard.fresh(publisher, seq):
            out.append(msg_type.decode(event.data))
    return out


def final_heartbeats(log: list) -> dict[str, lcmtypes.heartbeat_t]:
    """The last heartbeat of each process (its "exiting" one after a clean stop)."""
    last = {}
    for hb in decoded(log, channels.HEARTBEAT):
        if hb.pid > 0 and hb.process:
            last[hb.process] = hb
    return last


def errors_of(heartbeat) -> dict[str, int]:
    return dict(zip(heartbeat.channel, heartbeat.decode_errors))


def log_tail(out: Path, name: str, lines: int = 30) -> str:
    text = (out / "logs" / f"{name}.log").read_text(errors="replace")
    return "\n".join(text.splitlines()[-lines:])
