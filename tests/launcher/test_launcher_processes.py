"""Process supervision with real (tiny, LCM-free) child processes: process groups, logs, the
parent-death signal, ordered shutdown with SIGKILL after the grace period, crash reports."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from quickster_hil.processes import (Child, ProcessCrashed, ProcessSpec, first_crash, has_udp_socket,
                                     stop_in_order)
from proc_scan import alive, wait_gone

ROOT = Path(__file__).resolve().parents[2]


def python(code: str) -> tuple[str, ...]:
    return (sys.executable, "-c", textwrap.dedent(code))


def spec(name: str, code: str, stop_order: int = 0, grace_s: float = 2.0) -> ProcessSpec:
    return ProcessSpec(name, python(code), "heartbeat", 0, stop_order, grace_s)


ON_SIGINT_WRITE = """
    import signal, sys, time
    def stop(*_):
        open(sys.argv[1] if len(sys.argv) > 1 else {path!r}, "a").write(f"{{time.monotonic()}}\\n")
        sys.exit(0)
    signal.signal(signal.SIGINT, stop)
    print("ready", flush=True)
    while True:
        time.sleep(0.01)
"""


def wait_exited(child: Child, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not child.has_exited():
        assert time.monotonic() < deadline, f"{child.name} did not exit"
        time.sleep(0.01)


def test_child_has_its_own_process_group_and_its_log(tmp_path):
    child = Child(spec("hello", "import os, sys; print('pgid is pid:', os.getpgid(0) == os.getpid()); "
                                "print('oops', file=sys.stderr)"), tmp_path)
    wait_exited(child)
    assert child.exit_code is None  # exited, but not reaped yet: its pid cannot be reused
    assert child.reap() == 0
    assert child.log_path == tmp_path / "hello.log"
    assert child.log_path.read_text().splitlines() == ["pgid is pid: True", "oops"]


def test_children_die_with_a_sigkilled_parent(tmp_path):
    # A stand-in launcher that starts one Child and waits; we SIGKILL it and the child must go.
    parent = subprocess.Popen(python(f"""
        import sys, time
        from pathlib import Path
        from quickster_hil.processes import Child, ProcessSpec
        child = Child(ProcessSpec("sleeper", (sys.executable, "-c", "import time; time.sleep(60)"),
                                  "heartbeat", 0, 0, 1.0), Path({str(tmp_path)!r}))
        print(child.pid, flush=True)
        time.sleep(60)
    """), stdout=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True)
    try:
        child_pid = int(parent.stdout.readline())
        assert alive(child_pid)
        parent.kill()
        parent.wait()
        assert wait_gone([child_pid], timeout_s=5.0), "the child outlived its SIGKILLed parent"
    finally:
        parent.kill()
        parent.wait()
        if alive(child_pid):
            os.kill(child_pid, signal.SIGKILL)


def test_stop_in_order_sigint_first_then_sigkill_after_the_grace(tmp_path):
    first, second = tmp_path / "first.txt", tmp_path / "second.txt"
    stubborn = spec("stubborn", "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                                "print('ready', flush=True)\ntime.sleep(60)", stop_order=1, grace_s=0.5)
    children = [Child(spec("late", ON_SIGINT_WRITE.format(path=str(second)), stop_order=2), tmp_path),
                Child(stubborn, tmp_path),
                Child(spec("early", ON_SIGINT_WRITE.format(path=str(first)), stop_order=0), tmp_path)]
    deadline = time.monotonic() + 10
    while not all("ready" in c.log_path.read_text() for c in children) and time.monotonic() < deadline:
        time.sleep(0.02)
    waits = []
    start = time.monotonic()
    stop_in_order(children, lambda dt: (waits.append(dt), time.sleep(dt)), lambda: False)
    late, stubborn_child, early = children
    assert float(first.read_text()) < float(second.read_text())
    assert float(second.read_text()) - start >= 0.5  # only after the stubborn one's grace ran out
    assert (early.stopped_by, early.exit_code) == ("SIGINT", 0)
    assert (stubborn_child.stopped_by, stubborn_child.exit_code) == ("SIGKILL", -signal.SIGKILL)
    assert (late.stopped_by, late.exit_code) == ("SIGINT", 0)
    assert waits, "the wait callback (bus pumping) was never called"


def test_a_second_interrupt_skips_the_grace(tmp_path):
    stubborn = spec("stubborn", "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n"
                                "time.sleep(60)", grace_s=30.0)
    child = Child(stubborn, tmp_path)
    start = time.monotonic()
    stop_in_order([child], time.sleep, lambda: True)
    assert time.monotonic() - start < 5.0
    assert child.stopped_by == "SIGKILL"


def test_a_crash_is_reported_with_name_exit_code_and_log_tail(tmp_path):
    child = Child(spec("estimator", "import sys\nfor i in range(30): print('line', i)\nsys.exit(3)"), tmp_path)
    deadline = time.monotonic() + 10
    crash = None
    while crash is None and time.monotonic() < deadline:
        crash = first_crash([child])
        time.sleep(0.01)
    assert isinstance(crash, ProcessCrashed)
    assert crash.process == "estimator" and crash.exit_code == 3
    assert "estimator exited unexpectedly (exit code 3)" in str(crash)
    assert crash.log_tail.splitlines()[-1] == "line 29" and "line 9" not in crash.log_tail
    assert child.stopped_by == "crashed"


def test_a_missing_executable_is_a_named_crash(tmp_path):
    with pytest.raises(ProcessCrashed, match="logger"):
        Child(ProcessSpec("logger", ("/nonexistent/lcm-logger",), "lcm_socket", 0, 0, 1.0), tmp_path)


def test_has_udp_socket_sees_the_port_a_process_has_bound(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("", 0))
        port = probe.getsockname()[1]
    child = Child(spec("binder", f"""
        import socket, time
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("", {port}))
        print("bound", flush=True)
        time.sleep(60)
    """), tmp_path)
    try:
        deadline = time.monotonic() + 10
        while "bound" not in child.log_path.read_text() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert has_udp_socket(child.pid, port)
        assert not has_udp_socket(child.pid, port + 1 if port < 65535 else port - 1)
        assert not has_udp_socket(os.getpid(), port)
    finally:
        child.reap()


REPORT_NICENESS = """
    import os, threading
    thread = threading.Thread(target=lambda: print(os.getpriority(os.PRIO_PROCESS, threading.get_native_id())))
    thread.start()
    thread.join()
"""


def test_child_and_its_threads_start_at_the_niceness_of_its_spec(tmp_path):
    own = os.getpriority(os.PRIO_PROCESS, 0)
    lower = min(19, own + 3)
    child = Child(ProcessSpec("nice", python(REPORT_NICENESS), "heartbeat", 0, 0, 2.0, lower), tmp_path)
    wait_exited(child)
    assert child.reap() == 0
    assert child.log_path.read_text().split() == [str(lower)]  # a thread started after exec has it too


def test_a_niceness_the_launcher_may_not_set_is_reported_in_the_log_and_the_child_runs(tmp_path):
    child = Child(ProcessSpec("greedy", python(REPORT_NICENESS), "heartbeat", 0, 0, 2.0, -20), tmp_path)
    wait_exited(child)
    assert child.reap() == 0
    lines = child.log_path.read_text().splitlines()
    if _may_raise_priority():  # the test's own privilege decides which outcome is right
        assert lines == ["-20"]
    else:
        assert lines[0].startswith("[launcher] note: could not start with niceness -20 (Permission denied)")
        assert lines[1] == str(os.getpriority(os.PRIO_PROCESS, 0))


REPORT_SCHEDULER = "import os; print(os.sched_getscheduler(0) == os.SCHED_RR, os.sched_getparam(0).sched_priority)"


def test_a_child_under_sched_rr_runs_so_or_says_why_not(tmp_path):
    child = Child(ProcessSpec("rr", python(REPORT_SCHEDULER), "heartbeat", 0, 0, 2.0, rr_priority=1), tmp_path)
    wait_exited(child)
    assert child.reap() == 0
    lines = child.log_path.read_text().splitlines()
    if _may_raise_priority():
        assert lines == ["True 1"]
    else:
        assert lines[0].startswith("[launcher] note: could not start with SCHED_RR priority 1")
        assert lines[1] == "False 0"


def _may_raise_priority() -> bool:
    """True if this process may go below its niceness (root or CAP_SYS_NICE), tried in a child."""
    probe = subprocess.run([sys.executable, "-c", "import os; os.setpriority(os.PRIO_PROCESS, 0, -20)"],
                           capture_output=True)
    return probe.returncode == 0
