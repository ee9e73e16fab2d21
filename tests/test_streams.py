"""quickster_hil.streams: one stream per consumer, restarts confirmed, second publishers found."""

from __future__ import annotations

from quickster_hil.integrity import Reason
from quickster_hil.streams import ACCEPT, StreamConfig, StreamGate

MS = 1000  # us
A, B = 0xA, 0xB


def feed(gate, publisher, utimes, wall0=0.0, dt_wall=0.001):
    return [gate.offer(publisher, u, wall0 + i * dt_wall) for i, u in enumerate(utimes)]


def test_newer_states_pass_repeats_are_told_and_the_first_lock_is_not_a_restart():
    gate = StreamGate()
    assert feed(gate, A, [1 * MS, 2 * MS, 2 * MS, 3 * MS]) == [ACCEPT, ACCEPT, Reason.REPEAT, ACCEPT]
    assert gate.take_restart() == "" and gate.conflict is None


def test_a_clock_that_goes_back_is_trusted_only_after_its_new_stream_is_confirmed():
    gate = StreamGate(StreamConfig(confirm_time=0.05, confirm_count=20))
    feed(gate, A, [5_000 * MS, 5_001 * MS])
    verdicts = feed(gate, A, [t * MS for t in range(0, 60)], wall0=1.0)
    assert verdicts[:50] == [Reason.PENDING] * 50  # 0..49 ms: not yet 50 ms of the new clock
    assert verdicts[50] == ACCEPT and set(verdicts[51:]) == {ACCEPT}
    assert "clock restarted at 0.000 s" in gate.take_restart() and gate.take_restart() == ""


def test_a_stray_old_state_does_not_restart_a_live_stream():
    gate = StreamGate()
    feed(gate, A, [t * MS for t in range(100, 110)])
    assert gate.offer(A, 50 * MS, 0.02) == Reason.PENDING  # a single stale state from the publisher
    assert feed(gate, A, [t * MS for t in range(110, 200)], wall0=0.021) == [ACCEPT] * 90
    assert gate.take_restart() == ""


def test_a_non_monotonic_candidate_starts_over():
    gate = StreamGate(StreamConfig(confirm_time=0.01, confirm_count=5))
    feed(gate, A, [1000 * MS])
    assert feed(gate, A, [1 * MS, 2 * MS, 3 * MS, 1 * MS, 2 * MS, 3 * MS, 4 * MS, 5 * MS, 6 * MS], wall0=1.0) == \
        [Reason.PENDING] * 9
    assert feed(gate, A, [t * MS for t in range(7, 13)], wall0=2.0)[-1] == ACCEPT


def test_a_second_live_publisher_is_a_conflict_and_never_accepted():
    gate = StreamGate(StreamConfig(conflict_count=3))
    verdicts = []
    for i in range(10):  # two interleaved clocks, 1 kHz each
        verdicts.append(gate.offer(A, (1000 + i) * MS, i * 0.001))
        verdicts.append(gate.offer(B, i * MS, i * 0.001 + 0.0005))
    assert verdicts[0::2] == [ACCEPT] * 10 and verdicts[1::2] == [Reason.FOREIGN] * 10
    assert gate.conflict is not None and gate.conflict.publisher_id == B and gate.conflict.count == 10
    assert gate.publisher_id == A


def test_a_restarted_publisher_on_the_same_clock_takes_over_once_the_old_one_is_silent():
    gate = StreamGate(StreamConfig(silence=0.1))
    feed(gate, A, [t * MS for t in range(10)])
    assert gate.offer(B, 500 * MS, 0.05) == Reason.FOREIGN  # A was heard 41 ms ago
    assert gate.offer(B, 600 * MS, 0.5) == ACCEPT  # A silent for 0.49 s, B continues the clock
    assert gate.publisher_id == B and "new publisher" in gate.take_restart()
    assert gate.conflict is None


def test_a_restarted_publisher_with_a_new_clock_is_confirmed_first():
    gate = StreamGate(StreamConfig(silence=0.1, confirm_time=0.02, confirm_count=5))
    feed(gate, A, [t * MS for t in range(1000, 1010)])
    verdicts = feed(gate, B, [t * MS for t in range(0, 25)], wall0=1.0)
    assert verdicts[:20] == [Reason.PENDING] * 20 and verdicts[20] == ACCEPT
    assert gate.publisher_id == B and gate.take_restart().startswith("clock restarted")
