"""Child-process supervision for the launcher.

Each child runs in its own process group (so a Ctrl-C on the terminal reaches only the
launcher, which then stops the children in order) and gets a Linux parent-death signal
(prctl PR_SET_PDEATHSIG = SIGKILL), so even a SIGKILLed launcher takes its children with it.
stdout and stderr go to DIR/logs/NAME.log (a restarted child appends to it). Stopping is SIGINT
to the group, then SIGKILL after the child's grace period.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable
from urllib.parse import urlparse

PR_SET_PDEATHSIG = 1  # linux/prctl.h
LOG_TAIL_LINES = 20


class RunFailed(RuntimeError):
    """The run cannot go on; `process` names the process at fault, when one is."""

    def __init__(self, message: str, process: str | None = None):
        self.process = process
        super().__init__(message)


class ProcessCrashed(RunFailed):
    """A child exited while it should have been running."""

    def __init__(self, name: str, exit_code: int, log_path: Path, log_tail: str):
        self.exit_code, self.log_path, self.log_tail = exit_code, log_path, log_tail
        super().__init__(f"{name} exited unexpectedly ({describe_exit(exit_code)}); "
                         f"last lines of {log_path}:\n{log_tail}", name)


class StartupTimeout(RunFailed):
    """A child did not become ready before the startup deadline."""

    def __init__(self, name: str, timeout_s: float, what: str):
        super().__init__(f"{name} not ready after {timeout_s:.0f} s (waiting for {what})", name)


@dataclass(frozen=True)
class ProcessSpec:
    name: str  # "logger" | "recorder" | "sim" | "estimator" | "controller"
    argv: tuple[str, ...]
    ready: str  # "heartbeat": first HEARTBEAT with this name and the child's pid; "lcm_socket"
    stage: int  # start order: a stage starts together, once every earlier stage is ready
    stop_order: int  # stop order: lower first; equal ones are stopped together
    grace_s: float  # s between SIGINT and SIGKILL
    nice: int | None = None  # niceness the child starts with (None: the launcher's own)
    rr_priority: int | None = None  # SCHED_RR priority instead (None: the normal scheduler)


def describe_exit(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        return f"killed by {signal.Signals(-code).name}"
    return f"exit code {code}"


def _child_setup(parent_pid: int, spec: ProcessSpec) -> Callable[[], None]:
    """preexec_fn: SIGKILL this child when the launcher dies (and if it already has, exit); set
    its scheduling before it execs, so that every thread it starts has it. A niceness below the
    launcher's, or SCHED_RR, needs privilege; without it the child says so in its log and runs on."""
    libc = ctypes.CDLL(None, use_errno=True)

    def note(what: str, exc: OSError) -> None:
        os.write(2, f"[launcher] note: could not start with {what} ({exc.strerror}); running at "
                    f"niceness {os.getpriority(os.PRIO_PROCESS, 0)}\n".encode())

    def setup() -> None:
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0 or os.getppid() != parent_pid:
            os._exit(125)
        if spec.nice is not None:
            try:
                os.setpriority(os.PRIO_PROCESS, 0, spec.nice)
            except OSError as exc:
                note(f"niceness {spec.nice}", exc)
        if spec.rr_priority is not None:
            try:
                os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(spec.rr_priority))
            except OSError as exc:
                note(f"SCHED_RR priority {spec.rr_priority}", exc)

    return setup


class Child:
    """One running child process and its log."""

    def __init__(self, spec: ProcessSpec, log_dir: Path, append: bool = False):
        self.spec = spec
        self.log_path = log_dir / f"{spec.name}.log"
        self.stopped_by: str | None = None  # once over: "SIGINT" | "SIGKILL" | "crashed" | "exited"
        self._log = open(self.log_path, "ab" if append else "wb")
        try:
            self.proc = subprocess.Popen(
                list(spec.argv), stdin=subprocess.DEVNULL, stdout=self._log, stderr=subprocess.STDOUT,
                env={**os.environ, "PYTHONUNBUFFERED": "1"},
                process_group=0, preexec_fn=_child_setup(os.getpid(), spec))
        except OSError as exc:
            self._log.write(f"could not start {spec.argv[0]!r}: {exc}\n".encode())
            self._log.close()
            raise ProcessCrashed(spec.name, 127, self.log_path, str(exc)) from exc

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def exit_code(self) -> int | None:
        """Popen-style return code once reaped (negative: killed by that signal)."""
        return self.proc.returncode

    def has_exited(self) -> bool:
        """Has the child exited? Checked without reaping it, so its pid (= its process group
        id) cannot be reused before reap() has signalled the rest of the group."""
        if self.proc.returncode is not None:
            return True
        return os.waitid(os.P_PID, self.proc.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None

    def signal_group(self, sig: int) -> None:
        if self.proc.returncode is None:
            try:
                os.killpg(self.proc.pid, sig)
            except (ProcessLookupError, PermissionError):
                pass

    def reap(self) -> int:
        """SIGKILL whatever is left of the group, collect the exit code, close the log."""
        self.signal_group(signal.SIGKILL)
        code = self.proc.wait()
        self._log.close()
        return code

    def tail(self, lines: int = LOG_TAIL_LINES) -> str:
        text = self.log_path.read_bytes()[-16384:].decode(errors="replace")
        return "\n".join(text.splitlines()[-lines:])


def first_crashed_child(children: list[Child]) -> Child | None:
    """The first child that has exited although nobody stopped it (reaped: its exit_code is set)."""
    for child in children:
        if child.stopped_by is None and child.has_exited():
            child.stopped_by = "crashed"
            child.reap()
            return child
    return None


def crash_of(child: Child) -> ProcessCrashed:
    return ProcessCrashed(child.name, child.exit_code, child.log_path, child.tail())


def first_crash(children: list[Child]) -> ProcessCrashed | None:
    """The first child that has exited although nobody stopped it (reaped, with its log tail)."""
    child = first_crashed_child(children)
    return None if child is None else crash_of(child)


def stop_in_order(children: list[Child], wait: Callable[[float], None], force: Callable[[], bool]) -> None:
    """SIGINT each stop_order group together, wait for it up to its grace period (calling
    wait(timeout) meanwhile, e.g. to keep reading the bus), then SIGKILL what is left and reap.
    `force()` true (a second Ctrl-C) skips straight to SIGKILL."""
    for order in sorted({c.spec.stop_order for c in children}):
        group = [c for c in children if c.spec.stop_order == order and c.proc.returncode is None]
        for child in group:
            if not child.has_exited():
                child.stopped_by = "SIGINT"
                child.signal_group(signal.SIGINT)
        deadline = time.monotonic() + max((c.spec.grace_s for c in group), default=0.0)
        while not all(c.has_exited() for c in group) and time.monotonic() < deadline and not force():
            wait(0.05)
        for child in group:
            if not child.has_exited():
                child.stopped_by = "SIGKILL"
            child.stopped_by = child.stopped_by or "exited"
            child.reap()


def lcm_port(url: str) -> int:
    """UDP port of an udpm:// LCM URL (LCM's default 7667 if none is given)."""
    return urlparse(url).port or 7667


def has_udp_socket(pid: int, port: int) -> bool:
    """Does process `pid` own a UDP socket bound to `port`? (i.e. has it joined the LCM bus)"""
    try:
        inodes = {os.readlink(f"/proc/{pid}/fd/{fd}")[8:-1] for fd in os.listdir(f"/proc/{pid}/fd")}
    except (FileNotFoundError, PermissionError):
        return False
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        cols = line.split()
        if int(cols[1].split(":")[1], 16) == port and cols[9] in inodes:
            return True
    return False
