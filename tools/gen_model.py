#!/usr/bin/env python3
"""Generate the Nadia-like robot: MJCF robot file, MuJoCo scene file and robot config TOML.

    python tools/gen_model.py [--out quickster_hil/models]

The robot file is written for both MuJoCo and `pin.buildModelFromMJCF`, within the limits of
pin 4.1's loader (DESIGN §4): explicit <inertial> everywhere, one hinge per body, no <frame>,
joint `actuatorfrcrange` for the effort limits, the floating base at the origin so Pinocchio's
q and MuJoCo's qpos coincide (up to the quaternion order). Numbers come from model_spec.py.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import model_spec as S  # noqa: E402

LEG_CLASSES = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
SPINE_CLASSES = ("spine_yaw", "spine_pitch", "spine_roll")
ARM_CLASSES = (
    "shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow",
    "wrist_yaw", "wrist_roll", "wrist_pitch",
)
CORNERS = ("toe_left", "toe_right", "heel_right", "heel_left")
ROBOT_FILE, SCENE_FILE, CONFIG_FILE = "nadia_like.xml", "nadia_like_scene.xml", "nadia_like.toml"


def fmt(*values: float) -> str:
    return " ".join(f"{v:.6g}" if abs(v) > 1e-12 else "0" for v in values)


def box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Diagonal inertia of a solid box with full side lengths `size` [kg m^2]."""
    x, y, z = size
    return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)


def rod_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    """Diagonal inertia of a solid cylinder along z [kg m^2]."""
    ixx = mass * (3 * radius * radius + length * length) / 12
    return (ixx, ixx, mass * radius * radius / 2)


def add_body(parent, name, pos, joint, mass, com, inertia):
    body = ET.SubElement(parent, "body", name=name, pos=fmt(*pos))
    if joint is not None:
        ET.SubElement(
            body, "joint", name=joint.name, type="hinge", axis=fmt(*joint.axis),
            range=fmt(*joint.range), armature=fmt(joint.armature), damping=fmt(joint.damping),
            actuatorfrcrange=fmt(-joint.torque_limit, joint.torque_limit),
        )
    ET.SubElement(body, "inertial", pos=fmt(*com), mass=fmt(mass), diaginertia=fmt(*inertia))
    return body


def visual(body, **attrs):
    ET.SubElement(body, "geom", contype="0", conaffinity="0", group="1", **attrs)


def collision(body, **attrs):
    ET.SubElement(body, "geom", contype="2", conaffinity="1", group="3", **attrs)


def build_leg(pelvis, side: str) -> list:
    s = 1.0 if side == "left" else -1.0
    j = {c: S.joint_spec(side, c) for c in LEG_CLASSES}
    small = box_inertia(S.MASS["hip_yaw"], (0.08, 0.08, 0.08))
    hip_yaw = add_body(pelvis, f"{side}_hip_yaw_link", (0, s * S.HIP_OFFSET_Y, S.HIP_OFFSET_Z),
                       j["hip_yaw"], S.MASS["hip_yaw"], (0, 0, 0.03), small)
    hip_roll = add_body(hip_yaw, f"{side}_hip_roll_link", (0, 0, 0), j["hip_roll"],
                        S.MASS["hip_roll"], (0, 0, 0), box_inertia(S.MASS["hip_roll"], (0.1, 0.1, 0.1)))
    thigh = add_body(hip_roll, f"{side}_thigh", (0, 0, 0), j["hip_pitch"], S.MASS["thigh"],
                     (0, 0, -0.17), rod_inertia(S.MASS["thigh"], 0.07, S.THIGH_LENGTH))
    visual(thigh, type="capsule", fromto=fmt(0, 0, 0, 0, 0, -S.THIGH_LENGTH), size="0.065", rgba="0.3 0.3 0.35 1")
    shin = add_body(thigh, f"{side}_shin", (0, 0, -S.THIGH_LENGTH), j["knee"], S.MASS["shin"],
                    (0, 0, -0.16), rod_inertia(S.MASS["shin"], 0.05, S.SHIN_LENGTH))
    visual(shin, type="capsule", fromto=fmt(0, 0, 0, 0, 0, -S.SHIN_LENGTH), size="0.05", rgba="0.3 0.3 0.35 1")
    collision(shin, type="sphere", size="0.06", pos="0 0 0")
    ankle = add_body(shin, f"{side}_ankle_pitch_link", (0, 0, -S.SHIN_LENGTH), j["ankle_pitch"],
                     S.MASS["ankle_pitch"], (0, 0, 0), box_inertia(S.MASS["ankle_pitch"], (0.05, 0.05, 0.05)))
    add_foot(ankle, side, j["ankle_roll"])
    return [j[c] for c in LEG_CLASSES]


def add_foot(ankle, side: str, joint) -> None:
    L, W, H, cx = S.SOLE_LENGTH, S.SOLE_WIDTH, S.SOLE_THICKNESS, S.SOLE_CENTER_X
    foot_com = (cx * 0.6, 0, -S.ANKLE_HEIGHT * 0.55)
    foot = add_body(ankle, f"{side}_foot", (0, 0, 0), joint, S.MASS["foot"], foot_com,
                    box_inertia(S.MASS["foot"], (L, W, S.ANKLE_HEIGHT)))
    sole_z = -S.ANKLE_HEIGHT
    ET.SubElement(foot, "geom", name=f"{side}_sole_geom", type="box", size=fmt(L / 2, W / 2, H / 2),
                  pos=fmt(cx, 0, sole_z + H / 2), contype="2", conaffinity="1", group="2",
                  friction="1.0 0.005 0.0001", rgba="0.2 0.2 0.2 1")
    visual(foot, type="box", size=fmt(L / 2 - 0.01, W / 2 - 0.01, 0.03), pos=fmt(cx, 0, sole_z + 0.05),
           rgba="0.35 0.35 0.4 1")
    ET.SubElement(foot, "site", name=f"{side}_sole", pos=fmt(cx, 0, sole_z), size="0.01")
    signs = {"toe_left": (1, 1), "toe_right": (1, -1), "heel_right": (-1, -1), "heel_left": (-1, 1)}
    for corner in CORNERS:
        sx, sy = signs[corner]
        ET.SubElement(foot, "site", name=f"{side}_sole_{corner}",
                      pos=fmt(cx + sx * L / 2, sy * W / 2, sole_z), size="0.005")


def build_torso(pelvis) -> tuple[list, dict[str, list]]:
    j = {c: S.joint_spec(None, c) for c in SPINE_CLASSES}
    yaw = add_body(pelvis, "spine_yaw_link", (0, 0, S.SPINE_OFFSET_Z), j["spine_yaw"],
                   S.MASS["spine_yaw"], (0, 0, 0), box_inertia(S.MASS["spine_yaw"], (0.1, 0.1, 0.05)))
    pitch = add_body(yaw, "spine_pitch_link", (0, 0, 0), j["spine_pitch"], S.MASS["spine_pitch"],
                     (0, 0, 0), box_inertia(S.MASS["spine_pitch"], (0.1, 0.1, 0.05)))
    size = (0.28, 0.36, S.CHEST_LENGTH)
    chest = add_body(pitch, "chest", (0, 0, 0), j["spine_roll"], S.MASS["chest"],
                     (-0.01, 0, 0.23), box_inertia(S.MASS["chest"], size))
    visual(chest, type="box", size=fmt(size[0] / 2, size[1] / 2, 0.17), pos="-0.01 0 0.22", rgba="0.8 0.45 0.1 1")
    visual(chest, type="sphere", size="0.11", pos="0 0 0.56", rgba="0.8 0.8 0.85 1")
    collision(chest, type="box", size=fmt(size[0] / 2, size[1] / 2, 0.17), pos="-0.01 0 0.22")
    arms = {side: build_arm(chest, side) for side in ("left", "right")}
    return [j[c] for c in SPINE_CLASSES], arms


def build_arm(chest, side: str) -> list:
    s = 1.0 if side == "left" else -1.0
    j = {c: S.joint_spec(side, c) for c in ARM_CLASSES}
    ox, oy, oz = S.SHOULDER_OFFSET
    m = S.MASS
    sp = add_body(chest, f"{side}_shoulder_pitch_link", (ox, s * oy, oz), j["shoulder_pitch"],
                  m["shoulder_pitch"], (0, 0, 0), box_inertia(m["shoulder_pitch"], (0.08, 0.08, 0.08)))
    sr = add_body(sp, f"{side}_shoulder_roll_link", (0, 0, 0), j["shoulder_roll"], m["shoulder_roll"],
                  (0, 0, 0), box_inertia(m["shoulder_roll"], (0.08, 0.08, 0.08)))
    upper = add_body(sr, f"{side}_upper_arm", (0, 0, 0), j["shoulder_yaw"], m["upper_arm"],
                     (0, 0, -0.14), rod_inertia(m["upper_arm"], 0.045, S.UPPER_ARM_LENGTH))
    visual(upper, type="capsule", fromto=fmt(0, 0, 0, 0, 0, -S.UPPER_ARM_LENGTH), size="0.045", rgba="0.3 0.3 0.35 1")
    fore = add_body(upper, f"{side}_forearm", (0, 0, -S.UPPER_ARM_LENGTH), j["elbow"], m["forearm"],
                    (0, 0, -0.12), rod_inertia(m["forearm"], 0.04, S.FOREARM_LENGTH))
    visual(fore, type="capsule", fromto=fmt(0, 0, 0, 0, 0, -S.FOREARM_LENGTH), size="0.04", rgba="0.3 0.3 0.35 1")
    wy = add_body(fore, f"{side}_wrist_yaw_link", (0, 0, -S.FOREARM_LENGTH), j["wrist_yaw"], m["wrist_yaw"],
                  (0, 0, 0), box_inertia(m["wrist_yaw"], (0.05, 0.05, 0.05)))
    wr = add_body(wy, f"{side}_wrist_roll_link", (0, 0, 0), j["wrist_roll"], m["wrist_roll"],
                  (0, 0, 0), box_inertia(m["wrist_roll"], (0.05, 0.05, 0.05)))
    hand = add_body(wr, f"{side}_hand", (0, 0, 0), j["wrist_pitch"], m["hand"], (0, 0, -0.07),
                    box_inertia(m["hand"], (0.05, 0.09, 0.14)))
    visual(hand, type="box", size="0.025 0.045 0.07", pos="0 0 -0.07", rgba="0.8 0.8 0.85 1")
    return [j[c] for c in ARM_CLASSES]


def build_robot() -> tuple[ET.Element, dict]:
    root = ET.Element("mujoco", model="nadia_like")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep="0.0005", integrator="implicitfast", cone="elliptic")
    world = ET.SubElement(root, "worldbody")
    pelvis = ET.SubElement(world, "body", name="pelvis", pos="0 0 0")
    ET.SubElement(pelvis, "freejoint", name="floating_base")
    ET.SubElement(pelvis, "inertial", pos="0 0 0", mass=fmt(S.MASS["pelvis"]),
                  diaginertia=fmt(*box_inertia(S.MASS["pelvis"], (0.22, 0.32, 0.2))))
    visual(pelvis, type="box", size="0.11 0.16 0.1", rgba="0.8 0.45 0.1 1")
    collision(pelvis, type="box", size="0.11 0.16 0.1")
    ET.SubElement(pelvis, "site", name="imu", pos="-0.04 0 0.06", size="0.015")
    legs = {side: build_leg(pelvis, side) for side in ("left", "right")}
    spine, arms = build_torso(pelvis)
    joints = legs["left"] + legs["right"] + spine + arms["left"] + arms["right"]
    actuator = ET.SubElement(root, "actuator")
    for jt in joints:
        ET.SubElement(actuator, "motor", name=jt.name, joint=jt.name,
                      ctrlrange=fmt(-jt.torque_limit, jt.torque_limit))
    sensor = ET.SubElement(root, "sensor")
    ET.SubElement(sensor, "framequat", name="imu_quat", objtype="site", objname="imu")
    ET.SubElement(sensor, "gyro", name="imu_gyro", site="imu")
    ET.SubElement(sensor, "accelerometer", name="imu_accel", site="imu")
    return root, {"legs": legs, "spine": spine, "arms": arms, "joints": joints}


def stand_posture(joints) -> dict[str, float]:
    """Nominal posture: STAND_LEFT mirrored, plus hip/ankle roll for the stance width."""
    posture = {}
    hip_to_ankle = 0.82  # m, leg length at the nominal knee angle (see model_spec)
    roll = np.arcsin((S.STANCE_WIDTH / 2 - S.HIP_OFFSET_Y) / hip_to_ankle)
    for jt in joints:
        side, cls = jt.name.split("_", 1) if jt.name.startswith(("left", "right")) else (None, jt.name)
        left = {**S.STAND_LEFT, "hip_roll": roll, "ankle_roll": -roll}.get(cls, 0.0)
        posture[jt.name] = float(S.mirrored(cls, left, side or "left"))
    return posture


def standing_height(root: ET.Element, posture: dict[str, float]) -> float:
    """Pelvis height that puts the lowest sole exactly on z = 0, from MuJoCo's kinematics."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    data = mujoco.MjData(model)
    for name, angle in posture.items():
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = angle
    mujoco.mj_kinematics(model, data)
    return -min(data.site(f"{side}_sole").xpos[2] for side in ("left", "right"))


def add_keyframe(root: ET.Element, joints, posture: dict[str, float], height: float) -> None:
    qpos = [0.0, 0.0, height, 1.0, 0.0, 0.0, 0.0] + [posture[jt.name] for jt in joints]
    keyframe = ET.SubElement(root, "keyframe")
    ET.SubElement(keyframe, "key", name="stand", qpos=fmt(*qpos))


def build_scene() -> ET.Element:
    root = ET.Element("mujoco", model="nadia_like_scene")
    ET.SubElement(root, "include", file=ROBOT_FILE)
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "headlight", diffuse="0.6 0.6 0.6", ambient="0.3 0.3 0.3", specular="0 0 0")
    ET.SubElement(vis, "global", offwidth="1280", offheight="720")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", width="512", height="512",
                  rgb1="0.45 0.5 0.55", rgb2="0.35 0.4 0.45")
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="1 1", texuniform="true")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 0 4", dir="0 0 -1", directional="true")
    # The floor is a mocap body so the sim can move it (blind terrain drops) without recompiling.
    floor = ET.SubElement(world, "body", name="floor", mocap="true", pos="0 0 0")
    ET.SubElement(floor, "geom", name="floor", type="box", size="50 50 0.05", pos="0 0 -0.05",
                  material="grid", contype="1", conaffinity="1", friction="1.0 0.005 0.0001")
    return root


def robot_toml(spec: dict, posture: dict[str, float], height: float) -> str:
    def arr(names):
        return "[" + ", ".join(f'"{n}"' for n in names) + "]"

    lines = [
        "# Generated by tools/gen_model.py from tools/model_spec.py. Do not edit by hand.",
        'name = "nadia_like"', f'model = "{ROBOT_FILE}"', f'scene = "{SCENE_FILE}"',
        'base_body = "pelvis"', 'chest_body = "chest"', 'imu_site = "imu"',
        'stand_keyframe = "stand"', f"standing_base_height = {height:.6f}",
        f"spine_joints = {arr(j.name for j in spec['spine'])}", "",
    ]
    for side in ("left", "right"):
        names = [j.name for j in spec["legs"][side]]
        lines += [
            f"[legs.{side}]", f"joints = {arr(names)}", f'hip_pitch_joint = "{side}_hip_pitch"',
            f'knee_joint = "{side}_knee"', f'ankle_pitch_joint = "{side}_ankle_pitch"',
            f'foot_body = "{side}_foot"', f'sole_site = "{side}_sole"',
            f"corner_sites = {arr(f'{side}_sole_{c}' for c in CORNERS)}", "",
        ]
    for side in ("left", "right"):
        lines += [f"[arms.{side}]", f"joints = {arr(j.name for j in spec['arms'][side])}", ""]
    lines += ["[sole]", f"length = {S.SOLE_LENGTH}", f"width = {S.SOLE_WIDTH}",
              f"center_x = {S.SOLE_CENTER_X}", ""]
    for table, get in (("nominal_posture", lambda j: posture[j.name]),
                       ("torque_limits", lambda j: j.torque_limit),
                       ("velocity_limits", lambda j: j.velocity_limit)):
        lines.append(f"[{table}]")
        lines += [f"{j.name} = {get(j):.6g}" for j in spec["joints"]]
        lines.append("")
    return "\n".join(lines)


def to_text(root: ET.Element) -> str:
    ET.indent(root, space="  ")
    header = "<!-- Generated by tools/gen_model.py from tools/model_spec.py. Do not edit by hand. -->\n"
    return header + ET.tostring(root, encoding="unicode") + "\n"


def generate(out_dir: Path) -> list[Path]:
    root, spec = build_robot()
    posture = stand_posture(spec["joints"])
    height = standing_height(root, posture)
    add_keyframe(root, spec["joints"], posture, height)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = {
        ROBOT_FILE: to_text(root),
        SCENE_FILE: to_text(build_scene()),
        CONFIG_FILE: robot_toml(spec, posture, height),
    }
    for name, text in files.items():
        (out_dir / name).write_text(text)
    return [out_dir / name for name in files]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).resolve().parents[1] / "quickster_hil" / "models"
    parser.add_argument("--out", type=Path, default=default)
    for path in generate(parser.parse_args().out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
