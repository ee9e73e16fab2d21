"""What the channel handlers share: the output helpers and the little cross-channel memory
(latest truth and wrenches, support side, footsteps so far, decimators, fall detector)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import rerun as rr

from quickster_hil.model import RobotModel
from quickster_hil.recorder import paths
from quickster_hil.recorder.events import Events
from quickster_hil.recorder.kinematics import RobotKinematics
from quickster_hil.recorder.quantities import FallDetector
from quickster_hil.recorder.scene import Scene
from quickster_hil.recorder.series import Series, SeriesBuffers
from quickster_hil.robot import SIDES


class Decimator:
    """True at most once per `period_us` of message time (per key); resets if time goes back."""

    def __init__(self, period_us: int):
        self.period_us = period_us
        self.last: dict[str, int] = {}

    def due(self, key: str, utime: int) -> bool:
        last = self.last.get(key)
        if last is not None and 0 <= utime - last < self.period_us:
            return False
        self.last[key] = utime
        return True


def limb_of_joints(robot: RobotModel) -> dict[str, str]:
    """joint name -> limb part of its entity path (left_leg, spine, right_arm...)."""
    cfg = robot.files.config
    limbs = {n: "spine" for n in cfg.spine_joints}
    for side in SIDES:
        limbs.update({n: f"{side}_leg" for n in cfg.legs[side].joints})
        if side in cfg.arms:
            limbs.update({n: f"{side}_arm" for n in cfg.arms[side].joints})
    return limbs


@dataclass
class Context:
    rec: rr.RecordingStream
    robot: RobotModel
    series: SeriesBuffers
    events: Events
    scene: Scene
    pose_decimator: Decimator
    fall: FallDetector
    limbs: dict[str, str]
    latest: dict[str, Any] = field(default_factory=dict)  # channel -> latest good message
    last_error_utime: int = -1  # us, the last tick whose estimate error was drawn
    support_side: int | None = None
    previous_touchdown_target: Any = None
    footsteps_planned: list = field(default_factory=list)  # desired touchdown at each landing
    footsteps_actual: list = field(default_factory=list)  # (side, X_world_sole) at each landing
    _series_cache: dict[tuple, list[Series]] = field(default_factory=dict)

    def joint_series(self, quantity: str, joint_names: Sequence[str]) -> list[Series]:
        """One entity per limb for a message's joint array, one named line per joint."""
        key = (quantity, tuple(joint_names))
        found = self._series_cache.get(key)
        if found is None:
            by_limb: dict[str, list[int]] = {}
            for i, name in enumerate(joint_names):
                by_limb.setdefault(self.limbs.get(name, "other"), []).append(i)
            found = [Series(paths.joint(quantity, limb), tuple(idx), tuple(joint_names[i] for i in idx))
                     for limb, idx in by_limb.items()]
            self._series_cache[key] = found
        return found


def make_context(rec: rr.RecordingStream, robot: RobotModel, pose_rate_hz: float) -> Context:
    series = SeriesBuffers(rec)
    scene = Scene(rec, series, RobotKinematics(robot), robot.files.config.sole)
    return Context(
        rec=rec, robot=robot, series=series, events=Events(series), scene=scene,
        pose_decimator=Decimator(int(round(1e6 / pose_rate_hz))),
        fall=FallDetector(robot.files.config.standing_base_height), limbs=limb_of_joints(robot),
    )
