"""Quickster: the pure controller core. `step(state, request) -> ControllerOutput`, no I/O.

Per tick: rigid-body terms → gait phase → references (standing, weight shift or walking) →
whole-body QP → torques. A failed QP holds the last torques for at most `hold_ticks` ticks,
then commands damping; a non-finite or invalid state commands damping. Torques are never NaN.

Time. The gait runs on the core's own clock τ, which never goes back: a state at time t
advances it by dt = t − τ when 0 ≤ t − τ ≤ catch.max_time_step (0.25 s). A state at or before
τ within that (a repeated, stale or reordered one) is a zero time step: it is controlled as
measured, the gait keeps its phase and the rate limiters do not move. On the first tick, and
when |t − τ| exceeds it (a gap in the stream, or a clock that went back further: a restarted
driver or sim), the core catches the robot as found (controller.catch) — STAND, or WALK from
the measured state, exactly as a fresh core does — and τ = t. `restart()` makes the next tick
catch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from controller import catch
from controller.gait import CommandLimiter, GaitPhase, GaitStateMachine, Mode
from controller.leg_length import LegGeometry
from controller.standing import StandingConfig, standing_references
from controller.state import RobotState, is_finite
from controller.status import ControllerStatus, fill_gait_status, fill_status
from controller.walking import Walker, WalkingConfig
from controller.wbc.kinematics import RigidBodyTerms
from controller.wbc.solver import QPFailed, QPStatus
from controller.wbc.whole_body import WbcConfig, WholeBodyController
from controller.timing import StageTimer
from controller.weight_shift import WeightShift
from quickster_hil.config import check
from quickster_hil.model import RobotModel


@dataclass(frozen=True)
class FallbackConfig:
    hold_ticks: int = 1  # ticks to hold the last torques after a QP failure before damping
    damping_kd: float = 8.0  # N m s/rad, joint damping in damping mode

    def __post_init__(self) -> None:
        check(self.hold_ticks >= 0, "fallback.hold_ticks", "must be >= 0")


@dataclass(frozen=True)
class QuicksterConfig:
    walking: WalkingConfig = field(default_factory=WalkingConfig)
    standing: StandingConfig = field(default_factory=StandingConfig)
    wbc: WbcConfig = field(default_factory=WbcConfig)
    fallback: FallbackConfig = field(default_factory=FallbackConfig)


@dataclass
class WalkingRequest:
    """A decoded WALKING_COMMAND (heading-frame velocities)."""

    walk: bool = False
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [vx m/s, vy m/s, yaw_rate rad/s]
    step_width: float = 0.0  # m, <= 0: configured default
    com_offset: np.ndarray = field(default_factory=lambda: np.zeros(2))  # m, standing
    pelvis_height_offset: float = 0.0  # m, standing


@dataclass
class ControllerOutput:
    damping: bool
    tau: np.ndarray  # N m
    kd: np.ndarray  # N m s/rad, damping gains (damping mode)
    status: ControllerStatus


class Quickster:
    def __init__(self, robot: RobotModel, config: QuicksterConfig = QuicksterConfig()):
        self.robot, self.config = robot, config
        self.terms = RigidBodyTerms(robot)
        self.wbc = WholeBodyController(robot, config.wbc)
        self.legs = LegGeometry(robot)
        self.walker = Walker(robot, config.walking, self.legs)
        self.gait = GaitStateMachine(config.walking.gait, config.walking.swing)
        self.limiter = CommandLimiter(config.walking.gait)
        self.standing_offsets = CommandLimiter(config.walking.gait)
        self.q_posture = robot.nominal_joint_positions()
        self.tau_last = np.zeros(robot.num_joints)
        self.failures = 0
        self.t_clock: float | None = None  # τ, s: the gait's clock
        self.weight_shift: WeightShift | None = None
        self.tick = 0
        self.timing = StageTimer()

    def step(self, state: RobotState, request: WalkingRequest) -> ControllerOutput:
        status = ControllerStatus(utime=state.utime, tick=self.tick, state_source=state.source)
        self.tick += 1
        if not state.valid or not is_finite(state):
            return self._damping(status, "invalid state")
        mark = self.timing.start()
        dt = self._time_step(state.t)
        self.terms.update(state.q, state.v)
        mark("model_update")
        if dt is None:
            status.message = self._catch(state)
            dt = 0.0
        phase = self._phase(state, request, dt)
        refs = self._references(phase, request, dt, state.source)
        mark("references")
        try:
            problem = self.wbc.build(self.terms, refs)
            mark("qp_build")
            out = self.wbc.solve(self.terms, problem)
        except QPFailed as exc:
            fill_gait_status(status, self, phase)  # the gait ran: report where it is
            return self._qp_failed(status, str(exc))
        mark("qp_solve")
        self.failures = 0
        self.tau_last = out.tau
        fill_status(status, self, phase, out)
        mark("status")
        return ControllerOutput(False, out.tau, np.zeros_like(out.tau), status)

    def restart(self) -> None:
        """Catch the robot as found on the next tick (as a fresh core would)."""
        self.t_clock = None

    def _time_step(self, t: float) -> float | None:
        """The gait's time step dt [s] for a state at time t, or None: catch (module docstring)."""
        if self.t_clock is None or abs(t - self.t_clock) > self.config.walking.catch.max_time_step:
            self.t_clock = t
            return None
        dt = max(0.0, t - self.t_clock)
        self.t_clock = max(self.t_clock, t)
        return dt

    def _catch(self, state: RobotState) -> str:
        """Gait, walker and command limiter set from the measured state (controller.catch)."""
        found = catch.decide(self.terms, self.robot, state.foot_contact, self.config.walking)
        self.gait.restart(self.t_clock, found.stance, found.double_support, found.t_swing, found.swing_duration)
        self.walker.catch(self.terms, found)
        self.limiter.value = found.v_command.copy()
        self.weight_shift = None
        return found.describe()

    def _phase(self, state: RobotState, request: WalkingRequest, dt: float) -> GaitPhase:
        mode_before = self.gait.mode
        walking = mode_before is Mode.WALK
        self.v_command = self.limiter.update(request.v if (walking and request.walk) else np.zeros(3), dt)
        speed_is_zero = bool((np.abs(self.v_command) < 0.05).all())
        phase = self.gait.update(self.t_clock, request.walk, speed_is_zero, _first_stance(request.v),
                                 state.foot_contact, float(self.v_command[0]))
        if phase.mode is Mode.START and mode_before is Mode.STAND:
            feet = self.walker.latch_feet(self.terms)
            self.walker.correction.reset()
            self.weight_shift = WeightShift(self.terms.com, self.terms.v_com, feet, phase.stance,
                                            self.config.walking, self.t_clock)
        if phase.touchdown:
            self.walker.on_touchdown(self.terms, phase.stance, self.t_clock, self.v_command, self._width(request))
        if phase.mode in (Mode.STOP, Mode.STAND) and mode_before is Mode.WALK:
            self.walker.latch_feet(self.terms)
        return phase

    def _references(self, phase: GaitPhase, request: WalkingRequest, dt: float, source: str):
        if phase.mode is Mode.WALK:
            follow = self.config.walking.stance_follow(source)
            return self.walker.references(self.terms, phase, self.v_command, self._width(request),
                                          self.q_posture, follow)
        sc = self.config.standing
        target = np.array([_clamp(request.com_offset[0], sc.max_com_offset),
                           _clamp(request.com_offset[1], sc.max_com_offset),
                           _clamp(request.pelvis_height_offset, sc.max_height_offset)])
        offsets = self.standing_offsets.update(target, dt)
        height = (sc.pelvis_height or self.robot.files.config.standing_base_height) + offsets[2]
        com_offset = np.array([sc.com_offset_x + offsets[0], offsets[1]])
        refs = standing_references(self.terms, self.walker.hold, com_offset, height, self.q_posture)
        if phase.mode is Mode.START and self.weight_shift is not None:
            refs.com = self.weight_shift.reference(phase.t_in_step + self.weight_shift.t0)
        return refs

    def _width(self, request: WalkingRequest) -> float:
        return request.step_width if request.step_width > 0 else self.config.walking.gait.stance_width

    def _qp_failed(self, status: ControllerStatus, reason: str) -> ControllerOutput:
        self.failures += 1
        status.qp_status = int(QPStatus.FAILED_HOLD if self.failures <= self.config.fallback.hold_ticks
                               else QPStatus.FAILED_DAMPING)
        status.message = reason
        if status.qp_status == QPStatus.FAILED_HOLD:
            return ControllerOutput(False, self.tau_last.copy(), np.zeros_like(self.tau_last), status)
        return self._damping(status, reason)

    def _damping(self, status: ControllerStatus, reason: str) -> ControllerOutput:
        status.safety_state = "damping"
        status.message = reason
        n = self.robot.num_joints
        return ControllerOutput(True, np.zeros(n), np.full(n, self.config.fallback.damping_kd), status)


def _clamp(value: float, limit: float) -> float:
    return min(max(float(value), -limit), limit)


def _first_stance(v: np.ndarray) -> str:
    """Step first with the foot on the side we are heading to (left for +vy or +yaw rate)."""
    return "right" if (v[1] > 0.05 or (abs(v[1]) <= 0.05 and v[2] > 0.05)) else "left"
