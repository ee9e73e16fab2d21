"""The estimator's LCM node: ROBOT_STATE (validated, one stream) -> watchdog -> core -> STATE_ESTIMATE.

Thin by design: the filter is estimator/core.py, the freshness and consistency checks are
estimator/watchdog.py. The node owns what needs a clock or a socket: message validation
(quickster_hil.validate and the robot's joint limits; bad messages are counted and dropped by
the bus), the stream gate (quickster_hil.streams: only newer states of one publisher are
filtered; a repeated tick is answered with the previous estimate; a restarted clock is filtered
from a reset once its new stream is confirmed; a second live publisher is counted and named in
the heartbeat), the tick time, the watchdog's verdicts (an inconsistent sample is answered with
valid=false and the reason in `status`; while ROBOT_STATE is stale the last estimate is
re-published with valid=false on a timer), heartbeats at 10 Hz with channel counts, and clean
SIGINT/SIGTERM shutdown. No exception ends the loop: it is logged, counted and the loop goes on.
"""

from __future__ import annotations

import signal
import sys
import time

import lcmtypes
from estimator.core import BadInput, Estimator
from estimator.watchdog import SensorWatchdog, WatchdogConfig
from quickster_hil import channels
from quickster_hil.bus import Bus, Heartbeat
from quickster_hil.fault_log import FaultLog
from quickster_hil.integrity import describe_publisher
from quickster_hil.streams import StreamGate
from quickster_hil.validate import JointLimits, make_robot_state

MAX_MESSAGES_PER_WAKE = 50  # handled before the loop looks at heartbeats, timers and signals again
WAIT_S = 0.01  # s, longest sleep between loop iterations (the stale timer's resolution)


def log(text: str) -> None:
    print(f"[estimator] {text}", file=sys.stderr, flush=True)


def invalid_copy(estimate, utime: int, reason: str) -> lcmtypes.state_estimate_t:
    """`estimate` with valid = false, the reason first in `status`, and the given utime."""
    msg = lcmtypes.state_estimate_t.decode(estimate.encode())
    msg.utime, msg.valid, msg.status, msg.tick_time_ms = int(utime), False, f"{reason}; {estimate.status}", 0.0
    return msg


class EstimatorNode:
    """Subscribes ROBOT_STATE on `bus`, answers each good one with STATE_ESTIMATE."""

    def __init__(self, bus: Bus, estimator: Estimator, watchdog: WatchdogConfig = WatchdogConfig(),
                 limits: JointLimits | None = None):
        self.bus, self.estimator = bus, estimator
        self.watchdog = SensorWatchdog(watchdog)
        self.validate_robot_state = make_robot_state(estimator.joint_names, limits)
        self.last_utime = 0
        self.last_estimate: lcmtypes.state_estimate_t | None = None
        self.published = self.invalid_published = 0
        self.next_stale_publish = 0.0
        self._t_received = 0.0
        self.stream = StreamGate()
        self.faults = FaultLog("[estimator]")
        bus.subscribe(channels.ROBOT_STATE, self.on_robot_state, validate=self._validate, gate=self.stream,
                      on_repeat=self.on_robot_state, plausible=limits.jump if limits is not None else None)

    def _validate(self, msg) -> None:
        """Runs right after decoding: the tick time starts here."""
        self._t_received = time.perf_counter()
        self.validate_robot_state(msg)

    def on_robot_state(self, msg) -> None:
        verdict = self.watchdog.sample(msg.utime, msg.imu_quat_wxyz, msg.imu_gyro, msg.imu_accel,
                                       time.monotonic())
        if not verdict.feed:
            if self.last_estimate is not None:
                self._publish(invalid_copy(self.last_estimate, msg.utime, verdict.invalid))
            self.last_utime = msg.utime
            return
        try:
            estimate = self.estimator.update(msg)
        except BadInput as exc:  # the validator should have caught it; never publish garbage
            count = self.estimator.diagnostics.bad_inputs
            if count & (count - 1) == 0:  # log the 1st, 2nd, 4th, ... only
                log(f"core refused ROBOT_STATE #{count}: {exc}")
            return
        if estimate.status.startswith("reset"):
            log(f"warning: {estimate.status}")
        self.last_estimate = estimate
        if verdict.invalid:
            estimate = invalid_copy(estimate, estimate.utime, verdict.invalid)
        estimate.tick_time_ms = (time.perf_counter() - self._t_received) * 1e3
        self._publish(estimate)
        self.last_utime = msg.utime

    def _publish(self, estimate) -> None:
        self.bus.publish(channels.STATE_ESTIMATE, estimate)
        self.published += 1
        self.invalid_published += not estimate.valid

    def check_stale(self, wall: float) -> str:
        """While ROBOT_STATE is stale, re-publish the last estimate as invalid on a timer."""
        reason = self.watchdog.stale(wall)
        if reason and self.last_estimate is not None and wall >= self.next_stale_publish:
            self.next_stale_publish = wall + self.watchdog.config.stale_publish_period
            self._publish(invalid_copy(self.last_estimate, self.last_estimate.utime, reason))
        return reason

    def heartbeat_status(self, stale: str) -> str:
        conflict = self.stream.conflict
        if conflict is not None:
            return f"second ROBOT_STATE publisher: {describe_publisher(conflict.publisher_id)} (ignored)"
        if stale:
            return stale
        return "ok" if self.published else "waiting"

    def spin_once(self, timeout_s: float) -> int:
        """Wait up to timeout_s for ROBOT_STATE, then handle what is queued (bounded)."""
        handled = 0
        if self.bus.wait_readable(timeout_s):
            while handled < MAX_MESSAGES_PER_WAKE and self.bus.wait_readable(0.0):
                self.bus.lc.handle()
                handled += 1
        return handled


def run(bus: Bus, estimator: Estimator, duration_s: float | None = None,
        watchdog: WatchdogConfig = WatchdogConfig(), limits: JointLimits | None = None) -> int:
    """Serve until SIGINT/SIGTERM (or duration_s of wall time); a final heartbeat on exit."""
    node = EstimatorNode(bus, estimator, watchdog, limits)
    heartbeat = Heartbeat(bus, "estimator")
    stop = {"now": False}
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.update(now=True))
    deadline = None if duration_s is None else time.monotonic() + duration_s
    log(f"listening on {bus.url}")
    stale = ""
    while not stop["now"] and (deadline is None or time.monotonic() < deadline):
        try:
            node.spin_once(WAIT_S)
            stale = node.check_stale(time.monotonic())
        except Exception as exc:  # noqa: BLE001 - no exception ends the estimator's loop
            node.faults.record(exc, "the loop", time.monotonic())
        heartbeat.faults = node.faults.count
        heartbeat.maybe_send(node.last_utime, node.heartbeat_status(stale))
    heartbeat.maybe_send(node.last_utime, "exiting", force=True)
    d, w = estimator.diagnostics, node.watchdog.counts
    log(f"exiting: {node.published} estimates ({node.invalid_published} invalid), {d.duplicates} "
        f"duplicates, {d.resets} resets, slip events {d.slip_events}, watchdog {w}, "
        f"ROBOT_STATE {bus.counts().get(channels.ROBOT_STATE)}")
    return 0
