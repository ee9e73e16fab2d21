"""One `run`: the children, the bus monitor, the start-up / play / stop phases, and the data
that goes into summary.json. launcher.py wires it to the command line."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

from quickster_hil.bus import Bus
from quickster_hil.bus_probe import describe_traffic, heartbeat_rejections, listen
from quickster_hil.liveness import Liveness
from quickster_hil.monitor import FallCriteria, Monitor
from quickster_hil.progress_line import ProgressLine, Warnings
from quickster_hil.process_plan import RunOptions
from quickster_hil.processes import (Child, ProcessSpec, RunFailed, StartupTimeout, crash_of, describe_exit,
                                     first_crash, first_crashed_child, has_udp_socket, lcm_port,
                                     stop_in_order)
from quickster_hil.robot import load_robot
from quickster_hil.scenarios import Scenario
from quickster_hil.summary import RunRecord, log_counts, summarize

MAX_MESSAGES_PER_PUMP = 5000  # bound one pump so the loop still checks children and the clock
# The play loop wakes every PLAY_PERIOD_S and takes what has arrived (the bus's 4 MB socket buffer
# holds ~1 s of traffic), instead of waking for each of ~1500-3000 messages a second: the launcher
# only observes, and its wake-ups took CPU from the sim, estimator and controller in real time
# (measured at 500 Hz on 2 cores: launcher 18 % of a core before, see the README's real-time notes).
PLAY_PERIOD_S = 0.01
# s without a heartbeat before the recorder is reported silent: it converts at niceness +10 by
# design, so on a busy machine its 10 Hz heartbeats come seconds late without anything wrong
RECORDER_SILENCE_S = 10.0
CONFLICT_GRACE_S = 2.0  # s wall a run goes on after a stranger joined its bus (its reaction is recorded)


class Interrupted(Exception):
    """Ctrl-C (SIGINT) or SIGTERM reached the launcher."""


class SimStalled(RunFailed):
    """Sim time stopped advancing (lockstep: somebody stopped answering)."""


class ProcessSilent(RunFailed):
    """A child is alive but has stopped sending heartbeats."""


class BusConflict(RunFailed):
    """Processes this launcher did not start are on the same LCM URL."""


class Session:
    def __init__(self, scenario: Scenario, options: RunOptions, out_dir: Path, plan: list[ProcessSpec]):
        self.scenario, self.options, self.out_dir, self.plan = scenario, options, out_dir, plan
        robot = load_robot(options.model).config
        self.warnings = Warnings()
        self.bus = Bus(options.lcm_url, log_errors=self.warnings.warn)
        self.fall = FallCriteria.for_robot(robot.standing_base_height, options.fall_height_m)
        self.monitor = Monitor(self.bus, self.fall, scenario.duration_s, options.fall_grace_s)
        self.children: list[Child] = []
        self.interrupts = 0
        self.progress_stream = None  # a terminal to draw the progress line on, or None
        self.started_wall = time.monotonic()
        self.ready_wall: float | None = None
        self.liveness = Liveness(options.heartbeat_timeout_s, self.started_wall, warn=self.warnings.warn,
                                 limits={"recorder": max(options.heartbeat_timeout_s, RECORDER_SILENCE_S)})
        self.restarts: dict[str, int] = {}
        self.stranger_wall: float | None = None  # s wall, when a stranger was first heard

    def interrupt(self) -> None:
        self.interrupts += 1

    def pump(self, timeout_s: float) -> None:
        """Handle the messages waiting on the bus (waiting up to timeout_s for the first)."""
        if not self.bus.wait_readable(timeout_s):
            return
        for _ in range(MAX_MESSAGES_PER_PUMP):
            self.bus.lc.handle()
            if not self.bus.wait_readable(0.0):
                return

    def _check(self) -> None:
        if self.interrupts:
            raise Interrupted()
        crash = first_crash(self.children)
        if crash is not None:
            raise crash

    # --- start-up ---------------------------------------------------------------------------

    def probe(self, seconds: float) -> None:
        """Listen before starting anything; traffic already on the bus raises BusConflict."""
        seen = listen(self.bus, seconds)
        if seen:
            raise BusConflict(f"the bus {self.options.lcm_url} is in use, nothing was started: "
                              f"{describe_traffic(seen)}; stop those processes or pick another "
                              f"--lcm-url (or leave it out: a run gets a private bus of its own)")

    def start(self) -> None:
        """Start the plan stage by stage; each stage must be ready before the next starts."""
        for stage in sorted({spec.stage for spec in self.plan}):
            started = [Child(spec, self.out_dir / "logs") for spec in self.plan if spec.stage == stage]
            self.children += started
            self.monitor.our_pids.update(c.pid for c in started)
            self._wait_ready(started)
        self._check_strangers()
        self.ready_wall = time.monotonic()

    def _check_strangers(self, grace_s: float = 0.0) -> None:
        """A process this launcher did not start is on the bus: the run fails, after grace_s of
        wall time in which the stack's own reaction (the controller damps) is recorded."""
        strangers = self.monitor.strangers()
        if not strangers:
            return
        who = ", ".join(f"{name} (pid {pid})" for name, pid in strangers)
        now = time.monotonic()
        if self.stranger_wall is None:
            self.stranger_wall = now
            if grace_s > 0:
                self.warnings.warn("bus conflict", f"[launcher] WARNING: processes this launcher did not start "
                                                   f"joined {self.options.lcm_url}: {who}; ending the run")
        if now - self.stranger_wall >= grace_s:
            raise BusConflict(f"processes this launcher did not start are on {self.options.lcm_url}: {who}; "
                              "stop them or use another --lcm-url", strangers[0][0])

    def _ready(self, child: Child) -> bool:
        if child.spec.ready == "lcm_socket":
            return has_udp_socket(child.pid, lcm_port(self.options.lcm_url))
        return self.monitor.heartbeat(child.name, child.pid) is not None

    def _wait_ready(self, started: list[Child]) -> None:
        deadline = time.monotonic() + self.options.startup_timeout_s
        while True:
            self._check()
            pending = [c for c in started if not self._ready(c)]
            if not pending:
                return
            if time.monotonic() > deadline:
                child = pending[0]
                what = ("its LCM socket" if child.spec.ready == "lcm_socket"
                        else f"a HEARTBEAT from process '{child.name}' with pid {child.pid}")
                raise StartupTimeout(child.name, self.options.startup_timeout_s, what)
            self.pump(0.05)

    # --- the scenario -----------------------------------------------------------------------

    def _check_children(self) -> None:
        """Like _check, but a child under the restart policy is restarted instead of ending the run."""
        if self.interrupts:
            raise Interrupted()
        child = first_crashed_child(self.children)
        if child is None:
            return
        now, t = time.monotonic(), self.monitor.sim_time_s
        count = self.restarts.get(child.name, 0)
        restarting = child.name in self.options.restart and count < self.options.max_restarts
        self.liveness.died(now, t, child.name, child.pid, describe_exit(child.exit_code), restarting)
        if not restarting:
            raise crash_of(child)
        fresh = Child(child.spec, self.out_dir / "logs", append=True)
        self.children[self.children.index(child)] = fresh
        self.monitor.our_pids.add(fresh.pid)
        self.restarts[child.name] = count + 1
        self.liveness.restarted(time.monotonic(), t, fresh.name, fresh.pid, count + 1, self.options.max_restarts)

    def play(self, update: Callable[[float | None, float, float], None]) -> str:
        """Run until the sim reaches the duration ("completed") or a fall plus the grace
        ("fell"). `update(sim_time, heading, heading_rate)` sends the scenario's messages.
        Afterwards the monitor keeps nothing newer (shutdown is not part of the scenario)."""
        m = self.monitor
        progress = ProgressLine(m, self.scenario.duration_s, self.progress_stream) if self.progress_stream else None
        self.warnings.progress = progress
        wake = time.monotonic()
        try:
            while not m.finished:
                self._check_children()
                wake = max(wake + PLAY_PERIOD_S, time.monotonic())
                time.sleep(max(0.0, wake - time.monotonic()))
                self.pump(0.0)
                update(m.sim_time_s, *m.heading())
                if progress:
                    progress.update()
                self._check_liveness()
            return "completed" if m.fall_time_s is None else "fell"
        finally:
            self.bus.drain()  # what was sent before the end (or the Ctrl-C) belongs to the run
            m.freeze()
            if progress:
                progress.finish()
            self.warnings.progress = None

    def _check_liveness(self) -> None:
        self._check_strangers(CONFLICT_GRACE_S)
        now, limit = time.monotonic(), self.options.stall_timeout_s
        beats = [(c.name, c.pid, getattr(self.monitor.heartbeat(c.name, c.pid), "last_wall", None))
                 for c in self.children if c.spec.ready == "heartbeat"]
        self.liveness.observe(now, self.monitor.sim_time_s, beats)
        last_progress = self.monitor.last_truth_wall or self.ready_wall
        if now - last_progress > limit:
            t = self.monitor.sim_time_s
            raise SimStalled(f"sim time has not advanced for {limit:.0f} s (at "
                             f"{'no SIM_TRUTH yet' if t is None else f'{t:.3f} s'}); "
                             f"process status: {self._statuses()}")
        for child in self.children:
            seen = self.monitor.heartbeat(child.name, child.pid)
            if child.spec.ready == "heartbeat" and seen is None and child.name in self.liveness.awaiting \
                    and now - self.liveness.awaiting[child.name] > self.options.startup_timeout_s:
                raise StartupTimeout(child.name, self.options.startup_timeout_s, "a heartbeat after its restart")
            if child.spec.ready == "heartbeat" and seen and now - seen.last_wall > limit:
                raise ProcessSilent(f"{child.name} (pid {child.pid}) is running but sent no heartbeat "
                                    f"for {now - seen.last_wall:.0f} s", child.name)

    def _statuses(self) -> str:
        parts = []
        for child in self.children:
            seen = self.monitor.heartbeat(child.name, child.pid)
            if child.spec.ready == "heartbeat":
                parts.append(f"{child.name}: {seen.last.status if seen else 'no heartbeat'}")
        return ", ".join(parts)

    # --- shutdown and results ---------------------------------------------------------------

    def stop(self) -> None:
        """Controller first, then sim and estimator, recorder, logger last. A further Ctrl-C
        during the shutdown skips the grace periods."""
        at_start = self.interrupts
        stop_in_order(self.children, self.pump, lambda: self.interrupts > at_start)
        self.bus.close()

    def summary(self, outcome: str, error: RunFailed | None, push_angles_rad: dict[float, float]) -> dict:
        lcm_log = self.out_dir / "log.lcm"
        counts, log_error = None, None
        try:
            counts = log_counts(lcm_log)
        except Exception as exc:  # noqa: BLE001 - missing or truncated log: say so, keep the rest
            log_error = f"{type(exc).__name__}: {exc}"
        recording = self.out_dir / "recording.rrd"
        has_recorder = any(c.name == "recorder" for c in self.children)
        m = self.monitor
        record = RunRecord(
            self.scenario, self.options.state_source, m.truth(), m.estimates(), m.statuses(), self.fall,
            None if m.first_truth_wall is None else m.last_truth_wall - m.first_truth_wall, push_angles_rad,
            m.final_heartbeats({c.name: c.pid for c in self.children}), counts, lcm_log,
            recording if has_recorder and recording.exists() else None)
        out = summarize(record)
        out.update({
            "lcm_url": self.options.lcm_url,
            "outcome": outcome,
            "error": None if error is None else str(error),
            "failed_process": None if error is None else error.process,
            "lcm_log_error": log_error,
            "processes": {c.name: self._process_entry(c) for c in self.children},
            "clean_shutdown": bool(self.children) and all(c.stopped_by == "SIGINT" and c.exit_code == 0
                                                          for c in self.children),
            "startup_wall_time_s": None if self.ready_wall is None else self.ready_wall - self.started_wall,
            "total_wall_time_s": time.monotonic() - self.started_wall,
            "launcher_decode_errors": {ch: s.decode_errors for ch, s in self.bus.stats.items()},
            "rejected": self._rejections(m),
            "process_events": self.liveness.as_json(),
            "controller_safety": list(m.safety_changes),
            "restarts": dict(self.restarts),
            "config_files": sorted(p.name for p in self.out_dir.glob("*.toml")),
        })
        return out

    def _rejections(self, m: Monitor) -> dict:
        """{process: {CHANNEL: {reason: count}}}: what each process dropped (final heartbeats) and
        what the launcher itself dropped."""
        out = {name: heartbeat_rejections(beat) for name, beat in
               m.final_heartbeats({c.name: c.pid for c in self.children}).items()}
        out["launcher"] = self.bus.rejections()
        return out

    def _process_entry(self, child: Child) -> dict:
        return {"pid": child.pid, "argv": list(child.spec.argv), "exit_code": child.exit_code,
                "exit": describe_exit(child.exit_code), "stopped_by": child.stopped_by,
                "log": str(child.log_path)}
