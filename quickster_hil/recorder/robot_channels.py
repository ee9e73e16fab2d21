"""Handlers for the robot-side channels: ROBOT_STATE, SIM_TRUTH, STATE_ESTIMATE, JOINT_COMMAND.

Each handler gets the shared Context, a decoded message and its recording time [us]; scalars
go to the batched series, 3D is drawn at most at the pose rate.
"""

from __future__ import annotations

import math

from quickster_hil import channels
from quickster_hil.recorder import paths as P
from quickster_hil.recorder.context import Context
from quickster_hil.recorder.events import ERROR, INFO, WARN
from quickster_hil.recorder.quantities import heading_velocity
from quickster_hil.recorder.series import Series

XYZ = ("x", "y", "z")
WRENCH_AXES = ("fx", "fy", "fz", "tx", "ty", "tz")
IMU_SERIES = [Series(f"{P.IMU}/gyro", (0, 1, 2), XYZ), Series(f"{P.IMU}/accel", (3, 4, 5), XYZ)]
WRENCH_SERIES = [Series(f"{P.CONTACT}/wrench_in_sole/left", tuple(range(6)), WRENCH_AXES),
                 Series(f"{P.CONTACT}/wrench_in_sole/right", tuple(range(6, 12)), WRENCH_AXES),
                 Series(f"{P.CONTACT}/fz/left", (2,), ("left",)), Series(f"{P.CONTACT}/fz/right", (8,), ("right",))]
VELOCITY_COLORS = {"commanded": (220, 220, 220), "walking_command": (140, 140, 255),
                   "estimated": (255, 140, 0), "true": (60, 200, 80)}


def velocity_paths(source: str) -> tuple[str, ...]:
    return tuple(P.velocity(axis, source) for axis in P.VELOCITY_AXES)


def add_velocity(ctx: Context, source: str, utime: int, values) -> None:
    color = VELOCITY_COLORS[source]
    ctx.series.add(("velocity", source), velocity_paths(source), utime, values, colors=[color] * 3)


TRUTH_PATHS = (f"{P.BASE}/height/true", f"{P.COM}/height/true", f"{P.CONTACT}/truth/left",
               f"{P.CONTACT}/truth/right", f"{P.DISTURBANCE_PLOT}/force")
ESTIMATE_PATHS = (f"{P.BASE}/height/estimated", f"{P.ESTIMATOR}/valid",
                  f"{P.ESTIMATOR}/contact_probability/left", f"{P.ESTIMATOR}/contact_probability/right",
                  f"{P.ESTIMATOR}/contact/left", f"{P.ESTIMATOR}/contact/right", f"{P.TIMING}/estimator_tick_ms")
ESTIMATE_ERROR_PATHS = (f"{P.ESTIMATOR}/error/position", f"{P.ESTIMATOR}/error/velocity")
COMMAND_PATHS = (f"{P.TIMING}/command_latency_ms",)


def add_joints(ctx: Context, quantity: str, utime: int, joint_names, values) -> None:
    if joint_names:
        names = tuple(joint_names)
        ctx.series.group((quantity, names), lambda: ctx.joint_series(quantity, names)).add(utime, values)


def on_robot_state(ctx: Context, msg, utime: int) -> None:
    for quantity, values in (("q", msg.q), ("qd", msg.qd), ("tau_measured", msg.tau_measured)):
        add_joints(ctx, quantity, utime, msg.joint_name, values)
    ctx.series.group("imu", lambda: IMU_SERIES).add(utime, (*msg.imu_gyro, *msg.imu_accel))
    ctx.series.group("wrench", lambda: WRENCH_SERIES).add(utime, (*msg.wrench_left_in_sole, *msg.wrench_right_in_sole))
    if ctx.pose_decimator.due(channels.ROBOT_STATE, utime):
        ctx.scene.log_contact_forces(utime, msg.wrench_left_in_sole, msg.wrench_right_in_sole)


def _norm(values) -> float:
    return math.sqrt(sum(v * v for v in values))


def on_sim_truth(ctx: Context, msg, utime: int) -> None:
    add_velocity(ctx, "true", utime, heading_velocity(msg.base_quat_wxyz, msg.base_velocity_in_world,
                                                      msg.base_angular_velocity_in_base))
    height = msg.base_position_in_world[2] - msg.terrain_height_offset
    force = _norm(msg.disturbance_force_in_world)
    ctx.series.add("truth", TRUTH_PATHS, utime, (height, msg.com_position_in_world[2] - msg.terrain_height_offset,
                                                 float(msg.foot_contact[0]), float(msg.foot_contact[1]), force))
    _estimate_error(ctx, msg, ctx.latest.get(channels.STATE_ESTIMATE), utime)
    if ctx.fall.update(height):
        ctx.events.text(P.EVENT_FALL, utime, f"fall: base {height:.2f} m above the floor "
                                             f"(< {ctx.fall.threshold:.2f} m)", ERROR)
    pushing = "pushed" if force > 0 else "free"
    if ctx.events.state(f"{P.STATES}/disturbance", utime, pushing) and pushing == "pushed":
        ctx.events.text(P.EVENT_DISTURBANCE, utime, f"disturbance active on "
                                                    f"{msg.disturbance_body or 'base'}: {force:.0f} N", WARN)
    if ctx.pose_decimator.due(channels.SIM_TRUTH, utime):
        ctx.scene.log_robot("truth", utime, msg.base_position_in_world, msg.base_quat_wxyz, msg.joint_name, msg.q)
        ctx.scene.log_point(P.COM_TRUTH, utime, msg.com_position_in_world, (60, 200, 80), 0.03, "CoM true")
        ctx.scene.log_disturbance(utime, msg.base_position_in_world, msg.disturbance_force_in_world)


def on_state_estimate(ctx: Context, msg, utime: int) -> None:
    add_velocity(ctx, "estimated", utime, heading_velocity(msg.base_quat_wxyz, msg.base_velocity_in_world,
                                                           msg.base_angular_velocity_in_base))
    ctx.series.add("estimate", ESTIMATE_PATHS, utime, (
        msg.base_position_in_world[2], float(msg.valid), *msg.contact_probability,
        float(msg.foot_contact[0]), float(msg.foot_contact[1]), msg.tick_time_ms))
    if msg.num_states:
        names = tuple(msg.state_name)
        ctx.series.add_named(("covariance", names), f"{P.ESTIMATOR}/covariance", names, utime, msg.covariance_diagonal)
    if msg.num_innovations:
        labels = tuple(str(i) for i in range(msg.num_innovations))
        ctx.series.add_named(("innovation", labels), f"{P.ESTIMATOR}/innovation", labels, utime, msg.innovation)
    _estimate_error(ctx, ctx.latest.get(channels.SIM_TRUTH), msg, utime)
    status = "valid" if msg.valid else f"invalid: {msg.status}"
    if ctx.events.state(P.STATE_ESTIMATOR, utime, status) is not None:
        ctx.events.text(P.EVENT_ESTIMATOR, utime, f"estimator {status}", INFO if msg.valid else WARN)
    if ctx.pose_decimator.due(channels.STATE_ESTIMATE, utime):
        ctx.scene.log_robot("estimate", utime, msg.base_position_in_world, msg.base_quat_wxyz, msg.joint_name, msg.q)


def _estimate_error(ctx: Context, truth, estimate, utime: int) -> None:
    """|p_true − p_est| [m] and |v_true − v_est| [m/s] of one tick, drawn once, when the second of
    its SIM_TRUTH and STATE_ESTIMATE arrives: two processes publish them, so two listeners (the
    recorder, lcm-logger) may see them in either order, and both orders give the same rows."""
    if truth is None or estimate is None or truth.utime != estimate.utime or utime <= ctx.last_error_utime:
        return
    ctx.last_error_utime = utime
    dp = [a - b for a, b in zip(truth.base_position_in_world, estimate.base_position_in_world)]
    dv = [a - b for a, b in zip(truth.base_velocity_in_world, estimate.base_velocity_in_world)]
    ctx.series.add("estimate_error", ESTIMATE_ERROR_PATHS, utime, (_norm(dp), _norm(dv)))


def on_joint_command(ctx: Context, msg, utime: int) -> None:
    add_joints(ctx, "tau_command", utime, msg.joint_name, msg.tau_ff)
    ctx.series.add("command", COMMAND_PATHS, utime, ((msg.utime - msg.state_utime) * 1e-3,))
    mode = {msg.MODE_TORQUE: "torque", msg.MODE_DAMPING: "damping"}.get(msg.mode, f"mode {msg.mode}")
    if ctx.events.state(P.STATE_COMMAND_MODE, utime, mode) is not None:
        ctx.events.text(P.EVENT_SAFETY, utime, f"joint command mode: {mode}", WARN if mode != "torque" else INFO)
