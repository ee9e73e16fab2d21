"""The launcher's liveness report: which child died, went silent, was restarted, came back.

Every child that reports readiness by heartbeat sends HEARTBEAT at 10 Hz. A child with no
heartbeat for `heartbeat_timeout_s` (default 0.4 s: four missed beats, so a hung child is
reported within 0.5 s) is reported *silent* (a warning: the run ends only after
--stall-timeout), and *heartbeat resumed* when it beats again. The recorder converts at a low
priority of its own (niceness +10), so on a busy machine its heartbeats come late by design: it
is judged against RECORDER_SILENCE_S instead. A round in which the launcher
itself was late (more than half the timeout since its previous look) is not judged: the
heartbeats are then waiting in its own socket, the children are not silent. A child that exits is reported *died* at once (the launcher polls its children every loop,
~20 ms); with `--restart NAME` it is then *restarted* and reported *back* at its first heartbeat.
Each event is printed to stderr and kept for summary.json `process_events`:
    {t_wall_s, sim_time_s, process, event, pid, detail}
t_wall_s counts from the launcher's start (time.monotonic); `wall_monotonic_s` is the raw
clock, comparable with other processes' time.monotonic() on the same machine.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class ProcessEvent:
    t_wall_s: float  # s since the launcher started
    wall_monotonic_s: float  # s, time.monotonic() when detected
    sim_time_s: float | None  # s, the latest SIM_TRUTH time then
    process: str
    event: str  # "died" | "restarted" | "back" | "silent" | "heartbeat resumed"
    pid: int
    detail: str


class Liveness:
    def __init__(self, heartbeat_timeout_s: float, started_wall: float, stream=sys.stderr,
                 limits: dict[str, float] | None = None, warn=None):
        """limits: a longer silence limit [s] for some children (the recorder runs at a low
        priority of its own choosing); warn(kind, text): where reports go (else `stream`)."""
        self.timeout_s, self.started_wall, self.stream = heartbeat_timeout_s, started_wall, stream
        self.limits, self.warn = dict(limits or {}), warn
        self.events: list[ProcessEvent] = []
        self.silent: set[tuple[str, int]] = set()
        self.awaiting: dict[str, float] = {}  # restarted child -> wall time it died
        self.last_observe: float | None = None  # s wall, the previous observe() call

    def report(self, now: float, sim_time_s: float | None, process: str, event: str, pid: int,
               detail: str) -> None:
        e = ProcessEvent(now - self.started_wall, now, sim_time_s, process, event, pid, detail)
        self.events.append(e)
        at = "" if sim_time_s is None else f" (sim t = {sim_time_s:.3f} s)"
        text = f"[launcher] {process} (pid {pid}) {event}{at}: {detail}"
        if self.warn is not None:
            self.warn(f"{process} {event}", text)
        else:
            print(text, file=self.stream, flush=True)

    def died(self, now: float, sim_time_s, name: str, pid: int, how: str, restarting: bool) -> None:
        self.report(now, sim_time_s, name, "died", pid, how + ("; restarting it" if restarting else ""))
        if restarting:
            self.awaiting[name] = now

    def restarted(self, now: float, sim_time_s, name: str, pid: int, count: int, limit: int) -> None:
        self.report(now, sim_time_s, name, "restarted", pid, f"restart {count} of at most {limit}")

    def observe(self, now: float, sim_time_s, beats: list[tuple[str, int, float | None]]) -> None:
        """beats: (name, pid, wall time of its latest heartbeat or None) per heartbeat child."""
        launcher_late = self.last_observe is not None and now - self.last_observe > self.timeout_s / 2
        self.last_observe = now
        for name, pid, last in beats:
            limit = self.limits.get(name, self.timeout_s)
            if last is None:
                continue
            if name in self.awaiting:
                died = self.awaiting.pop(name)
                self.report(now, sim_time_s, name, "back", pid, f"first heartbeat {last - died:.2f} s after it died")
            key = (name, pid)
            quiet = now - last
            if quiet > limit and key not in self.silent and not launcher_late:
                self.silent.add(key)
                self.report(now, sim_time_s, name, "silent", pid, f"no heartbeat for {quiet:.2f} s")
            elif quiet <= limit and key in self.silent:
                self.silent.discard(key)
                self.report(now, sim_time_s, name, "heartbeat resumed", pid, "heartbeats again")

    def as_json(self) -> list[dict]:
        return [asdict(e) for e in self.events]
