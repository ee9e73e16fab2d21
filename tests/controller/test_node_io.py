"""The controller node's message path over an in-process LCM bus (memq://): states come in through
the fast decoders of quickster_hil.wire, commands and statuses go out as the bytes lcm-gen encodes,
and a bus counts a bad message the same with a fast decoder as with the generated one."""

from __future__ import annotations

import time

import numpy as np
import pytest

import lcmtypes
from controller.config import ControllerConfig
from controller.node import ControllerNode
from controller.safety import SafetyState
from quickster_hil import channels, validate, wire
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


def test_a_fast_decoder_on_the_bus_counts_and_drops_bad_messages_as_the_generated_one(robot, bus):
    names = robot.joint_names
    got: dict[str, list] = {"GENERATED": [], "FAST": []}
    bus.subscribe("GENERATED", got["GENERATED"].append, validate.make_sim_truth(names),
                  decode=lcmtypes.sim_truth_t.decode)
    bus.subscribe("FAST", got["FAST"].append, validate.make_sim_truth(names), decode=wire.SimTruthDecoder(names).decode)
    good, nan = truth(robot, 1000), truth(robot, 2000)
    nan.qd = [float("nan")] * robot.num_joints
    data = good.encode()
    for candidate in (data, data[:-3], b"\0" * 8 + data[8:], nan.encode(), data + b"tail", b""):
        for channel in got:
            bus.publish_bytes(channel, candidate)
        bus.drain()
        fast, generated = bus.stats["FAST"], bus.stats["GENERATED"]
        assert (fast.received, fast.decode_errors, fast.last_error) == \
            (generated.received, generated.decode_errors, generated.last_error)
    assert (bus.stats["FAST"].received, bus.stats["FAST"].decode_errors) == (2, 4)
    assert [fields(m) for m in got["FAST"]] == [fields(m) for m in got["GENERATED"]]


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
    assert generated_decodes["sim_truth_t"] == 0 and bus.stats[channels.SIM_TRUTH].received == 1
    assert fields(node.pending) == fields(lcmtypes.sim_truth_t.decode(state.encode()))
    node.safety.arm(time.monotonic(), "test")
    node.cycle()  # runs the core on the state
    bus.drain()
    command, status = out[channels.JOINT_COMMAND], out[channels.CONTROLLER_STATUS]
    assert len(command) == 1 and len(status) == 1
    msg = lcmtypes.joint_command_t.decode(command[0])
    assert msg.encode() == command[0]  # lcm-gen's own bytes for these fields
    assert (msg.utime, msg.state_utime, msg.mode, tuple(msg.joint_name)) == \
        (10_000, 10_000, msg.MODE_TORQUE, robot.joint_names)
    assert np.isfinite(msg.tau_ff).all() and not any(msg.q_des + msg.qd_des + msg.kp)
    report = lcmtypes.controller_status_t.decode(status[0])
    assert report.encode() == status[0] and report.utime == 10_000 and report.safety_state == "armed"
    assert report.channel == sorted(bus.stats) and report.received[report.channel.index(channels.SIM_TRUTH)] == 1

    bus.publish(channels.SIM_TRUTH, state)  # the same state again (start-up): the same command again
    bus.drain()
    assert command[1:] == command[:1]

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
    # the first estimate through the generated decoder (the fast one learns the filter's state names)
    assert generated_decodes == {"state_estimate_t": 1, "sim_truth_t": 0}
    assert {ch: (bus.stats[ch].received, bus.stats[ch].decode_errors)
            for ch in (channels.STATE_ESTIMATE, channels.SIM_TRUTH)} == \
        {channels.STATE_ESTIMATE: (3, 0), channels.SIM_TRUTH: (3, 0)}
    expected = fields(lcmtypes.state_estimate_t.decode(estimate(robot, 3000).encode()))
    assert fields(node.pending) == expected and node.arming.sim_seen
