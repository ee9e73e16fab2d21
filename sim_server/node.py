"""The sim node: drives a Backend from LCM, in lockstep (default) or in real time.

Per tick k: apply the disturbances scheduled for t_k, publish ROBOT_STATE and SIM_TRUTH
(utime = t_k in µs), obtain a command, step. Lockstep waits for the JOINT_COMMAND whose
state_utime is t_k (up to `lockstep.tick_wait` of wall time, shorter in damping) and so is
deterministic; real time steps at wall-clock deadlines with the latest command. Either way a
command staler than `command.timeout` of sim time puts the robot in damping (CommandTracker).
Before the first command ever, time does not advance and the first state is re-published
every `lockstep.republish_period` for late subscribers. With [faults] on, a fraction of the
ticks' ROBOT_STATEs is not published and each command is held for a random extra latency (wall
time) before the tracker sees it (sim_server/faults.py).
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from quickster_hil import channels, validate
from quickster_hil.bus import Bus, Heartbeat, MessageRejected
from quickster_hil.integrity import describe_publisher
from quickster_hil.streams import StreamGate
from sim_server import control
from sim_server.command_tracker import CommandTracker, Mode
from sim_server.config import SimConfig
from sim_server.disturbance import DisturbanceSchedule
from sim_server.faults import CommandDelay, FaultInjector
from sim_server.mujoco_backend import MujocoBackend
from sim_server.pacing import Pacer

VIEWER_PERIOD = 1.0 / 60.0  # s wall between viewer syncs


class StartupTimeout(TimeoutError):
    """No JOINT_COMMAND arrived within lockstep.startup_timeout."""


@dataclass
class RunOptions:
    realtime: bool = False
    duration: float | None = None  # s of sim time; None = until stopped


def set_niceness(nice: int) -> None:
    """Set this process's niceness, or say on stderr why it could not be set."""
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except OSError as exc:
        print(f"[sim] note: could not set niceness {nice} ({exc.strerror}); real-time "
              f"deadlines may be missed on a busy machine", file=sys.stderr, flush=True)


class SimNode:
    def __init__(self, backend: MujocoBackend, bus: Bus, cfg: SimConfig, options: RunOptions,
                 base_body: str):
        self.backend, self.bus, self.cfg, self.options = backend, bus, cfg, options
        names = backend.joint_names
        self.tracker = CommandTracker(int(round(cfg.command.timeout * 1e6)), len(names))
        self.schedule = DisturbanceSchedule(base_body)
        self.heartbeat = Heartbeat(bus, "sim")
        self.pacer = Pacer(backend.control_period, cfg.realtime.max_catchup_ticks)
        self.faults = FaultInjector(cfg.faults, np.random.default_rng([cfg.seed, 1]))
        self.delayed = CommandDelay()
        self.state_dropped = False  # this tick's ROBOT_STATE is lost (faults)
        self.mode, self.reason = Mode.WAITING, ""
        self.stale = False  # damping because the controller went quiet
        self.damping_entries = 0
        self.unanswered_ticks = 0  # lockstep ticks stepped on a held command (wait ran out)
        self.first_command_wall: float | None = None  # perf_counter when time started
        self.stop_requested = False
        self.published: tuple | None = None
        self.next_viewer_sync = 0.0
        # One controller's commands, ordered by the state they answer; a second live one damps.
        self.commands = StreamGate()
        bus.subscribe(channels.JOINT_COMMAND, self._on_command, validate.make_joint_command(names),
                      gate=self.commands, on_repeat=self._on_command, utime_of=lambda m: m.state_utime)
        bus.subscribe(channels.SIM_DISTURBANCE, self._on_disturbance, self._validate_disturbance)

    # --- messages in ------------------------------------------------------------------

    def _on_command(self, msg) -> None:
        latency = self.faults.command_latency()
        if latency > 0.0:
            self.delayed.push(time.perf_counter() + latency, (control.from_message(msg), msg.state_utime))
        else:
            self.tracker.offer(control.from_message(msg), msg.state_utime, self.backend.utime)

    def _release_delayed(self) -> None:
        for command, state_utime in self.delayed.pop_due(time.perf_counter()):
            self.tracker.offer(command, state_utime, self.backend.utime)

    def _validate_disturbance(self, msg) -> None:
        validate.sim_disturbance(msg)
        if msg.body and msg.body not in self.backend.index.body_id:
            raise MessageRejected(f"body {msg.body!r} is not in the model")

    def _on_disturbance(self, msg) -> None:
        self.schedule.add(msg, self.backend.utime + self.backend.period_utime)

    # --- one tick ---------------------------------------------------------------------

    def publish_tick(self) -> None:
        """Read and publish the current tick's state (and keep it for re-publishing)."""
        utime = self.backend.utime
        self.backend.set_disturbances(self.schedule.wrenches_at(utime),
                                      self.schedule.terrain_height_at(utime))
        self.published = (self.backend.read_sensors(), self.backend.read_truth())
        self.state_dropped = self.faults.drop_state()
        self.republish()

    def republish(self) -> None:
        state, truth = self.published
        truth.lockstep = not self.options.realtime
        if not self.state_dropped:
            self.bus.publish(channels.ROBOT_STATE, state)
        self.bus.publish(channels.SIM_TRUTH, truth)

    def step(self) -> None:
        decision = self.tracker.decide(self.backend.utime)
        conflict = self.commands.conflict
        if conflict is not None:  # two controllers: obey neither
            decision = self.tracker.conflict(f"a second JOINT_COMMAND publisher, "
                                             f"{describe_publisher(conflict.publisher_id)}")
        self._set_mode(decision.mode, decision.reason)
        self.stale = decision.stale
        self.backend.write_command(decision.command)
        self.backend.advance()

    def _set_mode(self, mode: Mode, reason: str) -> None:
        if mode is self.mode and reason == self.reason:
            return
        t = self.backend.time
        if mode is Mode.DAMPING:
            self.damping_entries += self.mode is not Mode.DAMPING
            answered = self.tracker.latest_state_utime * 1e-6
            print(f"[sim] WARNING t={t:.4f} s: damping mode: {reason} (last command answered "
                  f"t={answered:.4f} s)", file=sys.stderr, flush=True)
        elif mode is Mode.TORQUE and self.mode is Mode.DAMPING:
            print(f"[sim] t={t:.4f} s: commands are back, torque mode", file=sys.stderr, flush=True)
        self.mode, self.reason = mode, reason

    def status(self) -> str:
        return f"damping: {self.reason}" if self.mode is Mode.DAMPING else self.mode.value

    def pump(self, timeout_s: float) -> None:
        """Handle incoming messages for up to timeout_s of wall time (returns on the first
        batch), and keep the heartbeat and the viewer going."""
        if len(self.delayed):
            timeout_s = min(timeout_s, max(0.0, self.delayed.next_due() - time.perf_counter()))
        if self.bus.wait_readable(timeout_s):
            self.bus.drain()
        self._release_delayed()
        self.heartbeat.maybe_send(self.backend.utime, self.status())
        now = time.monotonic()
        if self.backend.viewer is not None and now >= self.next_viewer_sync:
            self.next_viewer_sync = now + VIEWER_PERIOD
            self.backend.sync_viewer()

    # --- loops ------------------------------------------------------------------------

    def finished(self) -> bool:
        duration = self.options.duration
        return self.stop_requested or (duration is not None
                                       and self.backend.time >= duration - 1e-9)

    def wait_for_first_command(self) -> None:
        """Hold time at the first tick, re-publishing it, until a command answers it."""
        cfg = self.cfg.lockstep
        deadline = time.monotonic() + cfg.startup_timeout
        next_publish = time.monotonic() + cfg.republish_period
        while self.tracker.latest is None and not self.stop_requested:
            now = time.monotonic()
            if now >= deadline:
                raise StartupTimeout(f"no valid JOINT_COMMAND within lockstep.startup_timeout = "
                                     f"{cfg.startup_timeout:g} s (is a controller running on "
                                     f"{self.bus.url}?)")
            if now >= next_publish:
                self.republish()
                next_publish = now + cfg.republish_period
            self.pump(min(next_publish, deadline) - now)

    def run(self) -> None:
        self.publish_tick()
        self.wait_for_first_command()
        self.first_command_wall = time.perf_counter()
        if self.options.realtime:
            self._run_realtime()
        else:
            self._run_lockstep()

    def _run_lockstep(self) -> None:
        while not self.finished():
            wait = self.cfg.lockstep.damping_tick_wait if self.stale else self.cfg.lockstep.tick_wait
            deadline = time.perf_counter() + wait
            while not self.tracker.answers(self.backend.utime) and not self.stop_requested:
                remaining = deadline - time.perf_counter()
                if remaining <= 0.0:
                    self.unanswered_ticks += 1
                    break
                self.pump(remaining)
            self.step()
            self.publish_tick()
            self.heartbeat.maybe_send(self.backend.utime, self.status())

    def _run_realtime(self) -> None:
        """Sleep to each deadline, then take whatever arrived: one wake-up per tick instead
        of one per message (the latest command is only needed at the deadline anyway)."""
        set_niceness(self.cfg.realtime.nice)
        self.pacer.start(time.perf_counter())
        while not self.finished():
            remaining = self.pacer.remaining(time.perf_counter())
            if remaining > 0.0:
                time.sleep(remaining)
            self.pump(0.0)
            self.step()
            self.pacer.ticked(time.perf_counter())
            self.publish_tick()
            self.heartbeat.maybe_send(self.backend.utime, self.status())

    def summary(self) -> str:
        """One line of counts for stderr at exit; rates over the wall time since the first
        command (when sim time started)."""
        t = self.backend.time
        wall_s = time.perf_counter() - self.first_command_wall if self.first_command_wall else 0.0
        counts = ", ".join(f"{ch} {c['count']} ok/{c['decode_errors']} bad"
                           for ch, c in self.bus.counts().items())
        rate, factor = (self.backend.tick / wall_s, t / wall_s) if wall_s > 0 else (0.0, 0.0)
        line = (f"[sim] done: {t:.3f} s sim in {wall_s:.2f} s wall ({rate:.0f} ticks/s, "
                f"{factor:.2f}x real time), damping entered {self.damping_entries}x, {counts}, "
                f"commands for future states ignored {self.tracker.ignored_future}")
        if self.faults.active:
            line += (f", faults: dropped {self.faults.dropped_states} ROBOT_STATE, delayed "
                     f"{self.faults.delayed_commands} commands")
        if self.options.realtime:
            line += f", overruns {self.pacer.overruns}, dropped {self.pacer.dropped_s:.3f} s"
        else:
            line += f", ticks stepped without an answer {self.unanswered_ticks}"
        return line
