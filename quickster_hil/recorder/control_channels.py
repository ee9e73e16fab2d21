"""Handlers for CONTROLLER_STATUS, WALKING_COMMAND, SIM_DISTURBANCE and HEARTBEAT.

Every CONTROLLER_STATUS field is recorded even while the controller leaves it at zero.
"""

from __future__ import annotations

from quickster_hil import channels
from quickster_hil.recorder import paths as P
from quickster_hil.recorder.context import Context
from quickster_hil.recorder.events import INFO, WARN
from quickster_hil.recorder.quantities import landed_side, push_direction_deg, support_name
from quickster_hil.recorder.robot_channels import add_velocity
from quickster_hil.recorder.scene import usable_quaternion
from quickster_hil.recorder.series import Series

ALIP_PATHS = tuple(P.alip(a, which) for which in ("current", "predicted") for a in P.ALIP_AXES)
STATUS_PATHS = (
    f"{P.LEG_LENGTH}/length", f"{P.LEG_LENGTH}/desired_accel",
    f"{P.GAIT}/step_count", f"{P.GAIT}/time_in_state", f"{P.GAIT}/step_duration", f"{P.GAIT}/support_side",
    f"{P.QP}/status", f"{P.QP}/iterations", f"{P.QP}/solve_time_ms",
    f"{P.TIMING}/controller_tick_ms", f"{P.TIMING}/qp_solve_ms",
    f"{P.COP}/desired/x", f"{P.COP}/desired/y", f"{P.COP}/measured/x", f"{P.COP}/measured/y",
    f"{P.COM}/height/controller", f"{P.COM}/velocity/x", f"{P.COM}/velocity/y", f"{P.COM}/velocity/z",
    f"{P.GAIT}/tick",
)
STATUS_POINTS = (  # (path, field, colour, radius, label)
    (P.COM_CONTROLLER, "com_position_in_world", (255, 140, 0), 0.03, "CoM"),
    (P.COP_DESIRED, "cop_desired_in_world", (255, 255, 255), 0.015, "CoP desired"),
    (P.COP_MEASURED, "cop_measured_in_world", (255, 0, 200), 0.015, "CoP measured"),
    (P.PENDULUM_BASE, "pendulum_base_in_world", (0, 200, 255), 0.02, None),
    (P.FOOTSTEP_TARGET, "touchdown_desired_in_world", (255, 220, 0), 0.03, "touchdown"),
    (P.SWING_TARGET, "swing_foot_desired_in_world", (0, 255, 255), 0.02, None),
)


def on_controller_status(ctx: Context, msg, utime: int) -> None:
    add_velocity(ctx, "commanded", utime, msg.velocity_command)
    ctx.series.add("alip", ALIP_PATHS, utime, (msg.alip_x, msg.alip_y, msg.alip_L_x, msg.alip_L_y,
                                               *msg.alip_predicted))
    ctx.series.add("status", STATUS_PATHS, utime, (
        msg.leg_length, msg.leg_length_desired_accel,
        msg.step_count, msg.time_in_state, msg.step_duration, msg.support_side,
        msg.qp_status, msg.qp_iterations, msg.qp_solve_time_ms, msg.tick_time_ms, msg.qp_solve_time_ms,
        msg.cop_desired_in_world[0], msg.cop_desired_in_world[1],
        msg.cop_measured_in_world[0], msg.cop_measured_in_world[1], msg.com_position_in_world[2],
        *msg.com_velocity_in_world, msg.tick))
    _status_lanes(ctx, msg, utime)
    _support_change(ctx, msg, utime)
    _reported_errors(ctx, msg, utime)
    if ctx.pose_decimator.due(channels.CONTROLLER_STATUS, utime):
        for path, field, color, radius, label in STATUS_POINTS:
            ctx.scene.log_point(path, utime, getattr(msg, field), color, radius, label)
    ctx.previous_touchdown_target = tuple(msg.touchdown_desired_in_world)


def _status_lanes(ctx: Context, msg, utime: int) -> None:
    events = ctx.events
    if (before := events.state(P.STATE_FSM, utime, msg.fsm_state)) is not None:
        events.text(P.EVENT_GAIT, utime, f"fsm: {before or '-'} -> {msg.fsm_state}")
    if (before := events.state(P.STATE_SAFETY, utime, msg.safety_state)) is not None:
        level = INFO if msg.safety_state in ("armed", "disarmed") else WARN
        events.text(P.EVENT_SAFETY, utime, f"safety: {before or '-'} -> {msg.safety_state}", level)
    events.state(P.STATE_LEG_PHASE, utime, msg.leg_length_phase)
    if (before := events.state(f"{P.STATES}/state_source", utime, msg.state_source)) is not None:
        events.text(P.EVENT_GAIT, utime, f"controller state source: {msg.state_source}")
    if (before := events.state(P.STATE_SUPPORT, utime, support_name(msg.support_side))) is not None:
        events.text(P.EVENT_GAIT, utime, f"support: {before or '-'} -> {support_name(msg.support_side)}"
                                         f" (step {msg.step_count})")


def _support_change(ctx: Context, msg, utime: int) -> None:
    """Record the planned and the achieved footstep when a swing foot lands."""
    previous, ctx.support_side = ctx.support_side, msg.support_side
    side = landed_side(previous, msg.support_side) if previous is not None else None
    if side is None:
        return
    if ctx.previous_touchdown_target is not None and any(ctx.previous_touchdown_target):
        ctx.footsteps_planned.append(ctx.previous_touchdown_target)
    source = ctx.latest.get(channels.SIM_TRUTH) or ctx.latest.get(channels.STATE_ESTIMATE)
    if source is not None and usable_quaternion(source.base_quat_wxyz):
        kin = ctx.scene.kin
        kin.update(source.base_position_in_world, source.base_quat_wxyz, source.joint_name, source.q)
        ctx.footsteps_actual.append((side, kin.sole_pose(side).copy()))
    ctx.scene.log_footsteps(utime, ctx.footsteps_planned, ctx.footsteps_actual)


def _reported_errors(ctx: Context, msg, utime: int) -> None:
    """A line of text whenever the controller's own count of dropped messages grows."""
    total = sum(msg.decode_errors)
    key = f"{P.STATES}/controller_decode_errors"
    if total and ctx.events.state(key, utime, str(total)) is not None:
        detail = ", ".join(f"{c}: {n}" for c, n in zip(msg.channel, msg.decode_errors) if n)
        ctx.events.text(P.EVENT_BUS, utime, f"controller dropped malformed messages ({detail})", WARN)


def on_walking_command(ctx: Context, msg, utime: int) -> None:
    add_velocity(ctx, "walking_command", utime, (msg.vx, msg.vy, msg.yaw_rate))
    what = (f"walk vx={msg.vx:.2f} m/s vy={msg.vy:.2f} m/s yaw_rate={msg.yaw_rate:.2f} rad/s"
            if msg.walk else "stop and stand")
    ctx.events.text(P.EVENT_COMMAND, utime, f"walking command: {what}")


def on_controller_arm(ctx: Context, msg, utime: int) -> None:
    action = {msg.ACTION_ARM: "arm", msg.ACTION_DISARM: "disarm"}.get(msg.action, f"action {msg.action}")
    ctx.events.text(P.EVENT_SAFETY, utime, f"{action} request from {msg.requester or 'unnamed'}", WARN)


def on_sim_disturbance(ctx: Context, msg, utime: int) -> None:
    if msg.kind == msg.KIND_TERRAIN:
        ctx.events.text(P.EVENT_DISTURBANCE, utime, f"terrain: floor height {msg.terrain_height:.3f} m", WARN)
        return
    force = sum(f * f for f in msg.force_in_world) ** 0.5
    ctx.events.text(P.EVENT_DISTURBANCE, utime,
                    f"push: {force:.0f} N toward {push_direction_deg(msg.force_in_world):.0f} deg for "
                    f"{msg.duration:.2f} s on {msg.body or 'base'}", WARN)


def on_heartbeat(ctx: Context, msg, utime: int) -> None:
    names, n = tuple(msg.channel), msg.num_channels
    if n:
        series = [Series(P.reported("received", msg.process), tuple(range(n)), names),
                  Series(P.reported("decode_errors", msg.process), tuple(range(n, 2 * n)), names)]
        group = ctx.series.group(("heartbeat", msg.process, names), lambda: series)
        group.add(utime, (*msg.received, *msg.decode_errors))
    before = ctx.events.state(f"{P.STATES}/process/{P.part(msg.process)}", utime, msg.status)
    if before is not None:
        level = INFO if msg.status in ("ok", "waiting", "exiting") else WARN
        change = f"{before} -> {msg.status}" if before else f"up (pid {msg.pid}): {msg.status}"
        ctx.events.text(P.EVENT_HEARTBEAT, utime, f"{msg.process}: {change}", level)
