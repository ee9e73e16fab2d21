"""One state stream per consumer: states from one publisher, in time order, and nothing else.

A consumer of a state channel (ROBOT_STATE for the estimator, STATE_ESTIMATE or SIM_TRUTH for
the controller, JOINT_COMMAND for the sim) acts only on the stream it is locked to:

- a state newer than the last accepted one from the stream's publisher: ACCEPT;
- the same utime again (a lockstep sim re-sending its tick): REPEAT, answered but not acted on;
- older, from the same publisher (its clock went backwards: a restart, or a bug): the start of a
  *candidate* stream, PENDING until it has run monotonically for `confirm_time` of its own clock
  and `confirm_count` messages; then it replaces the old stream (`take_restart()` says so once);
- from another publisher while the stream's own has been heard within `silence` (wall): FOREIGN.
  `conflict_count` such messages make a *conflict* (two publishers interleaving on one
  channel): the consumer must stop trusting the channel (the controller damps and names it);
- from another publisher once the stream's own is silent (a restarted estimator or controller):
  accepted at once if its clock continues the stream's, else it is a candidate as above.

Pure: wall time is passed in. Rejections are Reason strings of quickster_hil.integrity.
"""

from __future__ import annotations

from dataclasses import dataclass

from quickster_hil.config import check
from quickster_hil.integrity import Reason

ACCEPT = "accept"


@dataclass(frozen=True)
class StreamConfig:
    confirm_time: float = 0.05  # s of the new stream's clock before a restarted clock is trusted
    confirm_count: int = 20  # messages of it, at least
    silence: float = 0.1  # s wall without a message after which the stream's publisher is gone
    conflict_count: int = 3  # messages from a second live publisher that make a conflict

    def __post_init__(self) -> None:
        check(0.0 <= self.confirm_time <= 10.0, "stream.confirm_time", "must be in [0, 10] s")
        check(self.confirm_count >= 1, "stream.confirm_count", "must be >= 1")
        check(0.0 < self.silence <= 60.0, "stream.silence", "must be in (0, 60] s")
        check(self.conflict_count >= 1, "stream.conflict_count", "must be >= 1")


@dataclass
class Conflict:
    publisher_id: int  # the second publisher
    count: int  # its messages rejected so far
    first_wall: float  # s, monotonic
    last_wall: float


@dataclass
class _Candidate:
    publisher_id: int
    first_utime: int
    last_utime: int
    count: int


class StreamGate:
    """See the module docstring. `offer()` per message, in arrival order."""

    def __init__(self, config: StreamConfig = StreamConfig()):
        self.config = config
        self.publisher_id: int | None = None  # the stream's publisher
        self.utime: int | None = None  # us, its last accepted state
        self.wall = 0.0  # s, when its publisher was last heard
        self.candidate: _Candidate | None = None
        self.conflict: Conflict | None = None
        self._foreign: dict[int, Conflict] = {}
        self._restart = ""

    def offer(self, publisher_id: int, utime: int, wall: float) -> str:
        """ACCEPT, or the Reason the state is not acted on."""
        if self.publisher_id is None:
            self._lock(publisher_id, utime, wall)
            return ACCEPT
        if publisher_id == self.publisher_id:
            return self._own(utime, wall)
        if wall - self.wall <= self.config.silence:
            self._note_foreign(publisher_id, wall)
            return Reason.FOREIGN
        pending = self.candidate is not None and self.candidate.publisher_id == publisher_id
        if not pending and self.utime is not None and utime > self.utime:
            self._lock(publisher_id, utime, wall, restart=f"new publisher {publisher_id:#x}, same clock")
            return ACCEPT
        return self._offer_candidate(publisher_id, utime, wall)

    def take_restart(self) -> str:
        """Why the stream was replaced since the last call ('' if it was not)."""
        reason, self._restart = self._restart, ""
        return reason

    # --- internals ------------------------------------------------------------------------

    def _own(self, utime: int, wall: float) -> str:
        self.wall = wall
        if utime > self.utime:
            self.utime, self.candidate = utime, None
            return ACCEPT
        if utime == self.utime:
            return Reason.REPEAT
        return self._offer_candidate(self.publisher_id, utime, wall)

    def _offer_candidate(self, publisher_id: int, utime: int, wall: float) -> str:
        c = self.candidate
        if c is None or c.publisher_id != publisher_id or utime < c.last_utime:
            self.candidate = _Candidate(publisher_id, utime, utime, 1)
            return Reason.PENDING
        if utime > c.last_utime:
            c.last_utime, c.count = utime, c.count + 1
        span_us = c.last_utime - c.first_utime
        if span_us >= round(self.config.confirm_time * 1e6) and c.count >= self.config.confirm_count:
            self._lock(publisher_id, utime, wall,
                       restart=f"clock restarted at {c.first_utime * 1e-6:.3f} s ({span_us * 1e-3:.0f} ms confirmed)")
            return ACCEPT
        return Reason.PENDING

    def _lock(self, publisher_id: int, utime: int, wall: float, restart: str = "") -> None:
        self.publisher_id, self.utime, self.wall, self.candidate = publisher_id, utime, wall, None
        self._foreign.pop(publisher_id, None)
        if restart:
            self._restart = restart

    def _note_foreign(self, publisher_id: int, wall: float) -> None:
        seen = self._foreign.get(publisher_id)
        if seen is None or wall - seen.last_wall > self.config.silence:
            seen = self._foreign[publisher_id] = Conflict(publisher_id, 0, wall, wall)
        seen.count, seen.last_wall = seen.count + 1, wall
        if seen.count >= self.config.conflict_count and self.conflict is None:
            self.conflict = seen
        if len(self._foreign) > 16:
            self._foreign.pop(next(iter(self._foreign)))
