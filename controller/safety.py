"""The controller's safety state machine. Pure: no I/O and no clock (times are passed in).

    DISARMED ──arm (checks passed)──▶ ARMED ──stale or invalid state──▶ HOLD ──hold_time──▶ DAMPING
        ▲                               │ ▲                                │                   │
        └──────── disarm (any) ─────────┤ └── stream back, nothing latched ┴───────────────────┘
                                        └──fall──▶ DAMPING (latched until the next arm)

- ARMED: the core controls the robot from each new usable state.
- HOLD: every ROBOT_STATE is answered with a PD hold of the posture at entry, plus damping.
- DAMPING: every ROBOT_STATE is answered with a damping command.
- DISARMED: damping (or nothing while the node still finds out what is on the bus).
- A fault (`fault`: an exception in the core, a second publisher on a state channel) is DAMPING
  with its reason, latched for a conflict; a confirmed restart of the robot's clock
  (`robot_restarted`) is DAMPING until the new stream re-arms a fresh core.

Staleness is measured in robot time, lag = latest ROBOT_STATE utime − utime of the newest
usable state (so it is exact in lockstep, where the sim keeps stepping on its own timeout when
the estimator is gone), and, where `wall_check` is on (a robot bus), also in wall time since the
last usable state. When the stream comes back (nothing latched) the machine returns to ARMED; after
an outage longer than `keep_core_time` it asks for a freshly initialised core (`take_reinit`),
after a shorter one (a scheduler hiccup of the estimator) the core goes on where it was, since its
gait state still describes the robot (it was held for a few ticks only). A returning state
that still lags (e.g. a restarted estimator working through a backlog) starts *resuming*: the node
then answers a ROBOT_STATE only once it has waited `resume_answer_delay` of wall time. In lockstep
that slows the sim down so that the estimate catches up; in real time the robot keeps receiving
hold commands, a few ms older. Resuming ends when a fresh state arrives (ARMED) or when no
returning state has come for `resume_wait`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from quickster_hil.config import check


class SafetyState(enum.Enum):
    DISARMED = "disarmed"
    ARMED = "armed"
    HOLD = "hold"
    DAMPING = "damping"


class Action(enum.Enum):
    CONTROL = "control"  # run the core on the state and send its command
    HOLD = "hold"  # answer ROBOT_STATE with the hold command
    DAMP = "damp"  # answer ROBOT_STATE with damping
    WAIT = "wait"  # send nothing (the node, while it finds out what is on the bus)


@dataclass(frozen=True)
class SafetyConfig:
    # Robot time without a usable state before HOLD. Below the sim's (and a driver's) own
    # command timeout of 20 ms, so the controller's hold arrives before the driver damps.
    stale_robot_time: float = 0.015  # s
    # Wall time without a usable state before HOLD, on a robot bus only (on a sim bus the sim's
    # clock is the robot's: a paused lockstep sim is a paused robot).
    stale_wall_time: float = 0.05  # s
    hold_time: float = 2.0  # s of robot time in HOLD before DAMPING
    resume_wait: float = 0.1  # s wall without a returning state that ends resuming
    resume_answer_delay: float = 0.005  # s wall a ROBOT_STATE waits for its answer while resuming
    # s of robot time: a shorter outage resumes with the same core. Measured in real time at
    # 0.5 m/s (estimator SIGSTOPped mid-walk, twice): the same core walks on after outages of 0.1
    # and 0.17 s; a fresh core (it starts standing) fell after 0.054 and 0.12 s outages, and
    # after ~0.23 s both fall (a held walking robot topples).
    keep_core_time: float = 0.2
    # On a lockstep sim a safe-mode answer waits this long (wall), for at most lockstep_pause of
    # an outage: the sim then advances ~1/delay ticks a second, so a restarting estimator (1-3 s
    # of wall time) costs ~50 ms of held robot instead of seconds, and the robot is still up
    # when it is back. Below the sim's lockstep.tick_wait (0.05 s), so every tick is answered.
    lockstep_answer_delay: float = 0.03  # s wall
    lockstep_pause: float = 5.0  # s wall
    # Fall: base origin below this fraction of the standing base height above the lower foot, or
    # the base z axis tilted beyond max_tilt_deg (walking stays within ~10°).
    fall_height_fraction: float = 0.65
    fall_max_tilt_deg: float = 45.0  # deg
    # Hold gains per joint, proportional to its torque limit: kp = 1.0/rad · τ_max gives 350 N m/rad
    # on a knee and 20 on a wrist (the PD-hold responder's values); kd = 0.03 s/rad · τ_max.
    hold_kp_per_torque_limit: float = 1.0  # 1/rad
    hold_kd_per_torque_limit: float = 0.03  # s/rad
    # Arming on a robot bus: wait this long for SIM_TRUTH before deciding it is not a sim, and
    # judge ROBOT_STATE over this window with the bus-check checks.
    discovery_time: float = 0.5  # s wall
    arm_window: float = 0.5  # s wall
    expected_rate_hz: float = 1000.0  # Hz, ROBOT_STATE rate of the robot
    rate_tolerance: float = 0.1  # fraction

    def __post_init__(self) -> None:
        check(0.001 <= self.stale_robot_time <= 1.0, "safety.stale_robot_time", "must be in [0.001, 1] s")
        check(0.001 <= self.stale_wall_time <= 10.0, "safety.stale_wall_time", "must be in [0.001, 10] s")
        check(0.0 <= self.hold_time <= 3600.0, "safety.hold_time", "must be in [0, 3600] s")
        check(0.0 <= self.resume_wait <= 1.0, "safety.resume_wait", "must be in [0, 1] s")
        check(0.0 <= self.resume_answer_delay < self.stale_robot_time, "safety.resume_answer_delay",
              "must be in [0, stale_robot_time) s")
        check(0.0 <= self.keep_core_time <= 10.0, "safety.keep_core_time",  # in effect at most hold_time
              "must be in [0, 10] s")
        check(0.0 <= self.lockstep_answer_delay <= 1.0, "safety.lockstep_answer_delay", "must be in [0, 1] s")
        check(0.0 <= self.lockstep_pause <= 600.0, "safety.lockstep_pause", "must be in [0, 600] s")
        check(0.0 < self.fall_height_fraction < 1.0, "safety.fall_height_fraction", "must be in (0, 1)")
        check(0.0 < self.fall_max_tilt_deg <= 180.0, "safety.fall_max_tilt_deg", "must be in (0, 180]")
        check(self.hold_kp_per_torque_limit >= 0.0, "safety.hold_kp_per_torque_limit", "must be >= 0")
        check(self.hold_kd_per_torque_limit >= 0.0, "safety.hold_kd_per_torque_limit", "must be >= 0")
        check(self.discovery_time >= 0.0, "safety.discovery_time", "must be >= 0")
        check(self.arm_window > 0.0, "safety.arm_window", "must be > 0")
        check(self.expected_rate_hz > 0.0, "safety.expected_rate_hz", "must be > 0")
        check(0.0 < self.rate_tolerance < 1.0, "safety.rate_tolerance", "must be in (0, 1)")


def fall_reason(p_base_in_world, quat_wxyz, p_feet_in_world, standing_height: float,
                config: SafetyConfig) -> str:
    """Why the robot has fallen ("" if it has not): base height above the lower foot, tilt."""
    height = float(p_base_in_world[2] - np.min(np.asarray(p_feet_in_world)[:, 2]))
    limit = config.fall_height_fraction * standing_height
    if height < limit:
        return f"base {height:.2f} m above the lower foot (< {limit:.2f} m)"
    _, qx, qy, _ = quat_wxyz
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))))
    if tilt > config.fall_max_tilt_deg:
        return f"base tilted {tilt:.0f} deg (> {config.fall_max_tilt_deg:g} deg)"
    return ""


class SafetyMachine:
    """See the module docstring. Call `observe_robot_state` for each ROBOT_STATE, `on_state`
    for each new usable-state candidate, then `check(wall)`; `action()` says what to send."""

    def __init__(self, config: SafetyConfig, wall_check: bool = True):
        self.config, self.wall_check = config, wall_check
        self.state, self.reason, self.latched = SafetyState.DISARMED, "not armed yet", False
        self.robot_utime: int | None = None  # us, latest ROBOT_STATE
        self.acted_utime: int | None = None  # us, newest usable state (or the robot time at arming)
        self.acted_wall = 0.0  # s, when it arrived
        self.hold_start_utime = 0  # us, robot time when HOLD began
        self.resuming_since: float | None = None  # s wall, the latest returning (lagging) state
        self.transitions: list[tuple[SafetyState, str]] = []
        self._reinit = False

    # --- inputs ---------------------------------------------------------------------------------

    def observe_robot_state(self, utime: int) -> None:
        """The robot's clock (monotonic: the node's stream gate drops older states)."""
        self.robot_utime = int(utime)

    def robot_restarted(self, utime: int, reason: str) -> None:
        """The robot's clock restarted (a new, confirmed stream): whatever the core knew is void.
        ARMED, HOLD or DAMPING go to DAMPING (unlatched: the new stream re-arms with a fresh core,
        which starts from what it then measures); a latched fall stays latched."""
        self.robot_utime, self.acted_utime = int(utime), None
        if self.state is not SafetyState.DISARMED and not self.latched:
            self._enter(SafetyState.DAMPING, f"robot restarted: {reason}")

    def fault(self, reason: str, latch: bool = False, wall: float | None = None) -> None:
        """Damping now for `reason` (a core exception, a second publisher...). Unlatched, the next
        usable state re-arms with a fresh core, and until then (from `wall`) a ROBOT_STATE waits
        `resume_answer_delay` for it, as when resuming; latched, only an ARM (or disarm) ends it."""
        if self.state is SafetyState.DISARMED or (self.latched and not latch):
            return
        self.latched = self.latched or latch
        self.resuming_since = None if latch else wall
        self._enter(SafetyState.DAMPING, reason)

    def arm(self, wall: float, reason: str, reinit: bool = True) -> None:
        """Arm (the caller has run the checks). Clears a latched fall; the core starts afresh
        unless `reinit` is false."""
        self.latched, self._reinit = False, reinit
        self.acted_utime, self.acted_wall = self.robot_utime, wall
        self._enter(SafetyState.ARMED, reason)

    def disarm(self, reason: str) -> None:
        self.latched = False
        self._enter(SafetyState.DISARMED, reason)

    def on_state(self, utime: int, wall: float, valid: bool, status: str, fall: str) -> bool:
        """A new state (estimate or truth). True if the core should act on it now."""
        if self.state is SafetyState.DISARMED or self.latched:
            return False
        if fall:
            self.latched = True
            self._enter(SafetyState.DAMPING, f"fall detected: {fall}")
            return False
        if not valid:
            self.resuming_since = None
            if self.state is SafetyState.ARMED:
                self._enter_hold(f"invalid estimate: {status}")
            return False
        lag = self._lag(utime)
        if self.state is SafetyState.ARMED:
            if lag > self.config.stale_robot_time:
                self._enter_hold(f"stale state: {lag * 1e3:.0f} ms behind ROBOT_STATE")
                return False
            self.acted_utime, self.acted_wall = int(utime), wall
            return True
        return self._try_resume(int(utime), wall, lag)

    def check(self, wall: float) -> None:
        """Time-driven transitions: staleness, the end of HOLD, the end of resuming."""
        cfg = self.config
        if self.state is SafetyState.ARMED:
            lag = self._lag(self.acted_utime)
            if lag > cfg.stale_robot_time:
                self._enter_hold(f"stale state: none for {lag * 1e3:.0f} ms of robot time")
            elif self.wall_check and wall - self.acted_wall > cfg.stale_wall_time:
                self._enter_hold(f"stale state: none for {(wall - self.acted_wall) * 1e3:.0f} ms wall")
        elif self.state is SafetyState.HOLD and self.robot_utime is not None and \
                (self.robot_utime - self.hold_start_utime) * 1e-6 > cfg.hold_time:
            self._enter(SafetyState.DAMPING, f"held for {cfg.hold_time:g} s ({self.reason})")
        if self.resuming_since is not None and wall - self.resuming_since > cfg.resume_wait:
            self.resuming_since = None

    # --- outputs --------------------------------------------------------------------------------

    def action(self) -> Action:
        if self.state is SafetyState.ARMED:
            return Action.CONTROL
        return Action.HOLD if self.state is SafetyState.HOLD else Action.DAMP

    def answer_delay(self) -> float:
        """s wall a ROBOT_STATE should wait before the node answers it (see the module docstring)."""
        return self.config.resume_answer_delay if self.resuming_since is not None else 0.0

    def take_reinit(self) -> bool:
        """True once after each (re-)arming: the node must build a fresh core."""
        reinit, self._reinit = self._reinit, False
        return reinit

    def take_transitions(self) -> list[tuple[SafetyState, str]]:
        out, self.transitions = self.transitions, []
        return out

    # --- internals ------------------------------------------------------------------------------

    def _lag(self, utime: int | None) -> float:
        """s of robot time between the latest ROBOT_STATE and `utime` (0 if either is unknown)."""
        if utime is None or self.robot_utime is None:
            return 0.0
        return max(0, self.robot_utime - utime) * 1e-6

    def _try_resume(self, utime: int, wall: float, lag: float) -> bool:
        if lag <= self.config.stale_robot_time:
            self.resuming_since = None
            outage = (utime - self.hold_start_utime) * 1e-6
            short = self.state is SafetyState.HOLD and outage <= self.config.keep_core_time
            self.arm(wall, "state stream back" + (" (same core)" if short else ""), reinit=not short)
            self.acted_utime = utime
            return True
        self.resuming_since = wall
        return False

    def _enter_hold(self, reason: str) -> None:
        self.hold_start_utime = self.robot_utime or 0
        self._enter(SafetyState.HOLD, reason)

    def _enter(self, state: SafetyState, reason: str) -> None:
        if state is not self.state or reason != self.reason:
            self.transitions.append((state, reason))
        self.state, self.reason = state, reason
