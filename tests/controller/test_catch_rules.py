"""controller.catch's rules: STAND or WALK from a measured state, and the lateral orbit's time
from mid-step that sets a caught swing's remaining time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.catch import decide, lateral_pendulum, swing_time_run, time_from_mid_step
from controller.rolling_contact import RollingContactConfig
from controller.walking import WalkingConfig
from controller.wbc.kinematics import RigidBodyTerms
from quickster_hil.model import load_model
from scenarios import scenario

OMEGA, T = 3.2, 0.5775


@pytest.fixture(scope="module")
def robot():
    return load_model()


def found(robot, name: str):
    s = scenario(robot, name)
    terms = RigidBodyTerms(robot)
    terms.update(s.q, s.v)
    return decide(terms, robot, s.contacts, WalkingConfig()), terms


@pytest.mark.parametrize("s", np.linspace(-0.5 * T, 0.5 * T, 11))
def test_the_lateral_orbit_gives_the_time_from_mid_step(s):
    """On y = y_min cosh(ω s) the ratio ẏ/(ω y) = tanh(ω s) returns s, either side of the foot."""
    for y_min in (-0.09, 0.09):
        y, y_dot = y_min * math.cosh(OMEGA * s), y_min * OMEGA * math.sinh(OMEGA * s)
        assert time_from_mid_step(y, y_dot, OMEGA, T) == pytest.approx(s, abs=1e-9)


def test_past_the_orbit_s_clips_to_its_ends_and_the_swing_to_its_limits():
    y = -0.1  # left stance, the CoM 10 cm right of the CoP
    assert time_from_mid_step(y, +5.0, OMEGA, T) == pytest.approx(-0.5 * T)  # rushing in: the step's start
    assert time_from_mid_step(y, -5.0, OMEGA, T) == pytest.approx(0.5 * T)  # falling away: its end
    T_ds, T_ss = 0.0275, 0.55
    assert swing_time_run(-0.5 * T, T, T_ds, T_ss, 0.15) == 0.0
    assert swing_time_run(0.5 * T, T, T_ds, T_ss, 0.15) == pytest.approx(T_ss - 0.15)
    assert swing_time_run(0.0, T, T_ds, T_ss, 0.15) == pytest.approx(0.5 * T - T_ds)


def test_the_lateral_pendulum_is_about_the_rolling_cop():
    rolling, h = RollingContactConfig(), 0.04
    assert lateral_pendulum(-0.05, OMEGA, rolling, h) == pytest.approx((-0.05, OMEGA * math.sqrt(0.4)))
    assert lateral_pendulum(-0.11, OMEGA, rolling, h) == pytest.approx((-0.07, OMEGA))  # CoP clamped at −4 cm
    assert lateral_pendulum(-0.11, OMEGA, RollingContactConfig(enabled=False), h) == (-0.11, OMEGA)


def test_a_robot_at_rest_on_both_feet_or_held_in_the_air_stands(robot):
    catch, _ = found(robot, "standing")
    assert not catch.walk and catch.describe() == "catch: stand"
    s = scenario(robot, "standing")
    terms = RigidBodyTerms(robot)
    terms.update(s.q, s.v)
    assert not decide(terms, robot, {"left": False, "right": False}, WalkingConfig()).walk
    assert decide(terms, robot, {"left": True, "right": False}, WalkingConfig()).stance == "left"


@pytest.mark.parametrize("name, stance", [("single_support_left", "left"), ("single_support_right", "right"),
                                          ("mid_swing_fast", "left")])
def test_one_loaded_foot_is_the_stance_and_the_other_swings(robot, name, stance):
    catch, terms = found(robot, name)
    assert catch.walk and catch.stance == stance and not catch.double_support
    assert 0.0 <= catch.t_swing <= catch.swing_duration - WalkingConfig().catch.min_remaining
    assert catch.v_command[0] == pytest.approx(terms.v_com[0], abs=1e-9)  # heading = world here
    assert catch.v_command[1] == 0.0


def test_moving_on_both_feet_walks_on_the_foot_leading_the_motion(robot):
    catch, _ = found(robot, "after_push")  # both feet down, base at 0.6 m/s to the left
    assert catch.walk and catch.double_support and catch.stance == "left"
