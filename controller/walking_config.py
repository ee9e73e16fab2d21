"""Walking configuration: the gait, swing, ALIP, leg-length, rolling-contact, step-correction,
toe-off and catch sections, and how the walking references follow the state."""

from __future__ import annotations

from dataclasses import dataclass, field

from controller.catch import CatchConfig
from controller.gait import GaitConfig
from controller.leg_length import LegLengthConfig
from controller.rolling_contact import RollingContactConfig
from controller.step_correction import StepCorrectionConfig
from controller.step_planner import AlipConfig
from controller.swing import SwingConfig
from controller.toe_off import ToeOffConfig
from quickster_hil.config import check


@dataclass(frozen=True)
class WalkingConfig:
    gait: GaitConfig = field(default_factory=GaitConfig)
    swing: SwingConfig = field(default_factory=SwingConfig)
    alip: AlipConfig = field(default_factory=AlipConfig)
    leg_length: LegLengthConfig = field(default_factory=LegLengthConfig)
    rolling_contact: RollingContactConfig = field(default_factory=RollingContactConfig)
    step_correction: StepCorrectionConfig = field(default_factory=StepCorrectionConfig)
    toe_off: ToeOffConfig = field(default_factory=ToeOffConfig)
    catch: CatchConfig = field(default_factory=CatchConfig)
    touchdown_load: float = 0.3  # load fraction of a foot at touchdown, ramping to 1 over T_ds
    # Re-anchor the stance hold and the swing trajectory to where the state says the stance sole
    # is, every single-support tick (see Walker.follow_stance_foot): "estimate" (default) only on
    # the state estimate, whose world position is dead-reckoned and wanders against the feet
    # (with it 1.4 m/s walks on the estimator; latched, it falls); "always"; "never" (latched at
    # touchdown, the paper's behaviour). On truth the world frame does not move, and following
    # the sole's real slip made the 0.5 m/s walk fall 0.9 s after a 30 N s forward push that it
    # survives latched (four-push integration test), so "estimate" leaves truth latched.
    follow_stance_foot: str = "estimate"
    # Where the references stay latched (truth, by default), follow the floor's height under the
    # stance foot instead (Walker.follow_floor_height): a blind terrain drop lowers the stance sole
    # with the floor, and a hold and a swing target left at the old height fell the robot after
    # 1.9-7.5 cm drops on truth that it survives on the estimate. Off: fully latched.
    follow_floor_height: bool = True
    trunk_pitch: float = 0.0  # rad, forward lean of pelvis and chest while walking
    # Height control: "leg_length" (the paper: the stance leg's length machine, straight legs) or
    # "pelvis_height", a constant-height baseline for the straight-leg comparison
    # (tools/bench_walking.py straight-legs): the pelvis held at a constant height above the
    # stance sole, like the paper's baseline controller's constant CoM height.
    height_control: str = "leg_length"
    baseline_pelvis_height: float = 0.0  # m above the stance sole; 0: the robot's standing_base_height

    def __post_init__(self):
        check(self.follow_stance_foot in FOLLOW_MODES, "walking.follow_stance_foot",
              f"must be one of {', '.join(FOLLOW_MODES)}")
        check(self.height_control in HEIGHT_CONTROLS, "walking.height_control",
              f"must be one of {', '.join(HEIGHT_CONTROLS)}")
        check(self.baseline_pelvis_height >= 0.0, "walking.baseline_pelvis_height", "must be >= 0 m")

    def follows_stance_foot(self, state_source: str) -> bool:
        """Whether the stance references follow the sole for a state from `state_source`."""
        return self.follow_stance_foot == "always" or self.follow_stance_foot == state_source

    def stance_follow(self, state_source: str) -> str | None:
        """What the latched stance references follow for a state from `state_source`: "sole"
        (Walker.follow_stance_foot), "floor" (Walker.follow_floor_height) or nothing (None)."""
        if self.follows_stance_foot(state_source):
            return "sole"
        return "floor" if self.follow_floor_height else None


FOLLOW_MODES = ("estimate", "always", "never")
HEIGHT_CONTROLS = ("leg_length", "pelvis_height")
