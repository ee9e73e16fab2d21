"""The controller's safety state machine (controller/safety.py), driven with explicit times."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.safety import Action, SafetyConfig, SafetyMachine, SafetyState, fall_reason
from quickster_hil.config import ConfigError

MS = 1000  # us


def armed(wall_check: bool = False, **config) -> SafetyMachine:
    """A machine armed at robot time 0 that has acted on the state of utime 0."""
    m = SafetyMachine(SafetyConfig(**config), wall_check=wall_check)
    m.observe_robot_state(0)
    m.arm(0.0, "test")
    assert m.take_reinit() and not m.take_reinit()
    assert m.on_state(0, 0.0, True, "ok", "")
    return m


def advance(m: SafetyMachine, utime: int, wall: float = 0.0) -> None:
    m.observe_robot_state(utime)
    m.check(wall)


def test_starts_disarmed_damping_and_ignores_states_until_armed():
    m = SafetyMachine(SafetyConfig())
    assert m.state is SafetyState.DISARMED and m.action() is Action.DAMP
    m.observe_robot_state(5 * MS)
    assert not m.on_state(5 * MS, 0.0, True, "ok", "")
    m.arm(0.0, "test")
    assert m.state is SafetyState.ARMED and m.action() is Action.CONTROL
    assert m.on_state(6 * MS, 0.0, True, "ok", "")


def test_stale_in_robot_time_holds_just_after_the_limit():
    m = armed()  # stale_robot_time = 15 ms
    advance(m, 15 * MS)
    assert m.state is SafetyState.ARMED
    advance(m, 16 * MS)
    assert m.state is SafetyState.HOLD and m.action() is Action.HOLD
    assert "16 ms of robot time" in m.reason
    assert m.take_transitions()[-1] == (SafetyState.HOLD, m.reason)


def test_a_new_state_resets_the_staleness():
    m = armed()
    for k in range(1, 200):
        m.observe_robot_state(k * MS)
        assert m.on_state((k - 1) * MS, 0.0, True, "ok", "")  # one tick behind, as in lockstep
        m.check(0.0)
    assert m.state is SafetyState.ARMED


def test_a_state_that_arrives_too_late_is_not_acted_on():
    m = armed()
    m.observe_robot_state(40 * MS)
    assert not m.on_state(20 * MS, 0.0, True, "ok", "")
    assert m.state is SafetyState.HOLD and "20 ms behind" in m.reason


def test_wall_time_staleness_only_on_a_robot_bus():
    on_robot = armed(wall_check=True)  # stale_wall_time = 50 ms
    on_robot.check(0.049)
    assert on_robot.state is SafetyState.ARMED
    on_robot.check(0.051)
    assert on_robot.state is SafetyState.HOLD and "ms wall" in on_robot.reason
    on_sim = armed(wall_check=False)
    on_sim.check(10.0)  # a paused lockstep sim is a paused robot
    assert on_sim.state is SafetyState.ARMED


def test_hold_turns_into_damping_after_the_hold_time():
    m = armed(hold_time=0.5)
    advance(m, 20 * MS)
    assert m.state is SafetyState.HOLD
    advance(m, 520 * MS)
    assert m.state is SafetyState.HOLD
    advance(m, 521 * MS)
    assert m.state is SafetyState.DAMPING and m.action() is Action.DAMP
    assert "held for 0.5 s" in m.reason and not m.latched


@pytest.mark.parametrize("then_damping", [False, True])
def test_a_fresh_state_resumes_control_with_a_new_core(then_damping):
    m = armed(hold_time=0.1)
    advance(m, 20 * MS)
    if then_damping:
        advance(m, 200 * MS)
        assert m.state is SafetyState.DAMPING
    m.observe_robot_state(300 * MS)
    assert m.on_state(299 * MS, 1.0, True, "ok", "")
    assert m.state is SafetyState.ARMED and m.reason == "state stream back"
    assert m.take_reinit()
    advance(m, 310 * MS)
    assert m.state is SafetyState.ARMED  # the reference is the resumed state, not the old one


def test_after_a_short_outage_the_core_goes_on():
    m = armed(keep_core_time=0.05)
    advance(m, 16 * MS)  # HOLD from robot time 16 ms
    m.observe_robot_state(60 * MS)
    assert m.on_state(60 * MS, 0.0, True, "ok", "")  # 44 ms after the hold began
    assert m.reason == "state stream back (same core)" and not m.take_reinit()
    advance(m, 80 * MS)
    m.observe_robot_state(200 * MS)
    assert m.on_state(200 * MS, 0.0, True, "ok", "")  # 120 ms: a new core
    assert m.reason == "state stream back" and m.take_reinit()


def test_a_returning_state_that_still_lags_delays_the_answers_until_it_catches_up():
    m = armed(resume_wait=0.1, resume_answer_delay=0.005)
    advance(m, 20 * MS, wall=1.0)
    assert m.answer_delay() == 0.0
    m.observe_robot_state(500 * MS)
    assert not m.on_state(100 * MS, 1.0, True, "ok", "")  # a restarted estimator's backlog
    assert m.state is SafetyState.HOLD and m.action() is Action.HOLD and m.answer_delay() == 0.005
    m.check(1.05)
    assert m.answer_delay() == 0.005
    m.check(1.11)  # no returning state for 0.11 s: answer at once again
    assert m.answer_delay() == 0.0
    assert not m.on_state(300 * MS, 1.2, True, "ok", "")
    assert m.answer_delay() == 0.005
    assert m.on_state(495 * MS, 1.25, True, "ok", "")  # caught up
    assert m.state is SafetyState.ARMED and m.answer_delay() == 0.0


def test_an_invalid_estimate_holds_with_its_reason():
    m = armed()
    m.observe_robot_state(1 * MS)
    assert not m.on_state(1 * MS, 0.0, False, "stale: no ROBOT_STATE for 120 ms", "")
    assert m.state is SafetyState.HOLD
    assert m.reason == "invalid estimate: stale: no ROBOT_STATE for 120 ms"


def test_a_fall_is_latched_until_the_next_arm():
    m = armed()
    m.observe_robot_state(1 * MS)
    assert not m.on_state(1 * MS, 0.0, True, "ok", "base tilted 70 deg")
    assert m.state is SafetyState.DAMPING and m.latched and "fall detected" in m.reason
    m.observe_robot_state(2 * MS)
    assert not m.on_state(2 * MS, 0.0, True, "ok", "")  # a good state does not un-latch it
    assert m.state is SafetyState.DAMPING
    m.arm(0.0, "re-armed")
    assert m.state is SafetyState.ARMED and not m.latched and m.take_reinit()


def test_a_restarted_robot_clock_damps_until_states_of_the_new_clock_come_then_starts_afresh():
    m = armed()
    m.observe_robot_state(400 * MS)
    assert m.on_state(400 * MS, 0.0, True, "ok", "")
    m.take_reinit()
    m.robot_restarted(52 * MS, "clock restarted at 0.002 s (50 ms confirmed)")  # the node's stream gate
    assert m.state is SafetyState.DAMPING and m.reason.startswith("robot restarted: clock restarted")
    assert not m.latched and m.action() is Action.DAMP
    assert m.on_state(52 * MS, 0.0, True, "ok", "")
    assert m.state is SafetyState.ARMED and m.take_reinit()  # a fresh core


def test_a_fault_damps_and_a_latched_one_needs_an_arm():
    m = armed()
    m.observe_robot_state(1 * MS)
    m.fault("core fault #1: ZeroDivisionError")
    assert m.state is SafetyState.DAMPING and not m.latched
    assert m.on_state(1 * MS, 0.0, True, "ok", "") and m.state is SafetyState.ARMED and m.take_reinit()
    m.fault("second publisher on ROBOT_STATE", latch=True)
    m.observe_robot_state(2 * MS)
    assert not m.on_state(2 * MS, 0.0, True, "ok", "") and m.state is SafetyState.DAMPING
    m.fault("core fault #2")  # an unlatched fault does not unlatch (nor replace) the reason
    assert m.reason == "second publisher on ROBOT_STATE"
    m.arm(0.0, "re-armed")
    assert m.state is SafetyState.ARMED


def test_disarm_from_any_state():
    m = armed()
    advance(m, 30 * MS)
    m.disarm("disarmed by test")
    assert m.state is SafetyState.DISARMED and m.action() is Action.DAMP
    assert not m.on_state(31 * MS, 0.0, True, "ok", "")


def test_fall_reason_from_height_and_tilt():
    cfg, standing = SafetyConfig(), 0.96
    feet = np.array([[0.0, 0.1, 0.0], [0.2, -0.1, 0.05]])
    upright = [1.0, 0.0, 0.0, 0.0]
    assert fall_reason([0.1, 0.0, 0.93], upright, feet, standing, cfg) == ""
    low = fall_reason([0.1, 0.0, 0.55], upright, feet, standing, cfg)
    assert low.startswith("base 0.55 m above the lower foot")
    a = math.radians(50.0)
    tilted = [math.cos(a / 2), math.sin(a / 2), 0.0, 0.0]
    assert fall_reason([0.1, 0.0, 0.93], tilted, feet, standing, cfg) == "base tilted 50 deg (> 45 deg)"
    a = math.radians(40.0)
    assert fall_reason([0.1, 0.0, 0.93], [math.cos(a / 2), 0.0, math.sin(a / 2), 0.0], feet, standing, cfg) == ""


def test_config_ranges_are_checked_with_the_key_named():
    with pytest.raises(ConfigError, match="safety.stale_robot_time"):
        SafetyConfig(stale_robot_time=0.0)
    with pytest.raises(ConfigError, match="safety.fall_height_fraction"):
        SafetyConfig(fall_height_fraction=1.5)
