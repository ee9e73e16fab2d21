"""Every Rerun entity path and the timeline the recorder writes, in one place (STYLE: Recordings).

Anything that logs to, reads back, or lays out a quickster-hil recording uses these names.
Paths for per-joint, per-state or per-channel series are built by the functions below.
"""

from __future__ import annotations

import rerun as rr

APPLICATION_ID = "quickster_hil"
TIMELINE = "sim_time"  # duration timeline, from each message's utime

# ---- 3D scene (world frame, z up) ------------------------------------------------------------
WORLD = "/world"
FLOOR = "/world/floor"
ROBOT = "/world/robot"
ROBOT_VARIANTS = ("estimate", "truth")  # posed from STATE_ESTIMATE / SIM_TRUTH
SHAPE_KINDS = ("boxes", "capsules", "spheres")
COM_TRUTH = "/world/com/truth"
COM_CONTROLLER = "/world/com/controller"
COP_DESIRED = "/world/cop/desired"
COP_MEASURED = "/world/cop/measured"
PENDULUM_BASE = "/world/pendulum_base"
CONTACT_FORCES = "/world/contact_forces"
FOOTSTEP_TARGET = "/world/footsteps/target"  # current desired touchdown (moves during swing)
FOOTSTEPS_PLANNED = "/world/footsteps/planned"  # desired touchdown at each landing
FOOTSTEPS_ACTUAL = "/world/footsteps/actual"  # sole pose at each landing
SWING_TARGET = "/world/swing/target"
DISTURBANCE = "/world/disturbance"

# ---- time series ------------------------------------------------------------------------------
PLOTS = "/plots"
VELOCITY = "/plots/velocity"  # /{vx,vy,yaw_rate}/{source}
VELOCITY_AXES = ("vx", "vy", "yaw_rate")
VELOCITY_SOURCES = ("commanded", "walking_command", "estimated", "true")
ALIP = "/plots/alip"  # /{x,y,L_x,L_y}/{current,predicted}
ALIP_AXES = ("x", "y", "L_x", "L_y")
LEG_LENGTH = "/plots/leg_length"
GAIT = "/plots/gait"
QP = "/plots/qp"
TIMING = "/plots/timing"
COP = "/plots/cop"
COM = "/plots/com"
BASE = "/plots/base"
CONTACT = "/plots/contact"
IMU = "/plots/imu"
ESTIMATOR = "/plots/estimator"
DISTURBANCE_PLOT = "/plots/disturbance"
JOINTS = "/joints"  # /{quantity}/{limb}: one named line per joint
JOINT_QUANTITIES = ("q", "qd", "tau_measured", "tau_command")

# ---- discrete state (StateChange lanes) and events (TextLog) ----------------------------------
STATES = "/states"
STATE_FSM = "/states/fsm"
STATE_SAFETY = "/states/safety"
STATE_SUPPORT = "/states/support"
STATE_LEG_PHASE = "/states/leg_length_phase"
STATE_COMMAND_MODE = "/states/command_mode"
STATE_ESTIMATOR = "/states/estimator"
EVENTS = "/events"
EVENT_GAIT = "/events/gait"
EVENT_SAFETY = "/events/safety"
EVENT_HEARTBEAT = "/events/heartbeat"
EVENT_BUS = "/events/bus"
EVENT_DISTURBANCE = "/events/disturbance"
EVENT_FALL = "/events/fall"
EVENT_COMMAND = "/events/command"
EVENT_ESTIMATOR = "/events/estimator"

# ---- bus accounting and documents -------------------------------------------------------------
BUS = "/bus"
BUS_COUNT = "/bus/count"  # /{CHANNEL}
BUS_DECODE_ERRORS = "/bus/decode_errors"  # /{CHANNEL}
BUS_REJECTED = "/bus/rejected"  # /{CHANNEL}/{REASON}: messages counted, not drawn
BUS_UNKNOWN = "/bus/unknown"  # /{CHANNEL}: channels not in quickster_hil.channels
BUS_REPORTED = "/bus/reported"  # /{received,decode_errors}/{process}, from HEARTBEAT
CONFIG = "/config"


def part(name: str) -> str:
    """One entity-path part from free text (channel, joint or state names)."""
    return rr.escape_entity_path_part(name)


def robot_shapes(variant: str, kind: str) -> str:
    return f"{ROBOT}/{variant}/{kind}"


def robot_base(variant: str) -> str:
    return f"{ROBOT}/{variant}/base"


def velocity(axis: str, source: str) -> str:
    return f"{VELOCITY}/{axis}/{source}"


def alip(axis: str, which: str) -> str:
    return f"{ALIP}/{axis}/{which}"


def joint(quantity: str, limb: str) -> str:
    """The joints of one limb (left_leg, spine, right_arm...): one named line per joint."""
    return f"{JOINTS}/{quantity}/{limb}"


def channel_count(channel: str) -> str:
    """One row per message received on `channel` (value: running count). Checks "no loss"."""
    return f"{BUS_COUNT}/{part(channel)}"


def channel_decode_errors(channel: str) -> str:
    return f"{BUS_DECODE_ERRORS}/{part(channel)}"


def channel_rejected(channel: str, reason: str) -> str:
    return f"{BUS_REJECTED}/{part(channel)}/{part(reason)}"


def unknown_channel_count(channel: str) -> str:
    return f"{BUS_UNKNOWN}/{part(channel)}"


def reported(what: str, process: str) -> str:
    """Per-channel counts a process reports in its HEARTBEAT (what = received | decode_errors),
    one named line per channel."""
    return f"{BUS_REPORTED}/{what}/{part(process)}"


def config_document(name: str) -> str:
    return f"{CONFIG}/{part(name)}"
