"""Is this machine fast enough, right now, for a real-time test?

A real-time test measures the machine as much as the code: the stack needs a fixed amount of
CPU per tick, and this 2-core guest's speed has been seen to move 3-10x within an hour (the
same controller tick: 0.73 ms one day, 1.5-1.8 ms the next). On a slow phase no code can keep a
1 kHz sim in real time, so the test would report the host, not the code.

The probe is a fixed pure-Python workload that runs none of the project's code, so a slower
project cannot make a test skip: only a slower machine can. It is taken before the test, and
again if the test fails; a test whose machine was too slow then is skipped with the readings,
and the skip reason (printed by `-ra`) says so in CI's output. A failure on a fast machine stands.

Calibration (this guest, this probe; ticks scale roughly with the probe):
- the real-time tests passed in CI when the controller tick was 0.73 ms, which is a probe of
  about 23 ms at today's 1.9 ms tick for a 62 ms probe;
- at 62-65 ms the sim alone, against the PD responder, keeps only 0.90x real time at 1 kHz
  (1.16 s of 10.5 s dropped);
- in one CI run the 500 Hz real-time walk started at 35 ms, went to HOLD on 16-18 ms stale
  states from 1.3 s on and fell at 2.2 s; the probe read 60 ms at its end.
"""

from __future__ import annotations

import statistics
import subprocess
import time
from contextlib import contextmanager

import pytest

PROBE_ADDS = 1_000_000
PROBE_REPEATS = 5
REALTIME_LIMIT_MS = 30.0  # probe reading above which a 1 kHz real-time stack is out of reach


def probe_ms() -> float:
    """Median wall time [ms] of PROBE_REPEATS runs of PROBE_ADDS Python integer additions."""
    readings = []
    for _ in range(PROBE_REPEATS):
        start, total = time.perf_counter(), 0
        for i in range(PROBE_ADDS):
            total += i
        readings.append((time.perf_counter() - start) * 1e3)
    return statistics.median(readings)


def slow_reason(when: str, reading_ms: float) -> str | None:
    """Why a real-time test must skip at this probe reading, or None if the machine is fast enough."""
    if reading_ms <= REALTIME_LIMIT_MS:
        return None
    return (f"machine too slow for real time {when} the test: {PROBE_ADDS:,} Python adds took "
            f"{reading_ms:.0f} ms (limit {REALTIME_LIMIT_MS:.0f} ms; see tests/helpers/host.py)")


def skip_if_slow(when: str, reading_ms: float) -> None:
    reason = slow_reason(when, reading_ms)
    if reason is not None:
        pytest.skip(reason)


@contextmanager
def realtime_machine():
    """Wrap a real-time test's body: skip before it on a slow machine; if the body fails and
    the machine was slow by its end, skip naming both readings; otherwise the failure stands."""
    before = probe_ms()
    skip_if_slow("before", before)
    try:
        yield before
    except (AssertionError, subprocess.TimeoutExpired):
        after = probe_ms()
        skip_if_slow(f"(before: {before:.0f} ms) at the end of", after)
        raise
