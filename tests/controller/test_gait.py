"""Gait state machine and command limits."""

import numpy as np
import pytest

from controller.gait import CommandLimiter, GaitConfig, GaitStateMachine, Mode
from controller.swing import SwingConfig
from quickster_hil.config import ConfigError

DT = 0.001
NO_CONTACT = {"left": True, "right": False}


def run(fsm, t0, t1, walk, contact=lambda t, swing: False, speed_is_zero=False, vx=0.0):
    phases, t = [], t0
    while t < t1 - 1e-12:
        swing = "right" if fsm.stance == "left" else "left"
        c = {"left": True, "right": True}
        if fsm.mode is Mode.WALK and fsm.in_swing:
            c[swing] = contact(t, swing)
        phases.append(fsm.update(t, walk, speed_is_zero, "left", c, vx))
        t += DT
    return phases, t


def test_stand_start_walk_stop_stand():
    cfg = GaitConfig()
    fsm = GaitStateMachine(cfg, SwingConfig())
    phases, t = run(fsm, 0.0, 0.5, walk=False)
    assert {p.mode for p in phases} == {Mode.STAND}
    phases, t = run(fsm, t, t + cfg.start_duration + 0.01, walk=True)
    assert phases[0].mode is Mode.START and phases[-1].mode is Mode.WALK
    phases, t = run(fsm, t, t + 3.0, walk=True, contact=lambda t, s: True)  # lands at the early limit
    touchdowns = [p for p in phases if p.touchdown]
    assert len(touchdowns) >= 4
    assert [p.stance for p in touchdowns[:4]] == ["right", "left", "right", "left"]
    phases, t = run(fsm, t, t + 2.0, walk=False, speed_is_zero=True, contact=lambda t, s: True)
    assert Mode.STOP in {p.mode for p in phases}
    phases, t = run(fsm, t, t + cfg.stop_duration + 0.01, walk=False)
    assert phases[-1].mode is Mode.STAND


def swing_times(contact):
    cfg, sw = GaitConfig(), SwingConfig()
    fsm = GaitStateMachine(cfg, sw)
    _, t = run(fsm, 0.0, cfg.start_duration + 0.002, walk=True)
    phases, _ = run(fsm, t, t + 2.0, walk=True, contact=contact)
    td = next(p for p in phases if p.touchdown)
    before = phases[phases.index(td) - 1]
    return before.t_swing, cfg, sw


def test_touchdown_by_contact_after_the_early_fraction():
    t_swing, cfg, sw = swing_times(lambda t, s: True)  # contact all along: lands at the early limit
    assert t_swing == pytest.approx(sw.early_contact_fraction * cfg.swing_duration, abs=2 * DT)


def test_late_touchdown_is_forced_after_the_extension():
    t_swing, cfg, sw = swing_times(lambda t, s: False)  # never touches: forced
    assert t_swing == pytest.approx(cfg.swing_duration + sw.max_extension, abs=2 * DT)


def test_swing_duration_shortens_with_speed():
    cfg = GaitConfig()
    assert cfg.swing_duration_for(0.0) == cfg.swing_duration == cfg.swing_duration_for(cfg.slow_speed)
    assert cfg.swing_duration_for(-3.0) == pytest.approx(cfg.fast_swing_duration)
    mid = 0.5 * (cfg.slow_speed + cfg.fast_speed)
    assert cfg.swing_duration_for(mid) == pytest.approx(0.5 * (cfg.swing_duration + cfg.fast_swing_duration))


def test_command_slew_and_limits():
    cfg = GaitConfig()
    lim = CommandLimiter(cfg)
    v = lim.update(np.array([5.0, -5.0, 5.0]), 0.1)
    np.testing.assert_allclose(v, np.array(cfg.max_accel) * np.array([1, -1, 1]) * 0.1)
    for _ in range(100):
        v = lim.update(np.array([5.0, -5.0, 5.0]), 0.1)
    np.testing.assert_allclose(v, np.array(cfg.max_command) * np.array([1, -1, 1]))


@pytest.mark.parametrize("widths", [(0.3, 0.3), (0.3, 0.2), (0.0, 0.5)])
def test_the_widest_step_must_exceed_the_narrowest(widths):
    with pytest.raises(ConfigError, match="gait.max_step_width"):
        GaitConfig(min_step_width=widths[0], max_step_width=widths[1])


def test_after_lift_off_the_gait_is_in_single_support_until_touchdown_whatever_the_time():
    """Double support holds both feet, and the swing foot's hold goes at lift-off: a time before
    the step's start (a clock that went backwards) must not bring double support back."""
    gait = GaitStateMachine(GaitConfig(), SwingConfig())
    gait.restart(10.0, "left", double_support=True, swing_duration=0.55)
    both = {"left": True, "right": True}
    assert gait.update(10.0, True, False, "left", both).double_support
    assert not gait.update(10.1, True, False, "left", {"left": True, "right": False}).double_support
    for t in (10.05, 10.0, 9.0, 10.1):
        phase = gait.update(t, True, False, "left", {"left": True, "right": False})
        assert phase.mode is Mode.WALK and not phase.double_support and phase.stance == "left"


def test_a_restart_mid_swing_lands_on_contact_after_the_early_fraction():
    gait = GaitStateMachine(GaitConfig(), SwingConfig())
    gait.restart(5.0, "right", double_support=False, t_swing=0.3, swing_duration=0.5)
    phase = gait.update(5.0, True, False, "left", {"left": False, "right": True})
    assert (phase.mode, phase.stance, phase.double_support, phase.lift_off) == (Mode.WALK, "right", False, False)
    assert phase.t_swing == pytest.approx(0.3) and phase.swing_duration == 0.5
    phase = gait.update(5.01, True, False, "left", {"left": True, "right": True})  # 0.31 s ≥ 0.5 T_ss
    assert phase.touchdown and phase.stance == "left" and phase.double_support


def test_a_restart_at_rest_stands_and_a_walk_request_starts_the_weight_shift():
    gait = GaitStateMachine(GaitConfig(), SwingConfig())
    gait.restart(5.0)
    assert gait.update(5.001, False, True, "left", {"left": True, "right": True}).mode is Mode.STAND
    assert gait.update(5.002, True, True, "left", {"left": True, "right": True}).mode is Mode.START
