"""The real sim process over real LCM in lockstep: determinism, fuzzed commands, damping."""

from __future__ import annotations

import re

import numpy as np
import pytest

import lcmtypes
from fuzz_commands import KINDS, malformed
from helpers.pd_responder import make_command
from helpers.procs import fresh_url, started
from quickster_hil import channels
from quickster_hil.integrity import Sealer
from quickster_hil.robot import load_robot
from sim_support import PATIENT, Listener, channel_counts, responder_argv, sim_argv, utime_of

pytestmark = pytest.mark.integration

LISTEN = (channels.ROBOT_STATE, channels.SIM_TRUTH, channels.HEARTBEAT)
T_COMPARE_UTIME = 2_000_000  # µs: the clean run ends here; the fuzzed run passes through it
SENDER = Sealer()  # the test's own commands and disturbances, sealed as a controller's would be


def run_with_responder(tmp_path, name: str, duration: float, during=None):
    """Sim (lockstep, default seed and noise) against the PD responder; returns the Listener
    and the sim's log. `during(listener, url)` runs once the sim is stepping."""
    url = fresh_url()
    listener = Listener(url, LISTEN)
    with started(responder_argv(url), tmp_path / f"{name}_responder.log"), \
            started(sim_argv(url, "--duration", str(duration), *PATIENT),
                    tmp_path / f"{name}_sim.log") as sim:
        if during is not None:
            listener.pump_until(lambda: any(utime_of(d) > 0 for _, d in
                                            listener.messages[channels.ROBOT_STATE]),
                                30.0, "the sim to start stepping")
            during(listener, url)
        assert listener.pump_until_exit(sim, 60.0) == 0
    log = (tmp_path / f"{name}_sim.log").read_text()
    assert "WARNING" not in log and "damping entered 0x" in log, log
    return listener, log


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory):
    return run_with_responder(tmp_path_factory.mktemp("clean"), "clean", 2.0)[0]


def test_lockstep_runs_are_bit_for_bit_identical(clean_run, tmp_path):
    again, _ = run_with_responder(tmp_path, "again", 2.0)
    for channel in (channels.SIM_TRUTH, channels.ROBOT_STATE):
        assert again.raw_at(channel, T_COMPARE_UTIME) == clean_run.raw_at(channel, T_COMPARE_UTIME)
    first = lcmtypes.sim_truth_t.decode(clean_run.raw_at(channels.SIM_TRUTH, 0))
    last = lcmtypes.sim_truth_t.decode(clean_run.raw_at(channels.SIM_TRUTH, T_COMPARE_UTIME))
    moved = np.linalg.norm(np.subtract(last.base_position_in_world, first.base_position_in_world))
    assert moved > 1e-3  # the robot did move (it tips over under a mere PD hold)
    states = {utime_of(d) for _, d in clean_run.messages[channels.ROBOT_STATE]}
    assert states == set(range(0, T_COMPARE_UTIME + 1, 1000))  # every tick, 1 ms apart


def test_fuzzed_commands_are_counted_and_never_applied(clean_run, tmp_path):
    robot = load_robot().config
    rng = np.random.default_rng(1)

    def fuzz(listener: Listener, url: str) -> None:
        for i in range(1000):
            latest = utime_of(listener.messages[channels.ROBOT_STATE][-1][1])
            data = malformed(KINDS[i % len(KINDS)], robot.joint_names, robot.nominal_posture,
                             latest, rng)
            listener.lc.publish(channels.JOINT_COMMAND, data)
            listener.pump(0.0003)  # pace: never overflow the sim's socket buffer

    listener, log = run_with_responder(tmp_path, "fuzz", 3.0, during=fuzz)
    final = listener.sim_heartbeats()[-1]
    received, decode_errors = channel_counts(final, channels.JOINT_COMMAND)
    assert decode_errors == 1000, log
    assert received >= 3000  # one good answer per tick still got through
    assert utime_of(listener.messages[channels.ROBOT_STATE][-1][1]) == 3_000_000
    assert listener.raw_at(channels.SIM_TRUTH, T_COMPARE_UTIME) == \
        clean_run.raw_at(channels.SIM_TRUTH, T_COMPARE_UTIME)


class PausableResponder:
    """Answers ROBOT_STATE with a PD hold from inside the test, except while paused."""

    def __init__(self, listener: Listener, robot):
        self.listener, self.paused = listener, False
        self.cmd = make_command(robot.joint_names, robot.nominal_posture, 300.0, 10.0)
        self.last_answered = -1
        listener.hooks.append(self._on_message)

    def _on_message(self, channel: str, data: bytes) -> None:
        if channel == channels.ROBOT_STATE and not self.paused:
            self.cmd.utime = self.cmd.state_utime = utime_of(data)
            self.listener.lc.publish(channels.JOINT_COMMAND, SENDER.encode(channels.JOINT_COMMAND, self.cmd))
            self.last_answered = self.cmd.state_utime


def latest_state_utime(listener: Listener) -> int:
    states = listener.messages[channels.ROBOT_STATE]
    return utime_of(states[-1][1]) if states else -1


def test_stale_commands_damp_within_50ms_and_torque_mode_returns(tmp_path):
    robot = load_robot().config
    url = fresh_url()
    listener = Listener(url, LISTEN)
    responder = PausableResponder(listener, robot)
    log_path = tmp_path / "sim.log"
    argv = sim_argv(url, "--no-noise", "--duration", "0.8", "--set", "lockstep.tick_wait=0.01")
    with started(argv, log_path) as sim:
        listener.pump_until(lambda: latest_state_utime(listener) >= 300_000, 30.0, "t = 0.3 s")
        responder.paused = True
        paused_after = responder.last_answered
        listener.pump_until(lambda: latest_state_utime(listener) >= paused_after + 150_000,
                            30.0, "0.15 s of sim time without commands")
        responder.paused = False
        resumed_at = latest_state_utime(listener)
        assert listener.pump_until_exit(sim, 30.0) == 0
    log = log_path.read_text()
    warn = re.search(r"WARNING t=([\d.]+) s: damping mode: no JOINT_COMMAND", log)
    back = re.search(r"t=([\d.]+) s: commands are back, torque mode", log)
    assert warn and back, log
    t_damping, t_back = float(warn.group(1)), float(back.group(1))
    assert 0.020 < t_damping - paused_after * 1e-6 <= 0.050
    assert resumed_at * 1e-6 - 0.002 <= t_back <= resumed_at * 1e-6 + 0.050
    statuses = [hb.status for hb in listener.sim_heartbeats()]
    first_damping = next(i for i, s in enumerate(statuses) if s.startswith("damping: no JOINT_COMMAND"))
    assert "ok" in statuses[:first_damping] and "ok" in statuses[first_damping:]
    check_torque_pattern(listener, robot, t_damping, resumed_at * 1e-6, t_back)


def check_torque_pattern(listener, robot, t_damping: float, t_resume: float, t_back: float):
    """tau_measured follows τ = −k_d q̇ (damping) between the switches and the PD law
    outside them: the right law fits within 2 N m and 3x better than the other one (each is
    evaluated on the state half a physics step after the torque was computed, hence the
    tolerance)."""
    names = robot.joint_names
    limit = np.array([robot.torque_limits[n] for n in names])
    kd_damping = 0.1 * limit
    pd = make_command(names, robot.nominal_posture, 300.0, 10.0)
    for state in listener.decoded(channels.ROBOT_STATE):
        t = state.utime * 1e-6
        q, qd, tau = map(np.array, (state.q, state.qd, state.tau_measured))
        damping_residual = np.abs(tau - np.clip(-kd_damping * qd, -limit, limit)).max()
        pd_tau = np.clip(np.array(pd.kp) * (np.array(pd.q_des) - q) - np.array(pd.kd) * qd, -limit, limit)
        pd_residual = np.abs(tau - pd_tau).max()
        if t_damping + 0.002 <= t <= t_resume - 0.001:
            assert damping_residual < min(2.0, pd_residual / 3), (t, damping_residual, pd_residual)
        elif 0.05 <= t <= t_damping - 0.001 or t >= t_back + 0.002:
            assert pd_residual < min(2.0, damping_residual / 3), (t, damping_residual, pd_residual)


def push(utime: int, body: str = "") -> lcmtypes.sim_disturbance_t:
    msg = lcmtypes.sim_disturbance_t()
    msg.utime, msg.kind, msg.body, msg.duration = utime, msg.KIND_WRENCH, body, 0.1
    msg.force_in_world, msg.torque_in_world = [0.0, 80.0, 0.0], [0.0, 0.0, 0.0]
    return msg


def test_pushes_land_at_their_sim_time_and_sigterm_stops_cleanly(tmp_path):
    url = fresh_url()
    listener = Listener(url, LISTEN)
    with started(responder_argv(url), tmp_path / "responder.log"), \
            started(sim_argv(url, *PATIENT), tmp_path / "sim.log") as sim:
        listener.pump_until(lambda: latest_state_utime(listener) > 0, 30.0, "the sim to step")
        assert latest_state_utime(listener) < 400_000
        listener.lc.publish(channels.SIM_DISTURBANCE, SENDER.encode(channels.SIM_DISTURBANCE, push(500_000)))
        listener.lc.publish(channels.SIM_DISTURBANCE,
                            SENDER.encode(channels.SIM_DISTURBANCE, push(500_000, body="no_such_body")))
        listener.pump_until(lambda: latest_state_utime(listener) >= 700_000, 30.0, "t = 0.7 s")
        sim.terminate()
        assert listener.pump_until_exit(sim, 10.0) == 0
    truth = {t.utime: t for t in listener.decoded(channels.SIM_TRUTH)}
    assert truth[499_000].disturbance_body == "" and truth[599_000].disturbance_body == "pelvis"
    assert truth[500_000].disturbance_body == "pelvis" and truth[600_000].disturbance_body == ""
    assert list(truth[550_000].disturbance_force_in_world) == [0.0, 80.0, 0.0]
    assert truth[700_000].base_velocity_in_world[1] > truth[499_000].base_velocity_in_world[1] + 0.05
    final = listener.sim_heartbeats()[-1]
    assert final.status == "exiting"
    assert channel_counts(final, channels.SIM_DISTURBANCE) == (1, 1)
    assert "[sim] done:" in (tmp_path / "sim.log").read_text()
