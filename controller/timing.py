"""Per-stage wall time of the last controller tick (for benchmarks and status), no I/O."""

from __future__ import annotations

import time
from typing import Callable


class StageTimer:
    """`mark = timer.start(); ...; mark("stage")` records the time since the previous mark [ms]."""

    def __init__(self):
        self.last: dict[str, float] = {}

    def start(self) -> Callable[[str], None]:
        self.last = {}
        t = [time.perf_counter()]

        def mark(stage: str) -> None:
            now = time.perf_counter()
            self.last[stage] = (now - t[0]) * 1e3
            t[0] = now

        return mark
