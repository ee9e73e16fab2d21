"""Canonical robot states for controller tests (STYLE "Tests").

standing; single support left and right; mid-swing of fast walking; just after a sideways push
(base at 0.6 m/s); walking double support. Each is (q, v, contacts, WbcReferences), built
kinematically and deterministically with the project's own code: the stand keyframe posture, a
swing foot moved by inverse kinematics of its leg, leg joint rates that keep the stance feet
still under the chosen base velocity, and references from `standing_references` or from the
`Walker` at a given gait phase. No simulation and no files: a few milliseconds each.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from controller.gait import GaitPhase, Mode
from controller.leg_length import LegGeometry
from controller.standing import standing_references
from controller.swing import SwingConfig
from controller.walking import Walker, WalkingConfig
from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.references import WbcReferences
from quickster_hil.model import RobotModel, neutral_standing
from quickster_hil.robot import SIDES

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
NAMES = ("standing", "single_support_left", "single_support_right", "mid_swing_fast", "after_push",
         "double_support")


class Scenario(NamedTuple):
    name: str
    q: np.ndarray  # Pinocchio configuration
    v: np.ndarray  # Pinocchio velocity (base linear velocity in the base frame)
    contacts: dict[str, bool]
    refs: WbcReferences


def scenario(robot: RobotModel, name: str) -> Scenario:
    """The canonical state `name` (one of NAMES)."""
    if name == "standing":
        q, v = neutral_standing(robot)
        return _standing(robot, name, q, v)
    if name == "after_push":
        q, _ = neutral_standing(robot)
        return _standing(robot, name, q, leg_rates(robot, q, np.array([0.0, 0.6, 0.0])))
    if name == "double_support":
        q, _ = neutral_standing(robot)
        return _double_support(robot, name, q, leg_rates(robot, q, np.array([0.5, 0.0, 0.0])))
    if name == "mid_swing_fast":
        return _single_support(robot, name, "left", v_forward=1.0, lift=(0.0, 0.0, 0.09),
                               v_swing=(2.0, 0.0, 0.0), swing_fraction=0.5)
    stance = name.removeprefix("single_support_")
    return _single_support(robot, name, stance, v_forward=0.4, lift=(0.08, 0.0, 0.06),
                           v_swing=(0.8, 0.0, 0.1), swing_fraction=0.3)


def leg_v_indices(robot: RobotModel, side: str) -> np.ndarray:
    """Indices in v of one leg's six joints."""
    return np.array([robot.joint_v_index(n) for n in robot.files.config.legs[side].joints])


def place_foot(robot: RobotModel, q: np.ndarray, side: str, dp_in_world: np.ndarray) -> np.ndarray:
    """q with one leg's joints moved so that its sole moves by dp (world) at the same orientation:
    Gauss–Newton on log(X_sole⁻¹ X_target) with the leg's 6 x 6 LOCAL Jacobian."""
    model, data = robot.model, robot.model.createData()
    fid, cols = robot.sole_frame[side], leg_v_indices(robot, side)
    pin.framesForwardKinematics(model, data, q)
    target = pin.SE3(data.oMf[fid].rotation, data.oMf[fid].translation + np.asarray(dp_in_world))
    q = q.copy()
    for _ in range(30):
        pin.framesForwardKinematics(model, data, q)
        error = pin.log6(data.oMf[fid].actInv(target)).vector
        if np.linalg.norm(error) < 1e-12:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)[:, cols]
        q[cols + 1] += np.linalg.solve(J, error)  # joints after the free flyer: q index = v index + 1
    return q


def leg_rates(robot: RobotModel, q: np.ndarray, v_base_in_world: np.ndarray,
              sole_twists: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """v with the base translating at v_base (world, no rotation), spine and arms still, and
    each leg's joint rates solving J_leg q̇_leg = twist_sole − J_base v_base, so its sole moves
    with the given world twist [v; ω] (default: at rest)."""
    model, data = robot.model, robot.model.createData()
    v = np.zeros(robot.nv)
    R_world_base = pin.Quaternion(q[3:7]).toRotationMatrix()
    v[:3] = R_world_base.T @ v_base_in_world
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for side in SIDES:
        J = pin.getFrameJacobian(model, data, robot.sole_frame[side], LWA)
        cols = leg_v_indices(robot, side)
        twist = np.zeros(6) if sole_twists is None or side not in sole_twists else sole_twists[side]
        v[cols] = np.linalg.solve(J[:, cols], twist - J[:, :6] @ v[:6])
    return v


def _terms(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> RigidBodyTerms:
    terms = RigidBodyTerms(robot)
    terms.update(q, v)
    return terms


def _standing(robot: RobotModel, name: str, q: np.ndarray, v: np.ndarray) -> Scenario:
    terms = _terms(robot, q, v)
    feet = Walker(robot, WalkingConfig(), LegGeometry(robot)).latch_feet(terms)
    refs = standing_references(terms, feet, np.zeros(2), robot.files.config.standing_base_height,
                               robot.nominal_joint_positions())
    return Scenario(name, q, v, {s: True for s in SIDES}, refs)


def _double_support(robot: RobotModel, name: str, q: np.ndarray, v: np.ndarray) -> Scenario:
    """Half-way through the double support after a left touchdown: loads ramping right → left."""
    terms = _terms(robot, q, v)
    config = WalkingConfig()
    walker = Walker(robot, config, LegGeometry(robot))
    walker.latch_feet(terms)
    phase = GaitPhase(Mode.WALK, "left", True, 0.5 * config.gait.T_ds, 0.0, step_count=3,
                      swing_duration=config.gait.swing_duration, T_ds=config.gait.T_ds)
    refs = walker.references(terms, phase, np.array([0.5, 0.0, 0.0]), config.gait.stance_width,
                             robot.nominal_joint_positions())
    return Scenario(name, q, v, {s: True for s in SIDES}, refs)


SCENARIO_WALKING = WalkingConfig(swing=SwingConfig(height=0.09, fast_height=0.09))


def _single_support(robot: RobotModel, name: str, stance: str, v_forward: float, lift, v_swing,
                    swing_fraction: float) -> Scenario:
    """Stance foot flat and still on the ground, the other foot lifted and moving, the base
    moving forward; the Walker's references `swing_fraction` into the swing."""
    swing = "right" if stance == "left" else "left"
    q0, _ = neutral_standing(robot)
    q = place_foot(robot, q0, swing, np.array(lift))
    v = leg_rates(robot, q, np.array([v_forward, 0.0, 0.0]), {swing: np.r_[v_swing, 0.0, 0.0, 0.0]})
    terms = _terms(robot, q, v)
    config = SCENARIO_WALKING  # the swing's apex fixed at 9 cm, the height these lifts assume
    walker = Walker(robot, config, LegGeometry(robot))
    walker.latch_feet(terms)
    t_swing = swing_fraction * config.gait.swing_duration
    phase = GaitPhase(Mode.WALK, stance, False, config.gait.T_ds + t_swing, t_swing, step_count=3,
                      swing_duration=config.gait.swing_duration_for(v_forward), T_ds=config.gait.T_ds)
    refs = walker.references(terms, phase, np.array([v_forward, 0.0, 0.0]), config.gait.stance_width,
                             robot.nominal_joint_positions())
    return Scenario(name, q, v, {stance: True, swing: False}, refs)
