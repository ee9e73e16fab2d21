"""Helpers of the sweep integration tests: `quickster-hil sweep` as a subprocess, a real
one-node Ray cluster (`ray start --head`) on the loopback address, and /proc scans.

The cluster is stopped by its own process ids, never by `ray stop` (which stops every Ray
process on the machine, another user's included): SIGINT to the `ray start --block` process
group (it drains and stops the processes it started), then SIGKILL to whatever is left in its
session (the `ray start` process leads a session of its own, and Ray's workers stay in it).
"""

from __future__ import annotations

import csv
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from helpers.procs import ROOT

SWEEP_TIMEOUT_S = 1200.0  # wall, a safety net; the sweeps here take 0.5-3 min
RAY_START_TIMEOUT_S = 120.0
RAY_STOP_GRACE_S = 60.0  # `ray start --block` drains for up to 30 s on a signal


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sweep(spec: Path, out: Path, *args: str, env: dict | None = None,
          timeout_s: float = SWEEP_TIMEOUT_S) -> tuple[subprocess.CompletedProcess, float]:
    """Run `quickster-hil sweep SPEC --out OUT ARGS` to completion; (its result, wall s)."""
    cmd = [sys.executable, "-m", "quickster_hil", "sweep", str(spec), "--out", str(out), *args]
    start = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, **(env or {})}, start_new_session=True)
    try:
        output, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        output, _ = proc.communicate()
        raise AssertionError(f"sweep timed out after {timeout_s} s:\n{output[-4000:]}") from None
    return subprocess.CompletedProcess(cmd, proc.returncode, output, None), time.monotonic() - start


def rows(out: Path, name: str = "results.csv") -> list[dict]:
    with open(out / name) as f:
        return list(csv.DictReader(f))


def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()  # state, ppid, pgrp, session, ...


def live_pids(where) -> list[int]:
    """Live processes (not zombies) for which where(stat fields, command line) holds."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit() or int(entry) == os.getpid():
            continue
        fields = _stat(int(entry))
        try:
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if fields is not None and fields[0] != "Z" and where(fields, cmdline):
            found.append(int(entry))
    return found


def mentioning(text: str) -> list[int]:
    return live_pids(lambda fields, cmdline: text in cmdline)


def in_session(sid: int) -> list[int]:
    return live_pids(lambda fields, cmdline: int(fields[3]) == sid)


@contextmanager
def ray_head(num_cpus: int = 2):
    """A real one-node Ray cluster on 127.0.0.1: yields (address, env for its clients)."""
    port = free_tcp_port()
    temp = Path(tempfile.mkdtemp(prefix="qh-ray-"))  # short: Ray's socket paths must fit 107 bytes
    env = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",  # keep Ray on loopback (backends.RAY_LOOPBACK_ENV)
           "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_USAGE_STATS_ENABLED": "0"}
    ports = [f"--{name}={free_tcp_port()}" for name in ("dashboard-port", "dashboard-agent-listen-port",
                                                        "metrics-export-port")]
    cmd = ["ray", "start", "--head", f"--port={port}", "--node-ip-address=127.0.0.1", "--disable-usage-stats",
           "--include-dashboard=false", f"--num-cpus={num_cpus}", f"--temp-dir={temp}", "--block", *ports]
    log_path = temp / "ray_start.log"
    with open(log_path, "w") as log:
        head = subprocess.Popen([shutil.which("ray") or "ray", *cmd[1:]], stdout=log, stderr=subprocess.STDOUT,
                                env={**os.environ, **env}, start_new_session=True)
    try:
        _wait_started(head, log_path)
        yield f"127.0.0.1:{port}", env, temp
    finally:
        _stop(head)
        shutil.rmtree(temp, ignore_errors=True)


def _wait_started(head: subprocess.Popen, log_path: Path) -> None:
    deadline = time.monotonic() + RAY_START_TIMEOUT_S
    while "Ray runtime started" not in log_path.read_text():
        if head.poll() is not None or time.monotonic() > deadline:
            raise AssertionError(f"ray start failed (exit {head.poll()}):\n{log_path.read_text()[-3000:]}")
        time.sleep(0.2)


def _stop(head: subprocess.Popen) -> None:
    try:
        os.killpg(head.pid, signal.SIGINT)
        head.wait(timeout=RAY_STOP_GRACE_S)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        pass
    for pid in in_session(head.pid):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    if head.poll() is None:
        head.wait(timeout=10)
