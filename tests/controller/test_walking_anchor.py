"""Walker.follow_stance_foot: latched world references follow the stance sole's apparent motion."""

from types import SimpleNamespace

import numpy as np
import pytest

from controller.leg_length import LegGeometry
from controller.swing import SwingTrajectory
from controller.walking import Walker, WalkingConfig, flat_pose
from controller.wbc.kinematics import corner_offsets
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
    walker.follow_stance_foot = lambda terms, stance: calls.append(("sole", stance))
    walker.follow_floor_height = lambda terms, stance: calls.append(("floor", stance))
    walker._single_support = lambda *args: "refs"
    phase = SimpleNamespace(double_support=False, stance="left")
    for follow in (None, "sole", "floor"):
        assert walker.references(None, phase, np.zeros(3), 0.2, None, follow) == "refs"
    assert calls == [("sole", "left"), ("floor", "left")]


@pytest.mark.parametrize("mode, floor, expected", [
    ("estimate", True, {"estimate": "sole", "truth": "floor"}),
    ("estimate", False, {"estimate": "sole", "truth": None}),
    ("always", True, {"estimate": "sole", "truth": "sole"}),
    ("never", True, {"estimate": "floor", "truth": "floor"})])
def test_references_left_latched_follow_the_floor_height_unless_that_is_off(mode, floor, expected):
    config = WalkingConfig(follow_stance_foot=mode, follow_floor_height=floor)
    assert {s: config.stance_follow(s) for s in expected} == expected
    assert WalkingConfig().follow_floor_height


class Corners:
    """Only what follow_floor_height reads: the stance foot's sole corners."""

    def __init__(self, p_corners):
        self.p = np.asarray(p_corners, dtype=float)

    def corners(self, side):
        assert side == "left"
        return SimpleNamespace(p_in_world=self.p, J=None)


def sole_corners(p_sole, R, robot):
    return p_sole + corner_offsets(robot, "left") @ R.T


def test_a_floor_drop_under_the_stance_foot_lowers_hold_and_swing_but_rolling_on_a_corner_does_not(robot):
    config = WalkingConfig()
    walker = Walker(robot, config, LegGeometry(robot))
    hold_p = np.array([1.0, 0.1, 0.02])
    walker.hold["left"] = flat_pose(hold_p, np.eye(3))
    walker.swing = SwingTrajectory(config.swing, np.array([0.7, -0.1, 0.02]), 0.0, 0.5)
    target_before = walker.swing.target.copy()
    # heel-off: the foot pitched 0.3 rad about its front edge, which stays on the floor
    pitch = np.array([[np.cos(0.3), 0, np.sin(0.3)], [0, 1, 0], [-np.sin(0.3), 0, np.cos(0.3)]])
    offsets = corner_offsets(robot, "left")
    toe = offsets[:, 0].max()
    p_rolled = hold_p + np.array([toe, 0, 0]) - pitch @ np.array([toe, 0, 0])
    walker.follow_floor_height(Corners(sole_corners(p_rolled, pitch, robot)), "left")
    np.testing.assert_allclose(walker.hold["left"].p, hold_p, atol=1e-12)
    # the floor dropped 6 cm under the flat foot, which slid 1 cm forward with it
    dropped = hold_p + np.array([0.01, 0.0, -0.06])
    walker.follow_floor_height(Corners(sole_corners(dropped, np.eye(3), robot)), "left")
    np.testing.assert_allclose(walker.hold["left"].p, [1.0, 0.1, -0.04], atol=1e-12)  # height only
    np.testing.assert_allclose(walker.swing.target[:3], target_before[:3] + [0, 0, -0.06], atol=1e-12)
