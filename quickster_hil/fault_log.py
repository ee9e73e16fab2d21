"""Exceptions a process's loop caught and survived: counted, each logged with its traceback (the
first three, then every power of two, so a fault on every tick never floods the log), and a burst
(`burst` within `window` s of wall time) told from a one-off."""

from __future__ import annotations

import sys
import traceback
from collections import deque


class FaultLog:
    def __init__(self, prefix: str, burst: int = 10, window: float = 1.0):
        self.prefix, self.burst, self.window = prefix, burst, window
        self.count = 0
        self.recent: deque[float] = deque()

    def record(self, exc: BaseException, where: str, wall: float) -> bool:
        """Log one fault; True if it completes a burst."""
        self.count += 1
        self.recent.append(wall)
        while self.recent and wall - self.recent[0] > self.window:
            self.recent.popleft()
        if self.count <= 3 or self.count & (self.count - 1) == 0:
            text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)).rstrip()
            print(f"{self.prefix} fault #{self.count} in {where}: {type(exc).__name__}: {exc}\n{text}",
                  file=sys.stderr, flush=True)
        return len(self.recent) >= self.burst
