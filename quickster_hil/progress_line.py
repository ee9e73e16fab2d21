"""The launcher's terminal: one updating progress line while a scenario runs (reads a Monitor),
and warnings that never land on it: each on its own line, rate-limited per kind, counted for the
run's last words."""

from __future__ import annotations

import sys
import time

from quickster_hil.monitor import Monitor

WIDTH = 79
FIRST_SHOWN = 3  # warnings of one kind printed in full; then every power of two, with its count


class ProgressLine:
    """One updating terminal line: sim time / duration, real-time factor, ETA, gait, speed."""

    def __init__(self, monitor: Monitor, duration_s: float, stream, period_s: float = 0.25):
        self.monitor, self.duration_s, self.stream, self.period_s = monitor, duration_s, stream, period_s
        self.next_wall = 0.0
        self.shown = False
        self.text = ""

    def update(self) -> None:
        now = time.monotonic()
        m = self.monitor
        if now < self.next_wall or m.sim_time_s is None:
            return
        self.next_wall = now + self.period_s
        wall = (m.last_truth_wall or now) - (m.first_truth_wall or now)
        rate = (m.sim_time_s - m.truth_t[0]) / wall if wall > 0 else 0.0
        rtf = f"{rate:4.2f}" if rate > 0 else " -  "
        eta = f"{max(0.0, self.duration_s - m.sim_time_s) / rate:4.0f} s" if rate > 0 else "  -  "
        speed = m.recent_speed()
        self.text = (f"sim {m.sim_time_s:6.2f} / {self.duration_s:.1f} s  RTF {rtf}  ETA {eta}  "
                     f"gait {m.fsm_state or '-':<6} vx {'-' if speed is None else f'{speed:+.2f}'} m/s"
                     + ("  FALLEN" if m.fall_time_s is not None else ""))
        self.redraw()

    def redraw(self) -> None:
        if self.text:
            self.stream.write("\r" + self.text[:WIDTH].ljust(WIDTH))
            self.stream.flush()
            self.shown = True

    def clear(self) -> None:
        if self.shown:
            self.stream.write("\r" + " " * WIDTH + "\r")
            self.stream.flush()

    def finish(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False


class Warnings:
    """`warn(kind, text)`: printed on its own line (the progress line is cleared and redrawn
    around it); past FIRST_SHOWN of one kind, only every power of two, with the count so far."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.progress: ProgressLine | None = None
        self.counts: dict[str, int] = {}

    def warn(self, kind: str, text: str) -> None:
        n = self.counts[kind] = self.counts.get(kind, 0) + 1
        if n > FIRST_SHOWN and n & (n - 1):
            return
        if self.progress is not None:
            self.progress.clear()
        suffix = f"  [{kind}: {n} so far; only some are shown]" if n > FIRST_SHOWN else ""
        print(text + suffix, file=self.stream, flush=True)
        if self.progress is not None:
            self.progress.redraw()

    def summary(self) -> str:
        """'warnings: recorder silent x2, ...', '' if there were none."""
        if not self.counts:
            return ""
        return "warnings: " + ", ".join(f"{kind} x{n}" for kind, n in sorted(self.counts.items()))
