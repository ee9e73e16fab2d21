"""Pure pieces of the node: command staleness, real-time pacing, disturbance schedule."""

from __future__ import annotations

import numpy as np

import lcmtypes
from quickster_hil.backend import JointCommandArrays
from sim_server.command_tracker import CommandTracker, Mode
from sim_server.disturbance import DisturbanceSchedule
from sim_server.pacing import Pacer

TIMEOUT_UTIME = 20_000


def torque_command(n: int = 2) -> JointCommandArrays:
    z = np.zeros(n)
    return JointCommandArrays(False, z + 1.0, z, z, z, z)


def test_tracker_waits_then_obeys_then_damps_when_stale_and_recovers():
    tracker = CommandTracker(TIMEOUT_UTIME, 2)
    assert tracker.decide(0).mode is Mode.WAITING
    tracker.offer(torque_command(), 0, 0)
    assert tracker.answers(0) and tracker.decide(0).mode is Mode.TORQUE
    assert tracker.decide(20_000).mode is Mode.TORQUE  # exactly the timeout old: still fresh
    stale = tracker.decide(21_000)
    assert stale.mode is Mode.DAMPING and stale.stale and stale.command.damping and "20 ms" in stale.reason
    tracker.offer(torque_command(), 21_000, 21_000)
    assert tracker.decide(21_000).mode is Mode.TORQUE


def test_tracker_ignores_older_and_future_answers_and_obeys_damping_requests():
    tracker = CommandTracker(TIMEOUT_UTIME, 2)
    newest = torque_command()
    tracker.offer(newest, 5_000, 6_000)
    tracker.offer(torque_command(), 4_000, 6_000)  # a late answer to an older state
    tracker.offer(torque_command(), 7_000, 6_000)  # answers a state not yet published
    assert tracker.latest is newest and tracker.ignored_future == 1 and not tracker.answers(6_000)
    tracker.offer(JointCommandArrays.damping_only(2), 6_000, 6_000)
    decision = tracker.decide(6_000)
    assert decision.mode is Mode.DAMPING and decision.reason == "JOINT_COMMAND requests damping"
    assert not decision.stale  # lockstep keeps waiting for such a controller's answers


def test_pacer_waits_for_absolute_deadlines_and_catches_up():
    pacer = Pacer(period=0.001, max_catchup_ticks=5)
    pacer.start(10.0)
    assert abs(pacer.remaining(10.0) - 0.001) < 1e-12
    pacer.ticked(10.0012)  # tick 0 stepped a little late: the next one is due at 10.002
    assert pacer.overruns == 0 and abs(pacer.deadline() - 10.002) < 1e-12
    pacer.ticked(10.0035)  # tick 1 ended after tick 2's deadline: overrun, no re-anchoring
    assert pacer.overruns == 1 and pacer.dropped_s == 0.0 and pacer.remaining(10.0035) < 0
    pacer.ticked(10.020)  # 17 ms behind > 5 ticks: re-anchor so that tick 3 is due now
    assert pacer.overruns == 2 and abs(pacer.dropped_s - 0.016) < 1e-9
    assert abs(pacer.remaining(10.020)) < 1e-12


def disturbance(kind: int, utime: int = 0, duration: float = 0.0, height: float = 0.0, body: str = ""):
    msg = lcmtypes.sim_disturbance_t()
    msg.utime, msg.kind, msg.body, msg.duration, msg.terrain_height = utime, kind, body, duration, height
    msg.force_in_world, msg.torque_in_world = [10.0, 0.0, 0.0], [0.0, 0.0, 1.0]
    return msg


def test_pushes_start_at_their_sim_time_or_the_next_tick_and_last_their_duration():
    schedule = DisturbanceSchedule("pelvis")
    msg = lcmtypes.sim_disturbance_t
    schedule.add(disturbance(msg.KIND_WRENCH, utime=1_500_000, duration=0.1), next_utime=2_000)
    schedule.add(disturbance(msg.KIND_WRENCH, utime=0, duration=0.003, body="chest"), next_utime=2_000)
    assert [w.body for w in schedule.wrenches_at(1_000)] == []
    assert [w.body for w in schedule.wrenches_at(2_000)] == ["chest"]
    assert [w.body for w in schedule.wrenches_at(5_000)] == []  # 2 ms + 3 ms: over
    assert schedule.wrenches_at(1_499_000) == []
    assert [w.body for w in schedule.wrenches_at(1_500_000)] == ["pelvis"]
    assert [w.body for w in schedule.wrenches_at(1_599_000)] == ["pelvis"]
    assert schedule.wrenches_at(1_600_000) == [] and schedule.wrenches == []


def test_terrain_height_follows_the_latest_started_change():
    schedule = DisturbanceSchedule("pelvis")
    kind = lcmtypes.sim_disturbance_t.KIND_TERRAIN
    schedule.add(disturbance(kind, utime=3_000_000, height=-0.1), next_utime=1_000)
    schedule.add(disturbance(kind, utime=0, height=0.05), next_utime=1_000)
    assert schedule.terrain_height_at(0) == 0.0
    assert schedule.terrain_height_at(1_000) == 0.05
    assert schedule.terrain_height_at(3_000_000) == -0.1
