"""Walking references for the whole-body QP: swing foot, stance leg length, rolling CoP.

Single support: the swing foot tracks a trajectory re-planned toward the step planner's target
every tick; the stance leg runs the leg-length machine; the stance foot's CoP objective follows
the rolling-contact law. Double support: the trailing foot's normal-force bound ramps to zero
(lift-off without a torque jump) while the leading one ramps up, and the pendulum base slides
from the trailing to the leading foot. `Walker.catch` takes over a robot found moving
(controller.catch). The configuration is controller.walking_config's `WalkingConfig`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.catch import Catch
from controller.gait import OTHER, GaitPhase
from controller.leg_length import LegGeometry, LegLengthController, com_along_travel
from controller.rolling_contact import cop_in_world, nominal_cop_in_sole
from controller.step_correction import StepCorrection
from controller.step_planner import StepPlan, StepPlanner
from controller.swing import SwingTrajectory
from controller.toe_off import ToeOff
from controller.walking_config import FOLLOW_MODES, WalkingConfig  # noqa: F401 - also imported from here
from controller.wbc.kinematics import RigidBodyTerms, corner_offsets
from controller.wbc.references import FrameReference, WbcReferences
from controller.wbc.toe_off import ToeLines, sole_pitch
from quickster_hil.model import RobotModel
from quickster_hil.robot import SIDES
from quickster_hil.rotations import rotation_z, yaw_of


@dataclass
class WalkingStatus:
    plan: StepPlan | None = None
    pendulum_base: np.ndarray = field(default_factory=lambda: np.zeros(3))
    leg_length: float = 0.0
    leg_length_phase: str = "none"
    leg_length_accel: float = 0.0
    cop_desired: np.ndarray = field(default_factory=lambda: np.zeros(3))
    swing_desired: np.ndarray = field(default_factory=lambda: np.zeros(3))


def flat_pose(p: np.ndarray, R: np.ndarray) -> FrameReference:
    """A foot pose with roll and pitch removed (flat ground)."""
    return FrameReference(np.asarray(p, dtype=float).copy(), rotation_z(yaw_of(R)))


class Walker:
    def __init__(self, robot: RobotModel, config: WalkingConfig, legs: LegGeometry):
        self.robot, self.config, self.legs = robot, config, legs
        self.sole = robot.files.config.sole
        half = self.sole.length / 2 - config.rolling_contact.margin
        self.planner = StepPlanner(config.alip, config.gait, config.rolling_contact, robot.total_mass, (-half, half))
        self.leg_length = LegLengthController(config.leg_length, legs.full_length)
        self.correction = StepCorrection(config.step_correction)
        self.baseline_pelvis_height = config.baseline_pelvis_height or robot.files.config.standing_base_height
        self.hold: dict[str, FrameReference] = {}
        # lowest sole corner in a flat sole frame [m] (follow_floor_height)
        self.corner_z_min = {s: float(corner_offsets(robot, s)[:, 2].min()) for s in SIDES}
        self.swing: SwingTrajectory | None = None
        self.toe_off = ToeOff(config.toe_off)
        self.toe_lines = ToeLines(robot)
        self.status = WalkingStatus()

    def latch_feet(self, terms: RigidBodyTerms) -> dict[str, FrameReference]:
        """Hold both feet where they are (start of walking, or standing)."""
        self.toe_off.sides.clear()
        for s in SIDES:
            f = terms.frame(self.robot.sole_frame[s])
            self.hold[s] = flat_pose(f.p_in_world, f.R_world_frame)
        return dict(self.hold)

    def catch(self, terms: RigidBodyTerms, catch: Catch) -> None:
        """Take over a robot as found (controller.catch): both feet held where they are, the step
        correction's episode reset; walking, the stance leg's length machine starts from its
        current length and a single-support swing is re-planned from the foot's current motion."""
        self.latch_feet(terms)
        self.correction.reset()
        self.swing = None
        if not catch.walk:
            return
        vx = float(catch.v_command[0])
        self.leg_length.touchdown(self.legs.kinematics(terms, catch.stance).l, vx)
        self.planner.set_speed(vx)
        if not catch.double_support:
            swing = OTHER[catch.stance]
            f = terms.frame(self.robot.sole_frame[swing])
            self.swing = SwingTrajectory.caught(
                self.config.swing, f.p_in_world, f.twist_in_world[:3], yaw_of(f.R_world_frame),
                float(f.twist_in_world[5]), float(self.hold[catch.stance].p[2]), catch.swing_duration,
                catch.t_swing, vx)
            self.hold.pop(swing)

    def on_touchdown(self, terms: RigidBodyTerms, stance: str, t: float, v_cmd: np.ndarray,
                     step_width: float) -> None:
        f = terms.frame(self.robot.sole_frame[stance])
        old = self.hold.get(OTHER[stance])
        if old is not None:
            width = self.feasible_width(step_width, max(abs(v_cmd[1]), abs(self.correction.v_stride[1])))
            self.correction.on_touchdown(t, terms.com, f.p_in_world, yaw_of(old.R), v_cmd, width)
        self.hold[stance] = flat_pose(f.p_in_world, f.R_world_frame)
        self.leg_length.touchdown(self.legs.kinematics(terms, stance).l, float(v_cmd[0]))
        self.toe_off.leave(stance)
        self.swing = None

    def on_lift_off(self, terms: RigidBodyTerms, swing: str, swing_duration: float, vx: float = 0.0) -> None:
        """vx: the commanded forward speed, which sets this step's λ and touchdown speed."""
        f = terms.frame(self.robot.sole_frame[swing])
        self.swing = SwingTrajectory(self.config.swing, f.p_in_world, yaw_of(f.R_world_frame),
                                     swing_duration, float(vx))
        self.planner.set_speed(float(vx))
        self.hold.pop(swing, None)
        self.toe_off.leave(swing)

    def references(self, terms: RigidBodyTerms, phase: GaitPhase, v_d: np.ndarray,
                   step_width: float, q_posture: np.ndarray, follow: str | None = None) -> WbcReferences:
        """follow (WalkingConfig.stance_follow): re-anchor the stance references to the stance
        sole ("sole") or to the floor height under it ("floor"), or leave them latched (None)."""
        if phase.double_support:
            return self._double_support(terms, phase, q_posture)
        if follow == "sole":
            self.follow_stance_foot(terms, phase.stance)
        elif follow == "floor":
            self.follow_floor_height(terms, phase.stance)
        return self._single_support(terms, phase, v_d, step_width, q_posture)

    def follow_stance_foot(self, terms: RigidBodyTerms, stance: str) -> None:
        """Shift the latched references by d = p_sole − p_hold, the stance sole's apparent motion.

        A loaded stance foot stays put, but a state estimate's world frame wanders relative to it
        (at 1.4 m/s: ~5 mm per 0.2 s, estimate minus truth). References latched in world
        coordinates — the stance hold (pendulum base, CoP target, drift feedback) and the swing
        trajectory — then move relative to the robot, and the feet slipped: p95 real stance-sole
        motion 14 / 25 mm (x / y) and 3 of 3 runs fell, against 3 / 7 mm and 0 of 3 falls with
        this (tools/estimate_vs_truth.py, seeds 1–3). On true state d is the foot's real roll
        and slip, a few mm, which the drift feedback should correct instead: the core calls this
        per WalkingConfig.follows_stance_foot (by default on the estimate only). Position only:
        the held yaw stays latched. On its toes (controller.toe_off) the foot's fixed point is its
        toe line, r_toe from the sole: d = (p_sole + R r_toe) − (p_hold + R_hold r_toe)."""
        f, hold = terms.frame(self.robot.sole_frame[stance]), self.hold[stance]
        if stance not in self.toe_off.sides:
            self._shift(stance, f.p_in_world - hold.p)
            return
        r = self.toe_lines(stance)[0]
        self._shift(stance, f.p_in_world + f.R_world_frame @ r - (hold.p + hold.R @ r))

    def follow_floor_height(self, terms: RigidBodyTerms, stance: str) -> None:
        """Shift the latched references vertically by d_z = min_k z_k − z_hold − min_k r_k,z: the
        stance foot's lowest sole corner against the lowest corner of the (flat) held sole. While
        the foot stands or rolls about a corner on the same floor d_z stays ~0 (contact
        penetration, mm); when the floor drops under it (a blind terrain drop) d_z is the drop."""
        hold = self.hold[stance]
        d_z = terms.corners(stance).p_in_world[:, 2].min() - hold.p[2] - self.corner_z_min[stance]
        self._shift(stance, np.array([0.0, 0.0, float(d_z)]))

    def _shift(self, stance: str, d: np.ndarray) -> None:
        """Move the stance hold and the swing trajectory by d [m, world]."""
        hold = self.hold[stance]
        hold.p = hold.p + d  # a fresh array: earlier references keep their values
        if self.swing is not None:
            self.swing.shift(d)

    def _single_support(self, terms, phase: GaitPhase, v_d, step_width, q_posture) -> WbcReferences:
        stance, swing = phase.stance, phase.swing
        if self.swing is None:
            self.on_lift_off(terms, swing, phase.swing_duration, v_d[0])
        self.planner.set_step_time(phase.T)
        hold = self.hold[stance]
        k_com = terms.hg[3:]
        time_left = self.swing.duration - phase.t_swing
        drift = max(abs(v_d[1]), abs(self.correction.v_stride[1]))
        v_eff, width_eff = self.correction.effective(v_d, self.feasible_width(step_width, drift))
        plan = self.planner.plan(terms.com, terms.v_com, k_com, hold.p, yaw_of(hold.R), time_left,
                                 v_eff, width_eff, swing)
        if plan.clamp_error > self.config.swing.speed_up_clamp_distance:
            self.swing.speed_up(phase.t_swing)
        swing_ref = self.swing.update(phase.t_swing, plan.touchdown_in_world, plan.touchdown_yaw)
        refs = self._common(_mean_yaw(yaw_of(hold.R), yaw_of(swing_ref.R)), q_posture)
        self._height(refs, terms, stance, phase, com_along_travel(terms.com, terms.v_com, hold.p))
        if self.config.toe_off.enabled:  # nothing to do in the control loop when it is off
            self.toe_off.single_support(stance, time_left, float((hold.R.T @ (terms.com - hold.p))[0]),
                                        self.leg_length.l_max - self.status.leg_length)
            refs.toe_off = self._toe_off(terms, {stance})
            refs.com_z_accel = self.toe_off.com_z_accel(stance, float(terms.v_com[2]))
        refs.load_fraction = {stance: 1.0, swing: 0.0}
        refs.stance_hold = {stance: hold, swing: None}
        refs.swing = {stance: None, swing: swing_ref}
        refs.cop = {(stance,): self._cop(terms, hold, hold.p)}
        self.status.plan, self.status.pendulum_base = plan, hold.p.copy()
        self.status.swing_desired = swing_ref.p.copy()
        return refs

    def feasible_width(self, step_width: float, v_y: float) -> float:
        """μ_eff = max(μ, w_min + margin + |v_y| T): side-stepping (commanded, or a drift after a
        push) widens the stance so the closing step (nominally μ − |v_y| T) stays clear of the
        no-crossing limit w_min, where the step law could not act."""
        g = self.config.gait
        return max(step_width, g.min_step_width + g.closing_step_margin + abs(v_y) * self.planner.T)

    def _double_support(self, terms, phase: GaitPhase, q_posture) -> WbcReferences:
        lead, trail = phase.stance, OTHER[phase.stance]
        ramp = min(1.0, phase.t_in_step / max(self.config.gait.T_ds, 1e-3))
        base = (1 - ramp) * self.hold[trail].p + ramp * self.hold[lead].p
        refs = self._common(_mean_yaw(yaw_of(self.hold[lead].R), yaw_of(self.hold[trail].R)), q_posture)
        refs.load_fraction = {lead: min(1.0, self.config.touchdown_load + ramp), trail: max(0.0, 1.0 - ramp)}
        refs.stance_hold = {s: self.hold[s] for s in SIDES}
        refs.swing = {s: None for s in SIDES}
        if self.toe_off.sides:
            refs.toe_off = self._toe_off(terms, {trail})
        self._height(refs, terms, lead, phase, com_along_travel(terms.com, terms.v_com, self.hold[lead].p))
        if refs.leg_length_accel and self.config.leg_length.trailing_leg_collapse:
            refs.leg_length_accel[trail] = self.leg_length.collapse(self.legs.kinematics(terms, trail).l_dot)
        cop_trail = self._cop(terms, self.hold[trail], self.hold[trail].p)
        cop_lead = self._cop(terms, self.hold[lead], self.hold[lead].p)
        net = (1 - ramp) * cop_trail + ramp * cop_lead  # the pendulum base glides trail → lead
        refs.cop = {(trail, lead): net}
        self.status.pendulum_base, self.status.cop_desired = base, np.array([net[0], net[1], self.hold[lead].p[2]])
        return refs

    def _toe_off(self, terms, sides: set[str]) -> dict[str, float | None]:
        """θ̈_des of each of `sides` on its toes (controller.toe_off)."""
        out = {}
        for s in self.toe_off.sides & sides:
            f = terms.frame(self.robot.sole_frame[s])
            theta_dot = float(f.R_world_frame[:, 1] @ f.twist_in_world[3:])
            out[s] = self.toe_off.pitch_accel(sole_pitch(f.R_world_frame), theta_dot)
        return out

    def _common(self, yaw: float, q_posture) -> WbcReferences:
        R = rotation_z(yaw) @ _pitch(self.config.trunk_pitch)
        return WbcReferences(load_fraction={}, stance_hold={}, swing={}, pelvis=FrameReference(np.zeros(3), R),
                             chest_R=R, q_posture=q_posture)

    def _height(self, refs: WbcReferences, terms, stance: str, phase: GaitPhase, x_com_to_foot: float) -> None:
        """The stance leg's length acceleration l̈_des (paper §Height Control), or for the
        constant-height baseline a pelvis height z_des = z_stance sole + baseline_pelvis_height [m]."""
        if self.config.height_control == "pelvis_height":
            refs.pelvis_height = float(self.hold[stance].p[2]) + self.baseline_pelvis_height
        else:
            refs.leg_length_accel = {stance: self._leg_length(terms, stance, phase, x_com_to_foot)}

    def _leg_length(self, terms, stance: str, phase: GaitPhase, x_com_to_foot: float) -> float:
        lk = self.legs.kinematics(terms, stance)
        l_ddot = self.leg_length.update(phase.t_in_step, phase.T, x_com_to_foot, lk.l, lk.l_dot)
        self.status.leg_length, self.status.leg_length_accel = lk.l, l_ddot
        self.status.leg_length_phase = self.leg_length.phase.value
        return l_ddot

    def _cop(self, terms, foot: FrameReference, p_base) -> np.ndarray:
        x_in_sole = foot.R.T @ (terms.com - p_base)
        r = nominal_cop_in_sole(x_in_sole, self.config.rolling_contact, self.sole.length, self.sole.width)
        cop = cop_in_world(foot.p, foot.R, r)
        self.status.cop_desired = cop
        return cop[:2]


def _mean_yaw(a: float, b: float) -> float:
    return math.atan2(math.sin(a) + math.sin(b), math.cos(a) + math.cos(b))


def _pitch(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
