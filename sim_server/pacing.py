"""Absolute-deadline pacing of the real-time loop (pure: the caller passes the clock).

Tick k is due at t0 + k·period on the wall clock. A late tick does not shift the schedule:
the following ticks run back to back until they are on time again (catch-up). Only when the
loop is more than `max_catchup_ticks` behind is the schedule re-anchored to now; that wall
time is lost for sim time and reported as `dropped_s`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Pacer:
    period: float  # s
    max_catchup_ticks: int
    t0: float = 0.0  # s, wall time of tick 0
    tick: int = 0
    overruns: int = 0  # ticks that started after their deadline
    dropped_s: float = 0.0  # s of wall time given up by re-anchoring

    def start(self, now: float) -> None:
        self.t0, self.tick = now, 0

    def deadline(self) -> float:
        """Wall time at which the current tick's step is due (start of the next tick)."""
        return self.t0 + (self.tick + 1) * self.period

    def remaining(self, now: float) -> float:
        """s left until the deadline (<= 0: step now)."""
        return self.deadline() - now

    def ticked(self, now: float) -> None:
        """Call after each step, with the wall time at its end."""
        self.tick += 1
        lag = now - self.deadline()
        if lag > 0.0:
            self.overruns += 1
        if lag > self.max_catchup_ticks * self.period:
            self.dropped_s += lag
            self.t0 += lag
