"""The estimator's LCM node: ROBOT_STATE (validated) -> core -> STATE_ESTIMATE, every tick.

Thin by design: the filter is estimator/core.py. The node owns what needs a clock or a
socket: message validation (quickster_hil.validate, bad messages are counted and dropped by
the bus), the tick time, heartbeats at 10 Hz with channel counts, and clean SIGINT/SIGTERM
shutdown with a final heartbeat.
"""

from __future__ import annotations

import signal
import sys
import time

from estimator.core import BadInput, Estimator
from quickster_hil import channels
from quickster_hil.bus import Bus, Heartbeat
from quickster_hil.validate import make_robot_state

MAX_MESSAGES_PER_WAKE = 50  # handled before the loop looks at heartbeats and signals again
WAIT_S = 0.05  # s, longest sleep between loop iterations


def log(text: str) -> None:
    print(f"[estimator] {text}", file=sys.stderr, flush=True)


class EstimatorNode:
    """Subscribes ROBOT_STATE on `bus`, answers each good one with STATE_ESTIMATE."""

    def __init__(self, bus: Bus, estimator: Estimator):
        self.bus, self.estimator = bus, estimator
        self.validate_robot_state = make_robot_state(estimator.joint_names)
        self.last_utime = 0
        self.published = 0
        self._t_received = 0.0
        bus.subscribe(channels.ROBOT_STATE, self.on_robot_state, validate=self._validate)

    def _validate(self, msg) -> None:
        """Runs right after decoding: the tick time starts here."""
        self._t_received = time.perf_counter()
        self.validate_robot_state(msg)

    def on_robot_state(self, msg) -> None:
        try:
            estimate = self.estimator.update(msg)
        except BadInput as exc:  # the validator should have caught it; never publish garbage
            count = self.estimator.diagnostics.bad_inputs
            if count & (count - 1) == 0:  # log the 1st, 2nd, 4th, ... only
                log(f"core refused ROBOT_STATE #{count}: {exc}")
            return
        if estimate.status.startswith("reset"):
            log(f"warning: {estimate.status}")
        estimate.tick_time_ms = (time.perf_counter() - self._t_received) * 1e3
        self.bus.publish(channels.STATE_ESTIMATE, estimate)
        self.published += 1
        self.last_utime = msg.utime

    def heartbeat_status(self) -> str:
        return "ok" if self.published else "waiting"

    def spin_once(self, timeout_s: float) -> int:
        """Wait up to timeout_s for ROBOT_STATE, then handle what is queued (bounded)."""
        handled = 0
        if self.bus.wait_readable(timeout_s):
            while handled < MAX_MESSAGES_PER_WAKE and self.bus.wait_readable(0.0):
                self.bus.lc.handle()
                handled += 1
        return handled


def run(bus: Bus, estimator: Estimator, duration_s: float | None = None) -> int:
    """Serve until SIGINT/SIGTERM (or duration_s of wall time); a final heartbeat on exit."""
    node = EstimatorNode(bus, estimator)
    heartbeat = Heartbeat(bus, "estimator")
    stop = {"now": False}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.update(now=True))
    deadline = None if duration_s is None else time.monotonic() + duration_s
    log(f"listening on {bus.url}")
    while not stop["now"] and (deadline is None or time.monotonic() < deadline):
        node.spin_once(WAIT_S)
        # The stale-sensor watchdog belongs here (a later issue): when ROBOT_STATE stops or is
        # inconsistent for longer than its timeout, publish the last estimate with valid=false
        # and the reason in `status`. Until then an estimate is only published on ROBOT_STATE.
        heartbeat.maybe_send(node.last_utime, node.heartbeat_status())
    heartbeat.maybe_send(node.last_utime, "exiting", force=True)
    d = estimator.diagnostics
    log(f"exiting: {node.published} estimates, {d.duplicates} duplicates, {d.resets} resets, "
        f"slip events {d.slip_events}, ROBOT_STATE {bus.counts().get(channels.ROBOT_STATE)}")
    return 0
