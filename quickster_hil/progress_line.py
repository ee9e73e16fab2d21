"""The launcher's one updating terminal line while a scenario runs (reads a Monitor, no I/O else)."""

from __future__ import annotations

import time

from quickster_hil.monitor import Monitor


class ProgressLine:
    """One updating terminal line: sim time / duration, real-time factor, gait state, speed."""

    def __init__(self, monitor: Monitor, duration_s: float, stream, period_s: float = 0.25):
        self.monitor, self.duration_s, self.stream, self.period_s = monitor, duration_s, stream, period_s
        self.next_wall = 0.0
        self.shown = False

    def update(self) -> None:
        now = time.monotonic()
        m = self.monitor
        if now < self.next_wall or m.sim_time_s is None:
            return
        self.next_wall = now + self.period_s
        wall = (m.last_truth_wall or now) - (m.first_truth_wall or now)
        rtf = f"{(m.sim_time_s - m.truth_t[0]) / wall:5.2f}" if wall > 0 else "  -  "
        speed = m.recent_speed()
        line = (f"sim {m.sim_time_s:6.2f} / {self.duration_s:.1f} s   RTF {rtf}   "
                f"gait {m.fsm_state or '-':<8}   vx {'-' if speed is None else f'{speed:+.2f}'} m/s"
                + ("   FALLEN" if m.fall_time_s is not None else ""))
        self.stream.write("\r" + line.ljust(79))
        self.stream.flush()
        self.shown = True

    def finish(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
