"""Process helpers for integration tests: a fresh LCM port per test, and child processes that
are always killed, even when the test fails."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from quickster_hil.bus import url_with_port

ROOT = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    """A UDP port nobody on this machine is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("", 0))
        return sock.getsockname()[1]


def fresh_url() -> str:
    return url_with_port(free_udp_port())


def quickster(*args: str) -> list[str]:
    """argv for `quickster-hil ARGS` with this interpreter."""
    return [sys.executable, "-m", "quickster_hil", *args]


@contextmanager
def started(argv: list[str], log_path: Path | None = None, env: dict | None = None):
    """Start a child in its own process group; on exit SIGINT it, then SIGKILL the group."""
    out = open(log_path, "wb") if log_path else subprocess.DEVNULL
    proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT,
                            env={**os.environ, **(env or {})}, start_new_session=True)
    try:
        yield proc
    finally:
        stop(proc)
        if log_path:
            out.close()


def stop(proc: subprocess.Popen, grace_s: float = 5.0) -> int | None:
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGINT)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + grace_s
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    return proc.wait()


def run_cli(args: list[str], timeout_s: float, log_path: Path | None = None) -> int:
    """Run `quickster-hil ARGS` to completion in its own process group; kill it at the deadline."""
    out = open(log_path, "wb") if log_path else subprocess.DEVNULL
    proc = subprocess.Popen(quickster(*args), stdout=out, stderr=subprocess.STDOUT, cwd=ROOT,
                            start_new_session=True)
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        stop(proc)
        raise
    finally:
        if proc.poll() is None:
            stop(proc)
        if log_path:
            out.close()
