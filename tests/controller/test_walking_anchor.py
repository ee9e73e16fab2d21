"""Walker.follow_stance_foot: latched world references follow the stance sole's apparent motion."""

from types import SimpleNamespace

import numpy as np
import pytest

from controller.leg_length import LegGeometry
from controller.swing import SwingTrajectory
from controller.walking import Walker, WalkingConfig, flat_pose
from quickster_hil.config import ConfigError
from quickster_hil.model import load_model


class Frame:
    def __init__(self, p):
        self.p_in_world, self.R_world_frame = np.asarray(p, dtype=float), np.eye(3)


class Terms:
    """Only what follow_stance_foot reads: the stance sole frame."""

    def __init__(self, robot, p_sole):
        self.robot, self.p_sole = robot, p_sole

    def frame(self, frame_id):
        assert frame_id == self.robot.sole_frame["left"]
        return Frame(self.p_sole)


@pytest.fixture(scope="module")
def robot():
    return load_model()


def test_hold_and_swing_move_with_the_apparent_stance_sole_motion(robot):
    config = WalkingConfig()
    walker = Walker(robot, config, LegGeometry(robot))
    walker.hold["left"] = flat_pose(np.array([1.0, 0.1, 0.0]), np.eye(3))
    walker.swing = SwingTrajectory(config.swing, np.array([0.7, -0.1, 0.0]), 0.0, 0.5)
    before = walker.swing.update(0.2, np.array([1.3, -0.1, 0.0]), 0.0)
    held_yaw = walker.hold["left"].R.copy()
    d = np.array([0.005, -0.008, -0.002])  # the estimate's world frame wandered by −d
    walker.follow_stance_foot(Terms(robot, walker.hold["left"].p + d), "left")
    np.testing.assert_allclose(walker.hold["left"].p, [1.005, 0.092, -0.002], atol=1e-12)
    np.testing.assert_array_equal(walker.hold["left"].R, held_yaw)  # yaw stays latched
    np.testing.assert_allclose(walker.swing.target[:3], [1.3 + d[0], -0.1 + d[1], d[2]], atol=1e-12)
    after = walker.swing.update(0.2, np.array([1.3, -0.1, 0.0]) + d, 0.0)
    np.testing.assert_allclose(after.p, before.p + d, atol=1e-9)
    # a second call with the sole where the hold now is changes nothing
    walker.follow_stance_foot(Terms(robot, walker.hold["left"].p.copy()), "left")
    np.testing.assert_allclose(walker.hold["left"].p, [1.005, 0.092, -0.002], atol=1e-12)


@pytest.mark.parametrize("mode, follows", [("estimate", {"estimate": True, "truth": False}),
                                           ("always", {"estimate": True, "truth": True}),
                                           ("never", {"estimate": False, "truth": False})])
def test_follow_mode_selects_the_state_sources_that_follow(mode, follows):
    config = WalkingConfig(follow_stance_foot=mode)
    assert {s: config.follows_stance_foot(s) for s in follows} == follows


def test_the_default_follows_only_the_estimate_and_unknown_modes_are_refused():
    assert WalkingConfig().follow_stance_foot == "estimate"
    with pytest.raises(ConfigError, match="walking.follow_stance_foot"):
        WalkingConfig(follow_stance_foot="true")


def test_the_walker_follows_only_when_asked(robot):
    config = WalkingConfig()
    walker = Walker(robot, config, LegGeometry(robot))
    walker.hold["left"] = flat_pose(np.array([1.0, 0.1, 0.0]), np.eye(3))
    calls = []
    walker.follow_stance_foot = lambda terms, stance: calls.append(stance)
    walker._single_support = lambda *args: "refs"
    phase = SimpleNamespace(double_support=False, stance="left")
    for follow in (False, True):
        assert walker.references(None, phase, np.zeros(3), 0.2, None, follow) == "refs"
    assert calls == ["left"]
