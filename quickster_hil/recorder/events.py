"""Discrete state lanes (rr.StateChange) and the event log (rr.TextLog) of a recording.

States are logged only when they change, so a lane costs nothing per tick; each change of a
state that matters to a person (fsm, safety, support, heartbeat status...) is also a line of text.
"""

from __future__ import annotations

import rerun as rr

from quickster_hil.recorder.series import SeriesBuffers

INFO, WARN, ERROR = "INFO", "WARN", "ERROR"


class Events:
    def __init__(self, series: SeriesBuffers):
        self.series = series
        self.last_state: dict[str, str] = {}
        self.count = 0

    def text(self, path: str, utime: int, text: str, level: str = INFO) -> None:
        self.series.rows(path, rr.TextLog).add(utime, text=[text], level=[level])
        self.count += 1

    def state(self, path: str, utime: int, value: str) -> str | None:
        """Log `value` on the lane `path` if it changed; returns the previous value when it did.

        The very first value of a lane returns "" (a change from nothing).
        """
        previous = self.last_state.get(path)
        if previous == value:
            return None
        self.last_state[path] = value
        self.series.rows(path, rr.StateChange).add(utime, state=[value])
        return previous if previous is not None else ""
