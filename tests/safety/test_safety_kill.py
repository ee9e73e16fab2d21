"""Killing a process: the rest of the stack goes safe in time, measured in sim time from the LCM
traffic, and the launcher reports the death and the return of a restarted process."""

from __future__ import annotations

import json
import os
import re
import select
import signal
import struct
import time

import lcm
import numpy as np
import pytest

import lcmtypes
from helpers.procs import fresh_url, quickster, started, stop
from quickster_hil import channels
from quickster_hil.bus import with_receive_buffer
from quickster_hil.robot import load_robot
from quickster_hil.bus import QUEUE_CAPACITY
from safety_support import SAFE_STATES, decoded, events, final_heartbeats, finish, launch, log_tail, run_argv

pytestmark = pytest.mark.integration


class Watcher:
    """Sim time (from SIM_TRUTH) and each process's pid (from its heartbeats) on a bus."""

    def __init__(self, url: str, keep: tuple[str, ...] = ()):
        self.lc = lcm.LCM(with_receive_buffer(url))
        self.sim_utime, self.pids, self.heartbeats = -1, {}, {}
        self.kept: dict[str, list] = {ch: [] for ch in keep}
        for ch in {channels.SIM_TRUTH, channels.HEARTBEAT, *keep}:
            self.lc.subscribe(ch, self._on).set_queue_capacity(QUEUE_CAPACITY)

    def _on(self, channel: str, data: bytes) -> None:
        if channel == channels.SIM_TRUTH:
            self.sim_utime = struct.unpack(">q", data[8:16])[0]
        elif channel == channels.HEARTBEAT:
            hb = lcmtypes.heartbeat_t.decode(data)
            self.pids[hb.process] = hb.pid
            self.heartbeats[hb.process] = self.heartbeats.get(hb.process, 0) + 1
        if channel in self.kept:
            self.kept[channel].append(channels.TYPES[channel].decode(data))

    def until(self, predicate, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            if select.select([self.lc.fileno()], [], [], 0.01)[0]:
                self.lc.handle_timeout(10)


def first_safe_mode(log: list) -> tuple[int, lcmtypes.controller_status_t]:
    for status in decoded(log, channels.CONTROLLER_STATUS):
        if status.safety_state in SAFE_STATES:
            return status.utime, status
    raise AssertionError("the controller never entered a safe mode")


def test_killing_the_estimator_then_the_controller_mid_walk_never_falls_and_each_restart_is_reported(tmp_path):
    """One 12 s walk at 0.5 m/s on the estimator, --restart estimator and controller: the estimator
    is silenced, then killed at 3 s (the controller holds within 20 ms of robot time, the new
    estimator's stream takes over, a fresh core catches the moving robot); the controller is
    killed at 7 s (the lockstep sim waits, the new controller catches it). No fall."""
    url, out = fresh_url(), tmp_path / "run"
    watch = Watcher(url)
    argv = run_argv(url, out, "walk", "--vx", "0.5", "--duration", "12", "--fall-grace", "5",
                    "--restart", "estimator", "--restart", "controller", "--no-recorder")
    proc = launch(argv, tmp_path / "launcher.log")
    try:
        watch.until(lambda: watch.sim_utime >= 3_000_000 and "estimator" in watch.pids, 600.0, "sim t = 3 s")
        victim = watch.pids["estimator"]
        # Silence it first, until the stale limit has passed: on a sim bus staleness is judged in
        # sim time, which advances only as the sim steps unanswered (~50 ms of wall time a tick),
        # so a restart quicker than ~0.8 s could come back before the limit and nothing to test.
        os.kill(victim, signal.SIGSTOP)
        silent_from = watch.sim_utime
        watch.until(lambda: watch.sim_utime >= silent_from + 30_000, 120.0, "30 ms of sim time, no estimates")
        os.kill(victim, signal.SIGKILL)
        killed_at = time.monotonic()
        watch.until(lambda: watch.sim_utime >= 7_000_000, 600.0, "sim t = 7 s")
        controller = watch.pids["controller"]
        os.kill(controller, signal.SIGKILL)
        code = proc.wait(timeout=600)
    finally:
        stop(proc)
    launcher_log = (tmp_path / "launcher.log").read_text()
    assert code == 0, launcher_log
    s = json.loads((out / "summary.json").read_text())
    for name in ("estimator", "controller"):
        kinds = [e["event"] for e in s["process_events"] if e["process"] == name and e["event"] in ("died", "restarted", "back")]
        assert kinds == ["died", "restarted", "back"], s["process_events"]
    died = next(e for e in s["process_events"] if e["event"] == "died")
    assert died["pid"] == victim and "killed by SIGKILL" in died["detail"]
    assert died["wall_monotonic_s"] - killed_at < 0.5  # reported within 0.5 s
    assert "estimator (pid" in launcher_log and " died " in launcher_log and " back " in launcher_log
    assert s["restarts"] == {"estimator": 1, "controller": 1}
    assert s["fell"] is False, s["fall_time_s"]

    log = events(out / "log.lcm")
    safe_utime, status = first_safe_mode(log)
    estimates = [e for e in decoded(log, channels.STATE_ESTIMATE) if e.valid]
    last_before = max(e.utime for e in estimates if e.utime <= safe_utime)
    assert safe_utime - last_before <= 20_000, (safe_utime, last_before)  # sim time, us
    assert status.safety_state == "hold" and status.message.startswith("stale state"), status.message
    command = next(c for c in decoded(log, channels.JOINT_COMMAND) if c.state_utime == safe_utime)
    assert command.mode == command.MODE_TORQUE and min(command.kp) > 0  # the PD hold
    assert all(np.isfinite(command.q_des)) and all(np.isfinite(command.tau_ff))
    assert any(e.utime > safe_utime for e in estimates), "no estimate after the restart"
    caught = [m.message for m in decoded(log, channels.CONTROLLER_STATUS) if m.message.startswith("catch: walk")]
    assert len(caught) >= 2, caught  # a fresh core after the estimator's restart, a new controller after its own
    truth = [m for m in decoded(log, channels.SIM_TRUTH)]
    after = [m.base_position_in_world[0] for m in truth if m.utime >= 9_000_000]
    assert after[-1] - after[0] > 0.5 * 0.5 * (truth[-1].utime * 1e-6 - 9.0)  # walking on, forward
    print(f"\nsafe mode {(safe_utime - last_before) / 1000:.0f} ms of sim time after the last estimate; "
          f"death reported {died['wall_monotonic_s'] - killed_at:.3f} s after the kill; caught: {caught}; "
          f"achieved {s['achieved']}")


def test_faults_in_the_controller_core_damp_their_tick_and_walking_resumes(tmp_path, record_property):
    """Exceptions injected into the core at random ticks of a 10 s walk at 0.5 m/s: the process
    lives, the faulted state is answered with damping at once (the next one by a fresh core's
    torques), the faults are counted, and the robot walks on."""
    url, out = fresh_url(), tmp_path / "run"
    argv = run_argv(url, out, "walk", "--vx", "0.5", "--duration", "10", "--no-recorder",
                    "--controller-set", "faults.core_exception_rate=0.0006", "--controller-set", "faults.seed=5")
    assert finish(launch(argv, tmp_path / "launcher.log"), 900.0) == 0
    s = json.loads((out / "summary.json").read_text())
    log = events(out / "log.lcm")
    statuses = decoded(log, channels.CONTROLLER_STATUS)
    first = {}  # fault number -> the state it happened on (later damped answers repeat the reason)
    for m in statuses:
        if m.message.startswith("core fault #"):
            first.setdefault(int(m.message.split("#")[1].split(":")[0]), m.utime)
    faulted = sorted(first.values())
    assert len(faulted) >= 3, faulted
    commands = {}
    for c in decoded(log, channels.JOINT_COMMAND):
        commands.setdefault(c.state_utime, []).append(c.mode)
    torque, damping = lcmtypes.joint_command_t.MODE_TORQUE, lcmtypes.joint_command_t.MODE_DAMPING
    for utime in faulted:
        assert commands[utime][0] == damping, utime  # the answer to the faulted state itself
        # control again within 20 ms of robot time (at once, or after a ROBOT_STATE answered in
        # damping while the next estimate was on its way on a loaded machine)
        assert any(torque in commands.get(utime + 1000 * k, []) for k in range(1, 21)), utime
    assert max(m.core_faults for m in statuses) == len(faulted)
    assert final_heartbeats(log)["controller"].faults == len(faulted)
    assert [e for e in s["process_events"] if e["event"] == "died"] == [] and s["restarts"] == {}
    assert s["fell"] is False and s["achieved"]["vx"] == pytest.approx(0.5, abs=0.1), s["achieved"]
    record_property("measured", f"{len(faulted)} core faults at {[u / 1e6 for u in faulted]} s: fell={s['fell']}, "
                                f"achieved vx {s['achieved']['vx']:.3f}, steps {s['steps']}")


def test_killing_the_controller_damps_the_sim_within_50ms(tmp_path):
    robot = load_robot().config
    url = fresh_url()
    watch = Watcher(url, keep=(channels.JOINT_COMMAND, channels.ROBOT_STATE))
    sim_log = tmp_path / "sim.log"
    with started(quickster("sim", "--lcm-url", url, "--duration", "4", "--no-noise"), sim_log), \
            started(quickster("estimator", "--lcm-url", url), tmp_path / "estimator.log"), \
            started(quickster("controller", "--lcm-url", url), tmp_path / "controller.log"):
        watch.until(lambda: watch.sim_utime >= 1_000_000 and "controller" in watch.pids, 120.0, "sim t = 1 s")
        os.kill(watch.pids["controller"], signal.SIGKILL)
        watch.until(lambda: "damping mode: no JOINT_COMMAND" in sim_log.read_text(), 60.0, "the sim to damp")
        killed_utime = watch.sim_utime
        watch.until(lambda: watch.sim_utime >= killed_utime + 50_000, 60.0, "50 ms of damping")
    text = sim_log.read_text()
    found = re.search(r"WARNING t=([\d.]+) s: damping mode: no JOINT_COMMAND.*last command answered t=([\d.]+) s",
                      text)
    assert found, text
    t_damping, t_answered = float(found.group(1)), float(found.group(2))
    last_command = max(c.state_utime for c in watch.kept[channels.JOINT_COMMAND])
    assert t_answered == pytest.approx(last_command * 1e-6, abs=1e-6)
    assert t_damping - t_answered <= 0.050, (t_damping, t_answered)
    limit = np.array([robot.torque_limits[n] for n in robot.joint_names])
    for state in watch.kept[channels.ROBOT_STATE]:  # tau_measured is the damping law from then on
        if state.utime * 1e-6 >= t_damping + 0.002:
            tau = np.clip(-0.1 * limit * np.array(state.qd), -limit, limit)
            assert np.abs(np.array(state.tau_measured) - tau).max() < 2.0, state.utime
    print(f"\nsim in damping {(t_damping - t_answered) * 1e3:.0f} ms of sim time after the last command")
