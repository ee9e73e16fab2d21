"""Robot-specific facts, read by every process from the TOML next to the model file.

Another robot is a new MJCF model plus its TOML, not a code change: which joints form each
leg, arm and the spine, the sole frames and their corner points, the nominal posture and the
torque limits all come from here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from quickster_hil import config
from quickster_hil.config import ConfigError, check

MODELS_DIR = Path(__file__).resolve().parent / "models"
DEFAULT_MODEL = MODELS_DIR / "nadia_like.xml"  # contract: DESIGN §4
SIDES = ("left", "right")


@dataclass(frozen=True)
class LegConfig:
    joints: tuple[str, ...]  # hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll
    hip_pitch_joint: str
    knee_joint: str
    ankle_pitch_joint: str
    foot_body: str
    sole_site: str  # sole frame: origin on the sole surface, x forward, z up
    corner_sites: tuple[str, str, str, str]  # toe-left, toe-right, heel-right, heel-left


@dataclass(frozen=True)
class ArmConfig:
    joints: tuple[str, ...]


@dataclass(frozen=True)
class SoleConfig:
    length: float  # m, heel to toe
    width: float  # m
    center_x: float  # m, sole frame origin ahead of the ankle-pitch axis


@dataclass(frozen=True)
class RobotConfig:
    name: str
    model: str  # MJCF robot file, relative to this TOML (Pinocchio loads this one)
    scene: str  # MJCF scene file for the sim (includes the robot, adds floor and light)
    base_body: str
    chest_body: str
    imu_site: str
    stand_keyframe: str
    legs: dict[str, LegConfig]
    arms: dict[str, ArmConfig]
    spine_joints: tuple[str, ...]
    sole: SoleConfig
    nominal_posture: dict[str, float]  # rad, every actuated joint
    torque_limits: dict[str, float]  # N m, every actuated joint
    velocity_limits: dict[str, float]  # rad/s, every actuated joint
    standing_base_height: float  # m, pelvis origin height in the stand keyframe

    def __post_init__(self) -> None:
        check(set(self.legs) == set(SIDES), "legs", "must have exactly [legs.left] and [legs.right]")
        check(set(self.arms) <= set(SIDES), "arms", "may only have left and right")
        names = self.joint_names
        check(len(set(names)) == len(names), "joints", "listed twice across legs/spine/arms")
        for table in ("nominal_posture", "torque_limits", "velocity_limits"):
            keys = set(getattr(self, table))
            missing = sorted(set(names) - keys)
            extra = sorted(keys - set(names))
            check(not missing, table, f"is missing joints {missing}")
            check(not extra, table, f"names joints not in legs/spine/arms: {extra}")
        for name, limit in self.torque_limits.items():
            check(limit > 0, f"torque_limits.{name}", f"must be > 0, got {limit}")

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Actuated joints in the order legs (left, right), spine, arms (left, right)."""
        names: list[str] = []
        for side in SIDES:
            names += self.legs[side].joints
        names += self.spine_joints
        for side in SIDES:
            if side in self.arms:
                names += self.arms[side].joints
        return tuple(names)


@dataclass(frozen=True)
class RobotFiles:
    """A loaded robot config plus the absolute paths of its model files."""

    config: RobotConfig
    config_path: Path
    model_path: Path
    scene_path: Path


def config_path_for(model_path: str | Path) -> Path:
    """The robot TOML sits next to the model file with the same stem."""
    return Path(model_path).with_suffix(".toml")


def load_robot(model_path: str | Path | None = None) -> RobotFiles:
    """Load the robot config that belongs to `model_path` (default: the shipped model)."""
    model_path = Path(model_path or DEFAULT_MODEL).resolve()
    if not model_path.exists():
        raise ConfigError(f"{model_path}: model file not found")
    toml_path = config_path_for(model_path)
    cfg = config.load(RobotConfig, toml_path)
    root = toml_path.parent
    if (root / cfg.model).resolve() != model_path:
        raise ConfigError(f"{toml_path}: 'model' = {cfg.model!r} does not name {model_path.name}")
    return RobotFiles(cfg, toml_path, model_path, (root / cfg.scene).resolve())
