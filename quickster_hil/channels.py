"""LCM channel names (contract: DESIGN §3) and the message type each carries."""

from __future__ import annotations

import lcmtypes

ROBOT_STATE = "ROBOT_STATE"
SIM_TRUTH = "SIM_TRUTH"
STATE_ESTIMATE = "STATE_ESTIMATE"
JOINT_COMMAND = "JOINT_COMMAND"
WALKING_COMMAND = "WALKING_COMMAND"
CONTROLLER_STATUS = "CONTROLLER_STATUS"
SIM_DISTURBANCE = "SIM_DISTURBANCE"
HEARTBEAT = "HEARTBEAT"
CONTROLLER_ARM = "CONTROLLER_ARM"

TYPES = {
    ROBOT_STATE: lcmtypes.robot_state_t,
    SIM_TRUTH: lcmtypes.sim_truth_t,
    STATE_ESTIMATE: lcmtypes.state_estimate_t,
    JOINT_COMMAND: lcmtypes.joint_command_t,
    WALKING_COMMAND: lcmtypes.walking_command_t,
    CONTROLLER_STATUS: lcmtypes.controller_status_t,
    SIM_DISTURBANCE: lcmtypes.sim_disturbance_t,
    HEARTBEAT: lcmtypes.heartbeat_t,
    CONTROLLER_ARM: lcmtypes.controller_arm_t,
}
ALL = tuple(TYPES)
