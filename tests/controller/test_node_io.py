"""The controller node's message path over an in-process LCM bus (memq://): states come in through
the compiled codecs (quickster_hil.codec) and the stream gates, commands and statuses go out sealed
as the bytes lcm-gen encodes; a fault in the core, a second publisher and a restarted robot clock
each end in damping, never in an exception."""

from __future__ import annotations

import time

import numpy as np
import pytest

import lcmtypes
from controller.config import ControllerConfig
from controller.node import ControllerNode
from controller.safety import SafetyState
from quickster_hil import channels, integrity
from quickster_hil.bus import Bus
from quickster_hil.model import load_model, neutral_standing


@pytest.fixture(scope="module")
def robot():
    return load_model()


@pytest.fixture
def bus():
    bus = Bus(url="memq://", log_errors=False)
    yield bus
    bus.close()  # drops the LCM instance, whose subscriptions hold the node


def truth(robot, utime: int) -> lcmtypes.sim_truth_t:
    """The robot standing still in its stand keyframe, feet on the ground."""
    q, _ = neutral_standing(robot)
    msg = lcmtypes.sim_truth_t()
    msg.utime = utime
    msg.base_position_in_world, msg.base_quat_wxyz = q[:3].tolist(), [q[6], q[3], q[4], q[5]]
    msg.num_joints, msg.joint_name = robot.num_joints, list(robot.joint_names)
    msg.q, msg.qd = q[7:].tolist(), [0.0] * robot.num_joints
    msg.foot_contact, msg.foot_position_in_world = [True, True], [[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]]
    return msg


def robot_state(robot, utime: int) -> lcmtypes.robot_state_t:
    q, _ = neutral_standing(robot)
    msg = lcmtypes.robot_state_t()
    msg.utime, msg.num_joints, msg.joint_name = utime, robot.num_joints, list(robot.joint_names)
    msg.q, msg.qd, msg.tau_measured = q[7:].tolist(), [0.0] * robot.num_joints, [0.0] * robot.num_joints
    msg.imu_quat_wxyz, msg.imu_gyro, msg.imu_accel = [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0, 0.0, 9.81]
    return msg


def fields(msg) -> dict:
    def plain(v):
        return [plain(x) for x in v] if isinstance(v, (list, tuple)) else v
    return {name: plain(getattr(msg, name)) for name in msg.__slots__}


def without_seal(msg) -> dict:
    """The fields a sender sets (not publisher_id, seq and crc32, which the bus fills in)."""
    return {k: v for k, v in fields(msg).items() if k not in ("publisher_id", "seq", "crc32")}


@pytest.fixture
def generated_decodes(monkeypatch) -> dict[str, int]:
    """How often the generated decoders of the two state types run, by type name (patch before
    the node subscribes: the bus takes its decoder then)."""
    calls = {"state_estimate_t": 0, "sim_truth_t": 0}
    for msg_type in (lcmtypes.state_estimate_t, lcmtypes.sim_truth_t):
        def counted(data, decode=msg_type.decode, name=msg_type.__name__):
            calls[name] += 1
            return decode(data)
        monkeypatch.setattr(msg_type, "decode", staticmethod(counted))
    return calls


def capture(bus: Bus, *names: str) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {name: [] for name in names}
    for name in names:
        bus.lc.subscribe(name, lambda channel, data: out[channel].append(data))
    return out


def test_the_node_reads_states_with_the_fast_decoders_and_sends_lcm_gen_bytes(robot, bus, generated_decodes):
    config = ControllerConfig()
    node = ControllerNode(bus, robot, config, "truth")
    node.auto_arm = False
    out = capture(bus, channels.JOINT_COMMAND, channels.CONTROLLER_STATUS)
    state, rs = truth(robot, 10_000), robot_state(robot, 10_000)
    bus.publish(channels.ROBOT_STATE, rs)
    bus.publish(channels.SIM_TRUTH, state)
    bus.drain()
    assert generated_decodes["sim_truth_t"] <= 1 and bus.stats[channels.SIM_TRUTH].received == 1
    assert without_seal(node.inputs.heard.pending) == without_seal(lcmtypes.sim_truth_t.decode(state.encode()))
    node.safety.arm(time.monotonic(), "test")
    node.cycle()  # runs the core on the state
    bus.drain()
    command, status = out[channels.JOINT_COMMAND], out[channels.CONTROLLER_STATUS]
    assert len(command) == 1 and len(status) == 1
    msg = lcmtypes.joint_command_t.decode(command[0])
    assert msg.encode() == command[0]  # lcm-gen's own bytes for these fields, sealed
    assert integrity.check(command[0], msg._get_packed_fingerprint()) == ""
    assert (msg.publisher_id, msg.seq) == (bus.publisher_id, 1)
    assert (msg.utime, msg.state_utime, msg.mode, tuple(msg.joint_name)) == \
        (10_000, 10_000, msg.MODE_TORQUE, robot.joint_names)
    assert np.isfinite(msg.tau_ff).all() and not any(msg.q_des + msg.qd_des + msg.kp)
    report = lcmtypes.controller_status_t.decode(status[0])
    assert report.encode() == status[0] and report.utime == 10_000 and report.safety_state == "armed"
    assert report.channel == sorted(bus.stats) and report.received[report.channel.index(channels.SIM_TRUTH)] == 1

    bus.publish(channels.SIM_TRUTH, state)  # the same state again (start-up): the same command again
    bus.drain()
    node.cycle()
    bus.drain()
    assert len(command) == 2 and without_seal(lcmtypes.joint_command_t.decode(command[1])) == without_seal(msg)

    bus.publish(channels.ROBOT_STATE, robot_state(robot, 30_000))  # 20 ms without a new state: hold
    bus.drain()
    node.cycle()
    bus.drain()
    assert node.safety.state is SafetyState.HOLD
    hold = lcmtypes.joint_command_t.decode(command[-1])
    assert hold.encode() == command[-1] and hold.state_utime == 30_000 and hold.mode == hold.MODE_TORQUE
    assert list(hold.q_des) == rs.q and np.allclose(hold.kp, node.hold_kp) and np.allclose(hold.kd, node.hold_kd)
    assert lcmtypes.controller_status_t.decode(status[-1]).safety_state == "hold"

    node.publish_damping()
    bus.drain()
    damping = lcmtypes.joint_command_t.decode(command[-1])
    assert damping.encode() == command[-1] and damping.mode == damping.MODE_DAMPING
    assert set(damping.kd) == {config.fallback.damping_kd} and damping.state_utime == 30_000


def estimate(robot, utime: int) -> lcmtypes.state_estimate_t:
    """The standing state as the estimator sends it, with its 12 filter states and innovations."""
    t = truth(robot, utime)
    msg = lcmtypes.state_estimate_t()
    for name in ("utime", "base_position_in_world", "base_quat_wxyz", "base_velocity_in_world",
                 "base_angular_velocity_in_base", "num_joints", "joint_name", "q", "qd", "foot_contact",
                 "foot_position_in_world"):
        setattr(msg, name, getattr(t, name))
    msg.valid, msg.status, msg.contact_probability = True, "ok", [1.0, 1.0]
    msg.num_states, msg.state_name, msg.covariance_diagonal = 12, [f"x{i}" for i in range(12)], [1e-4] * 12
    msg.num_innovations, msg.innovation = 12, [0.0] * 12
    return msg


def test_in_estimate_mode_both_state_channels_use_the_fast_decoders(robot, bus, generated_decodes):
    node = ControllerNode(bus, robot, ControllerConfig(), "estimate")
    for utime in (1000, 2000, 3000):
        bus.publish(channels.STATE_ESTIMATE, estimate(robot, utime))
        bus.publish(channels.SIM_TRUTH, truth(robot, utime))
        bus.drain()
    # at most the first of each through the generated decoder (the fast path learns its layout)
    assert generated_decodes["state_estimate_t"] <= 1 and generated_decodes["sim_truth_t"] <= 1
    assert {ch: (bus.stats[ch].received, bus.stats[ch].decode_errors)
            for ch in (channels.STATE_ESTIMATE, channels.SIM_TRUTH)} == \
        {channels.STATE_ESTIMATE: (3, 0), channels.SIM_TRUTH: (3, 0)}
    expected = without_seal(lcmtypes.state_estimate_t.decode(estimate(robot, 3000).encode()))
    assert without_seal(node.inputs.heard.pending) == expected and node.inputs.heard.sim_seen


def armed_truth_node(robot, bus) -> ControllerNode:
    node = ControllerNode(bus, robot, ControllerConfig(), "truth")
    node.auto_arm = False
    bus.publish(channels.ROBOT_STATE, robot_state(robot, 10_000))
    bus.publish(channels.SIM_TRUTH, truth(robot, 10_000))
    bus.drain()
    node.safety.arm(time.monotonic(), "test")
    node.cycle()
    bus.drain()
    return node


def step(bus, node, robot, utime: int, sender: Bus | None = None) -> None:
    """One tick of the robot: its ROBOT_STATE and SIM_TRUTH, then a node cycle."""
    (sender or bus).publish(channels.ROBOT_STATE, robot_state(robot, utime))
    (sender or bus).publish(channels.SIM_TRUTH, truth(robot, utime))
    bus.drain()
    node.cycle()
    bus.drain()


def test_a_fault_in_the_core_damps_that_tick_and_a_fresh_core_takes_the_next(robot, bus):
    node = armed_truth_node(robot, bus)
    out = capture(bus, channels.JOINT_COMMAND, channels.CONTROLLER_STATUS)

    def broken(*_args):
        raise ZeroDivisionError("a bug in the core")
    old_core = node.core
    old_core.step = broken
    step(bus, node, robot, 11_000)
    damping = lcmtypes.joint_command_t.decode(out[channels.JOINT_COMMAND][-1])
    assert damping.state_utime == 11_000 and damping.mode == damping.MODE_DAMPING
    assert node.safety.state is SafetyState.DAMPING and node.safety.reason.startswith("core fault #1: ZeroDivision")
    assert node.fault_log.count == 1 and node.core is None
    step(bus, node, robot, 12_000)  # the next state: control again, with a fresh core
    assert node.safety.state is SafetyState.ARMED and node.core is not None and node.core is not old_core
    command = lcmtypes.joint_command_t.decode(out[channels.JOINT_COMMAND][-1])
    assert command.state_utime == 12_000 and command.mode == command.MODE_TORQUE
    status = lcmtypes.controller_status_t.decode(out[channels.CONTROLLER_STATUS][-1])
    assert status.core_faults == 1 and status.safety_state == "armed"


def test_a_second_publisher_of_the_state_latches_damping_and_is_named(robot, bus):
    node = armed_truth_node(robot, bus)
    intruder = Bus(url="memq://", lc=bus.lc)  # another process on the same bus: its own publisher id
    for k in range(5):
        step(bus, node, robot, 11_000 + 1000 * k)
        intruder.publish(channels.SIM_TRUTH, truth(robot, 500 + 1000 * k))  # a second clock
        bus.drain()
        node.cycle()
    assert node.safety.state is SafetyState.DAMPING and node.safety.latched
    assert node.safety.reason.startswith("second publisher on SIM_TRUTH: pid ")
    assert f"publisher {intruder.publisher_id:#x}" in node.safety.reason
    assert bus.stats[channels.SIM_TRUTH].rejected["foreign"] == 5
    step(bus, node, robot, 20_000)  # still damping: latched until an ARM
    assert node.safety.state is SafetyState.DAMPING
    assert "second publisher" in node._try_arm(time.monotonic(), "test")  # refused while it is heard


def test_a_restarted_robot_clock_damps_until_its_new_stream_is_confirmed_then_controls_afresh(robot, bus):
    node = armed_truth_node(robot, bus)
    out = capture(bus, channels.JOINT_COMMAND)
    for k in range(1, 5):
        step(bus, node, robot, 10_000 + 1000 * k)
    old_core = node.core
    time.sleep(0.15)  # the old sim is gone (silent longer than stream.silence)
    restarted = Bus(url="memq://", lc=bus.lc)  # the sim restarted: a new process, its clock from 0
    for k in range(60):
        step(bus, node, robot, 1000 * k, sender=restarted)
        if k < 50:
            last = lcmtypes.joint_command_t.decode(out[channels.JOINT_COMMAND][-1])
            assert last.state_utime == 1000 * k and last.mode == last.MODE_DAMPING, k  # answered, damped
    assert node.safety.state is SafetyState.ARMED and node.core is not old_core
    last = lcmtypes.joint_command_t.decode(out[channels.JOINT_COMMAND][-1])
    assert last.state_utime == 59_000 and last.mode == last.MODE_TORQUE
