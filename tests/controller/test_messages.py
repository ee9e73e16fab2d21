"""controller/messages.py: the JOINT_COMMAND and CONTROLLER_STATUS messages the node builds encode
(quickster_hil.codec, as the bus does) to the bytes lcm-gen encodes for the same fields, on random
outputs and statuses with awkward values."""

from __future__ import annotations

import numpy as np
import pytest

import lcmtypes
from controller import messages
from controller.core import ControllerOutput
from controller.status import ControllerStatus
from quickster_hil.bus import ChannelStats
from quickster_hil.codec import codec_for
from quickster_hil.robot import load_robot

NAMES = load_robot().config.joint_names
N = len(NAMES)
SPECIAL = np.array([np.nan, np.inf, -np.inf, -0.0, 5e-324, 1e300, -1e-310])


def values(rng, size: int) -> np.ndarray:
    """Random float64 over many magnitudes, some of them NaN, ±inf, -0, subnormal or huge."""
    v = rng.normal(size=size) * 10.0 ** rng.integers(-6, 7, size=size)
    special = rng.random(size) < 0.15
    v[special] = rng.choice(SPECIAL, size=int(special.sum()))
    return v


def command(utime: int, state_utime: int, mode: int, tau_ff, q_des, qd_des, kp, kd) -> bytes:
    """What lcm-gen encodes for these JOINT_COMMAND fields (the reference)."""
    msg = lcmtypes.joint_command_t()
    msg.utime, msg.state_utime, msg.mode = utime, state_utime, mode
    msg.num_joints, msg.joint_name = N, list(NAMES)
    msg.tau_ff, msg.q_des, msg.qd_des = list(tau_ff), list(q_des), list(qd_des)
    msg.kp, msg.kd = list(kp), list(kd)
    return msg.encode()


def encoded(msg) -> bytes:
    return codec_for(type(msg)).encode(msg)


def test_core_hold_and_damping_commands_are_lcm_gen_bytes():
    encoder, rng, zeros = messages.CommandBuilder(NAMES), np.random.default_rng(0), np.zeros(N)
    torque, damping = lcmtypes.joint_command_t.MODE_TORQUE, lcmtypes.joint_command_t.MODE_DAMPING
    for k in range(200):
        utime, state_utime = int(rng.integers(0, 2 ** 62)), int(rng.integers(0, 2 ** 62))
        out = ControllerOutput(bool(k % 2), values(rng, N), values(rng, N), ControllerStatus())
        assert encoded(messages.joint_command(encoder, out, state_utime, utime)) == \
            command(utime, state_utime, damping if out.damping else torque, out.tau, zeros, zeros, zeros, out.kd)
        q_hold, kp, kd = values(rng, N), values(rng, N), values(rng, N)
        assert encoded(messages.hold_command(encoder, q_hold, kp, kd, state_utime, utime)) == \
            command(utime, state_utime, torque, zeros, q_hold, zeros, kp, kd)
        kd_safe = float(values(rng, 1)[0])
        assert encoded(messages.damping_command(encoder, kd_safe, state_utime, utime)) == \
            command(utime, state_utime, damping, zeros, zeros, zeros, zeros, [kd_safe] * N)


def status_message(s: ControllerStatus, tick_time_ms: float, bus_stats, core_faults: int = 0):
    """The CONTROLLER_STATUS fields of s (the reference mapping)."""
    msg = lcmtypes.controller_status_t()
    msg.utime, msg.tick = int(s.utime), int(s.tick)
    msg.state_source, msg.safety_state, msg.fsm_state = s.state_source, s.safety_state, s.fsm_state
    msg.message = s.message
    msg.support_side, msg.step_count = int(s.support_side), int(s.step_count)
    msg.time_in_state, msg.step_duration = float(s.time_in_state), float(s.step_duration)
    msg.alip_x, msg.alip_y, msg.alip_L_x, msg.alip_L_y = (float(v) for v in s.alip)
    msg.alip_predicted = [float(v) for v in s.alip_predicted]
    msg.pendulum_base_in_world = s.pendulum_base.tolist()
    msg.touchdown_desired_in_world = s.touchdown_desired.tolist()
    msg.swing_foot_desired_in_world = s.swing_desired.tolist()
    msg.leg_length_phase, msg.leg_length = s.leg_length_phase, float(s.leg_length)
    msg.leg_length_desired_accel = float(s.leg_length_accel)
    msg.cop_desired_in_world, msg.cop_measured_in_world = s.cop_desired.tolist(), s.cop_measured.tolist()
    msg.com_position_in_world, msg.com_velocity_in_world = s.com.tolist(), s.v_com.tolist()
    msg.velocity_command = s.velocity_command.tolist()
    msg.qp_status, msg.qp_iterations = int(s.qp_status), int(s.qp_iterations)
    msg.qp_solve_time_ms, msg.tick_time_ms = float(s.qp_solve_time_ms), float(tick_time_ms)
    msg.core_faults = core_faults
    names = sorted(bus_stats)
    msg.num_channels, msg.channel = len(names), names
    msg.received = [bus_stats[n].received for n in names]
    msg.decode_errors = [bus_stats[n].decode_errors for n in names]
    return msg


TEXTS = ("", "ok", "QP failed: primal infeasible", "safe_mode: hold: 16 ms of robot time", "ünïcødé ✓")


def random_status(rng) -> ControllerStatus:
    def text() -> str:
        return str(rng.choice(TEXTS))
    return ControllerStatus(
        utime=int(rng.integers(0, 2 ** 62)), tick=int(rng.integers(0, 2 ** 31)), state_source=text(),
        safety_state=text(), fsm_state=text(), support_side=int(rng.integers(-1, 3)),
        step_count=int(rng.integers(0, 10 ** 6)), time_in_state=float(values(rng, 1)[0]),
        step_duration=float(values(rng, 1)[0]), alip=values(rng, 4), alip_predicted=values(rng, 4),
        pendulum_base=values(rng, 3), touchdown_desired=values(rng, 3), swing_desired=values(rng, 3),
        leg_length_phase=text(), leg_length=float(values(rng, 1)[0]), leg_length_accel=float(values(rng, 1)[0]),
        cop_desired=values(rng, 3), cop_measured=values(rng, 3), com=values(rng, 3), v_com=values(rng, 3),
        velocity_command=values(rng, 3), qp_status=int(rng.integers(0, 4)), qp_iterations=int(rng.integers(0, 100)),
        qp_solve_time_ms=float(values(rng, 1)[0]), message=text())


def random_stats(rng) -> dict[str, ChannelStats]:
    channels = ["STATE_ESTIMATE", "SIM_TRUTH", "ROBOT_STATE", "WALKING_COMMAND", "CONTROLLER_ARM", "X"]
    chosen = rng.choice(channels, size=rng.integers(0, len(channels) + 1), replace=False)
    out = {}
    for c in chosen:
        out[str(c)] = ChannelStats(int(rng.integers(0, 2 ** 31)))
        out[str(c)].rejected["crc"] = int(rng.integers(0, 100))
    return out


def test_status_is_the_lcm_gen_bytes_of_its_fields():
    rng = np.random.default_rng(1)
    stats = random_stats(rng)
    for k in range(300):
        if k % 4 == 0:  # the channels change now and then, as channels are first heard of
            stats = random_stats(rng)
        s, tick_time_ms, faults = random_status(rng), float(values(rng, 1)[0]), int(rng.integers(0, 99))
        assert encoded(messages.status_message(s, tick_time_ms, stats, faults)) == \
            status_message(s, tick_time_ms, stats, faults).encode()


def test_a_default_and_a_safe_mode_status_are_lcm_gen_bytes():
    for s in (ControllerStatus(), messages.safe_mode_status(123, 4, "truth", "hold", "stale")):
        assert encoded(messages.status_message(s, 0.25, {})) == status_message(s, 0.25, {}).encode()


def encoded_or_raised(encode) -> bytes | None:
    """encode(), or None if it raises."""
    try:
        return encode()
    except Exception:  # noqa: BLE001 - whether it raises is what is compared
        return None


@pytest.mark.parametrize("field, size", [("alip", 3), ("alip", 5), ("alip_predicted", 3), ("alip_predicted", 5),
                                         ("com", 2), ("com", 4), ("velocity_command", 4)])
def test_a_vector_of_another_size_is_cut_or_raises_as_with_lcm_gen(field, size):
    s = ControllerStatus()
    setattr(s, field, np.arange(size, dtype=float))
    expected = encoded_or_raised(lambda: status_message(s, 0.0, {}).encode())
    assert encoded_or_raised(lambda: encoded(messages.status_message(s, 0.0, {}))) == expected
