"""Test-session set-up shared by every test.

Machine sharing under pytest-xdist: tests marked `exclusive` have the machine to themselves.
Real time and message-loss checks measure this machine, not the test: a 1 kHz real-time stack
or a 15 kHz message stream needs the CPU it would have on a robot's computer, which it does
not get while the other xdist worker runs a lockstep stack flat out on the same 2 cores (and
lcm-logger, which has no option to raise LCM's default 30-message queue, then drops). Every test
holds a shared lock on a file of this run for its whole protocol (module fixtures included:
they are set up inside the first test that uses them); an exclusive test holds it exclusively.
A turnstile lock gives waiting exclusive tests priority over new shared ones (no starvation).
Taking the machine costs the other worker's CPU until its running test ends (a lockstep walk:
2-4 min here), so a worker keeps the exclusive lock from one exclusive test to the next one it
runs, and a `realtime` test whose machine is too slow (helpers.host's probe, taken on this
worker's own CPU) is skipped without taking the machine at all.

CPU pinning under xdist: each worker, and so every process its tests start, runs on a CPU of its
own (worker gwN on CPU N mod the CPU count); an exclusive test gets every CPU back for its run.
A lockstep stack is a serial pipeline (sim -> estimator -> controller -> sim), one core's worth
of work, and each LCM message wakes every process on the bus: spread over two CPUs those
wake-ups cross CPUs, and here (a VM) that costs more than the work. A 6 s lockstep walk pinned to
one CPU took the same 43 s of wall time as unpinned, with 5 instead of 17 s of system time
(43.6 instead of 52.4 CPU-s), so two pinned stacks no longer slow each other down.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from pathlib import Path

import pytest

from helpers.host import probe_ms, slow_reason

os.environ.setdefault("RERUN_TELEMETRY_ENABLED", "false")


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "exclusive: runs with no other test at the same time (real-time "
                                       "and message-loss measurements)")
    config.addinivalue_line("markers", "realtime: a real-time test, exclusive; skipped before it takes the "
                                       "machine when helpers.host's probe says the machine is too slow")
    _pin_worker(config)


ALL_CPUS = frozenset(os.sched_getaffinity(0))


def _pin_worker(config: pytest.Config) -> None:
    """Pin this xdist worker (and its future children) to one CPU; no-op without xdist."""
    workerinput = getattr(config, "workerinput", None)
    if workerinput is None or len(ALL_CPUS) < 2:
        return
    index = int(workerinput["workerid"].removeprefix("gw"))
    os.sched_setaffinity(0, {sorted(ALL_CPUS)[index % len(ALL_CPUS)]})


def _lock_folder(config: pytest.Config) -> Path | None:
    """The folder of this run's lock files, shared by its xdist workers; None without xdist."""
    workerinput = getattr(config, "workerinput", None)
    if workerinput is None:
        return None
    folder = Path(tempfile.gettempdir()) / f"quickster-hil-tests-{workerinput['testrunuid']}"
    folder.mkdir(exist_ok=True)
    return folder


@contextlib.contextmanager
def _all_cpus():
    """Every CPU for the duration (an exclusive test), then this worker's own CPU again."""
    own = os.sched_getaffinity(0)
    os.sched_setaffinity(0, ALL_CPUS)
    try:
        yield
    finally:
        os.sched_setaffinity(0, own)


class MachineShare:
    """This worker's hold on the machine lock: shared for one test at a time; exclusive, and
    then kept while the tests that follow on this worker are exclusive too."""

    def __init__(self, folder: Path):
        self.turnstile = open(folder / "turnstile", "a+")  # noqa: SIM115 - held for the session
        self.machine = open(folder / "machine", "a+")  # noqa: SIM115
        self.exclusive: bool | None = None  # None: not held

    def take(self, exclusive: bool) -> None:
        if self.exclusive and exclusive:
            return
        self.release()
        fcntl.flock(self.turnstile, fcntl.LOCK_EX)
        try:
            fcntl.flock(self.machine, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        finally:
            fcntl.flock(self.turnstile, fcntl.LOCK_UN)
        self.exclusive = exclusive

    def release(self) -> None:
        if self.exclusive is not None:
            fcntl.flock(self.machine, fcntl.LOCK_UN)
            self.exclusive = None


_SHARE = pytest.StashKey[MachineShare]()
_EXCLUSIVE = pytest.StashKey[bool]()


def _needs_machine(item: pytest.Item) -> bool:
    """Whether `item` runs exclusively (decided once per item). A `realtime` test on a machine
    too slow for it gets a skip marker instead, and runs (skips) shared."""
    if _EXCLUSIVE not in item.stash:
        exclusive = item.get_closest_marker("exclusive") is not None
        if item.get_closest_marker("realtime") is not None:
            reason = slow_reason("before", probe_ms())
            if reason is not None:
                item.add_marker(pytest.mark.skip(reason=reason))
            exclusive = reason is None
        item.stash[_EXCLUSIVE] = exclusive
    return item.stash[_EXCLUSIVE]


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem):
    folder = _lock_folder(item.config)
    if folder is None:
        return (yield)
    if _SHARE not in item.config.stash:
        item.config.stash[_SHARE] = MachineShare(folder)
    share = item.config.stash[_SHARE]
    exclusive = _needs_machine(item)
    share.take(exclusive)
    try:
        with _all_cpus() if exclusive else contextlib.nullcontext():
            return (yield)
    finally:
        if not (exclusive and nextitem is not None and _needs_machine(nextitem)):
            share.release()


# What the integration runs measured (`record_property("measured", line)`), printed at the end of
# the session so CI's log shows the achieved values of passing runs too, not only of failures.
_measured: list[tuple[str, str]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.when == "call":
        _measured.extend((report.nodeid, str(v)) for k, v in report.user_properties if k == "measured")


def pytest_terminal_summary(terminalreporter) -> None:
    if _measured:
        terminalreporter.section("measured by the integration runs")
        for nodeid, line in sorted(_measured):
            terminalreporter.write_line(f"{nodeid}: {line}")
