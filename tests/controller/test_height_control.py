"""Height control while walking: the stance leg length (the paper, default) or the constant-height
baseline's constant pelvis height above the stance sole (walking.height_control)."""

import numpy as np
import pytest

from controller.gait import GaitPhase, Mode
from controller.leg_length import LegGeometry, LegLengthConfig
from controller.walking import Walker, WalkingConfig
from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.whole_body import WbcConfig, WbcWeights, WholeBodyController
from quickster_hil.config import ConfigError
from quickster_hil.model import load_model, neutral_standing
from scenarios import place_foot

RAISE = 0.03  # m, the baseline height above the standing posture's pelvis height in the QP check


@pytest.fixture(scope="module")
def robot():
    return load_model()


def walking_state(robot, double_support: bool):
    """Terms and gait phase: left stance, right foot lifted 5 cm (single support) or both down."""
    q, v = neutral_standing(robot)
    if not double_support:
        q = place_foot(robot, q, "right", np.array([0.05, 0.0, 0.05]))
    terms = RigidBodyTerms(robot)
    terms.update(q, v)
    gait = WalkingConfig().gait
    t_in_step = 0.5 * gait.T_ds if double_support else gait.T_ds + 0.2
    phase = GaitPhase(Mode.WALK, "left", double_support, t_in_step, max(0.0, t_in_step - gait.T_ds),
                      step_count=3, swing_duration=gait.swing_duration, T_ds=gait.T_ds)
    return terms, phase


def references(robot, terms, phase, config: WalkingConfig):
    walker = Walker(robot, config, LegGeometry(robot))
    walker.latch_feet(terms)
    refs = walker.references(terms, phase, np.array([0.5, 0.0, 0.0]), config.gait.stance_width,
                             robot.nominal_joint_positions())
    return walker, refs


@pytest.mark.parametrize("double_support", [False, True], ids=["single", "double"])
def test_leg_length_control_asks_a_stance_leg_acceleration_and_no_pelvis_height(robot, double_support):
    terms, phase = walking_state(robot, double_support)
    _, refs = references(robot, terms, phase, WalkingConfig())
    assert np.isfinite(refs.leg_length_accel["left"])
    assert refs.pelvis_height is None
    # double support: the trailing (right) leg's machine runs on in COLLAPSE; at rest l̈ = −l̈_cl
    expected = {"left", "right"} if double_support else {"left"}
    assert set(refs.leg_length_accel) == expected
    if double_support:
        assert refs.leg_length_accel["right"] == -WalkingConfig().leg_length.collapse_accel


def test_without_trailing_leg_collapse_double_support_has_only_the_stance_leg_task(robot):
    terms, phase = walking_state(robot, double_support=True)
    config = WalkingConfig(leg_length=LegLengthConfig(trailing_leg_collapse=False))
    _, refs = references(robot, terms, phase, config)
    assert list(refs.leg_length_accel) == ["left"]


def test_the_qp_collapses_the_trailing_leg_in_double_support(robot):
    """Both feet down side by side, at rest, the leg-length tasks outweighing the others: the
    solved q̈ shortens the trailing leg by about l̈_cl against the same solve without its task
    (not all of it: with the feet side by side it also rolls the pelvis, which the pelvis
    orientation task resists; measured −0.24 against +0.04 m/s²)."""
    terms, phase = walking_state(robot, double_support=True)
    wbc = WholeBodyController(robot, WbcConfig(weights=WbcWeights(leg_length=3000.0)))
    l_ddot = {}
    for collapse in (True, False):
        config = WalkingConfig(leg_length=LegLengthConfig(trailing_leg_collapse=collapse))
        _, refs = references(robot, terms, phase, config)
        out = wbc.solve(terms, wbc.build(terms, refs))
        J, Jdot_v = wbc.leg_length_row(terms, "right")
        l_ddot[collapse] = float(J[0] @ out.qdd + Jdot_v[0])
    cl = WalkingConfig().leg_length.collapse_accel
    assert l_ddot[True] < -0.5 * cl
    assert l_ddot[True] < l_ddot[False] - 0.8 * cl
    assert abs(l_ddot[False]) < 0.3 * cl


@pytest.mark.parametrize("double_support", [False, True], ids=["single", "double"])
@pytest.mark.parametrize("height", [0.0, 0.9])
def test_the_baseline_asks_a_pelvis_height_above_the_stance_sole_instead(robot, double_support, height):
    terms, phase = walking_state(robot, double_support)
    config = WalkingConfig(height_control="pelvis_height", baseline_pelvis_height=height)
    walker, refs = references(robot, terms, phase, config)
    expected = height or robot.files.config.standing_base_height  # 0: the standing height
    assert refs.leg_length_accel == {}
    assert refs.pelvis_height == pytest.approx(walker.hold["left"].p[2] + expected, abs=1e-12)


@pytest.mark.parametrize("double_support", [False, True], ids=["single", "double"])
def test_the_qp_accelerates_the_pelvis_toward_the_baseline_height(robot, double_support):
    """Pelvis 3 cm below the baseline height, at rest: the solved z̈ is the PD's K_p·e when the
    height task outweighs the others (at its default weight, 30, it gets about half of it)."""
    terms, phase = walking_state(robot, double_support)
    z_sole = terms.frame(robot.sole_frame["left"]).p_in_world[2]
    z_pelvis = terms.frame(robot.base_frame).p_in_world[2]
    config = WalkingConfig(height_control="pelvis_height", baseline_pelvis_height=z_pelvis - z_sole + RAISE)
    _, refs = references(robot, terms, phase, config)
    wbc = WholeBodyController(robot, WbcConfig(weights=WbcWeights(pelvis_height=3000.0)))
    out = wbc.solve(terms, wbc.build(terms, refs))
    pelvis = terms.frame(robot.base_frame)
    z_ddot = pelvis.J[2] @ out.qdd + pelvis.Jdot_v[2]
    desired = wbc.config.gains.height_kp * RAISE  # m/s², at rest
    assert z_ddot == pytest.approx(desired, rel=0.05)


def test_an_unknown_height_control_is_a_config_error():
    with pytest.raises(ConfigError, match="walking.height_control"):
        WalkingConfig(height_control="com_height")
