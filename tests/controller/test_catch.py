"""A fresh controller core catches a walking robot (controller.catch), in-process with MuJoCo.

One walk from standing to 0.5 m/s (module fixture, on truth) is stopped at four gait phases;
from each, a fresh `Quickster` takes over the same robot, reading the true state either in the
true world frame or in a frame shifted by (1.0, −0.5) m and yawed 0.3 rad (an estimator
restarted with it, source "estimate"). Walking on, it must not fall and must walk at
0.5 ± 0.1 m/s over [0.5, 4.0] s after the swap; asked to stop, it must stand at rest within 3 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from closed_loop import ClosedLoop, WorldOffset
from controller.core import Quickster, WalkingRequest
from quickster_hil.model import load_model

V_D = 0.5  # m/s
WALK = WalkingRequest(walk=True, v=np.array([V_D, 0.0, 0.0]))
STOP = WalkingRequest(walk=False, v=np.array([V_D, 0.0, 0.0]))
MIN_BASE_HEIGHT = 0.85  # m: standing 0.96, walking 0.92-0.95; a fall passes far below
MAX_TILT = 0.2  # rad
FRAMES = {"true_frame": (WorldOffset(), "truth"),
          "offset_frame": (WorldOffset((1.0, -0.5), 0.3), "estimate")}
PHASES = ("double_support", "early_single", "mid_single", "late_single")


def phase_of(core: Quickster, t: float) -> str | None:
    """Which of PHASES the core's gait is in at time t (None: between them)."""
    g = core.gait
    if g.mode.value != "walk":
        return None
    t_step, T_ds = t - g.t_step_start, g.config.T_ds
    if not g.in_swing:
        return "double_support" if 0.005 <= t_step <= T_ds - 0.005 else None
    fraction = (t_step - T_ds) / g.swing_duration
    for name, lo, hi in (("early_single", 0.1, 0.15), ("mid_single", 0.5, 0.55), ("late_single", 0.85, 0.9)):
        if lo <= fraction < hi:
            return name
    return None


@pytest.fixture(scope="module")
def robot():
    return load_model()


@pytest.fixture(scope="module")
def walking(robot):
    """Sim snapshots of a steady 0.5 m/s walk (8 s after standing) at each of PHASES."""
    loop = ClosedLoop(robot, Quickster(robot))
    loop.run(0.3, STOP)
    loop.run(7.7, WALK)
    snapshots = {}
    while len(snapshots) < len(PHASES):
        phase = phase_of(loop.core, loop.time)
        if phase is not None and phase not in snapshots:
            snapshots[phase] = loop.snapshot()
        loop.tick(WALK)
    return loop, snapshots


def take_over(walking, robot, phase: str, frame: str, damping_ticks: int = 0) -> ClosedLoop:
    """The walk at `phase`, after `damping_ticks` of the sim's damping, driven by a fresh core."""
    loop, snapshots = walking
    loop.restore(snapshots[phase])
    loop.offset, loop.source = FRAMES[frame]
    for _ in range(damping_ticks):
        loop.tick(WALK, damping=True)
    loop.core = Quickster(robot)
    return loop


def margins(loop: ClosedLoop) -> str:
    s = loop.samples
    return f"min base height {min(x.base_height for x in s):.3f} m, max tilt {max(x.tilt for x in s):.3f} rad"


def assert_no_fall(loop: ClosedLoop) -> None:
    assert min(x.base_height for x in loop.samples) > MIN_BASE_HEIGHT, margins(loop)
    assert max(x.tilt for x in loop.samples) < MAX_TILT, margins(loop)


def achieved_speed(loop: ClosedLoop, t0: float, t1: float) -> float:
    """Mean CoM velocity along the mean base heading over [t0, t1] [m/s]."""
    window = [x for x in loop.samples if t0 <= x.t <= t1]
    yaw = math.atan2(np.mean([math.sin(x.base_yaw) for x in window]), np.mean([math.cos(x.base_yaw) for x in window]))
    d = window[-1].p_com_in_world - window[0].p_com_in_world
    return float((math.cos(yaw) * d[0] + math.sin(yaw) * d[1]) / (window[-1].t - window[0].t))


def walks_on(loop: ClosedLoop, record_property) -> None:
    t_swap = loop.time
    loop.run(4.0, WALK)
    v = achieved_speed(loop, t_swap + 0.5, t_swap + 4.0)
    record_property("measured", f"vx {v:.3f} m/s over 0.5-4.0 s, {margins(loop)}")
    assert_no_fall(loop)
    assert v == pytest.approx(V_D, abs=0.1)


def stops(loop: ClosedLoop, record_property) -> None:
    t_swap = loop.time
    loop.run(3.0, STOP)
    last = [x for x in loop.samples if x.t >= t_swap + 2.8]
    at_rest = next((x.t - t_swap for x in loop.samples
                    if x.fsm_state == "stand" and np.linalg.norm(x.v_com_in_world[:2]) < 0.05), None)
    record_property("measured", f"standing at rest after {at_rest} s, {margins(loop)}")
    assert_no_fall(loop)
    assert all(x.fsm_state == "stand" for x in last)
    assert max(np.linalg.norm(x.v_com_in_world[:2]) for x in last) < 0.05


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("phase", PHASES)
def test_a_fresh_core_walks_on(walking, robot, record_property, phase, frame):
    walks_on(take_over(walking, robot, phase, frame), record_property)


@pytest.mark.parametrize("phase, frame", [(p, "true_frame") for p in PHASES] +
                         [("double_support", "offset_frame"), ("late_single", "offset_frame")])
def test_a_fresh_core_asked_to_stop_stands_at_rest_within_3_s(walking, robot, record_property, phase, frame):
    stops(take_over(walking, robot, phase, frame), record_property)


@pytest.mark.parametrize("phase", PHASES[1:])
def test_a_fresh_core_after_20_ms_of_damping_walks_on(walking, robot, record_property, phase):
    walks_on(take_over(walking, robot, phase, "offset_frame", damping_ticks=20), record_property)


def test_a_fresh_core_after_20_ms_of_damping_stops(walking, robot, record_property):
    stops(take_over(walking, robot, "mid_single", "true_frame", damping_ticks=20), record_property)


@pytest.mark.parametrize("back", [0.01, 1.0])
def test_a_state_timed_before_its_step_began_is_no_keyerror(walking, robot, back):
    """Issue 25: in single support, a state timed before the step's start made the gait report
    double support, whose trailing foot's hold had gone at lift-off (KeyError). Now a state up
    to catch.max_time_step back is a zero time step (the phase kept), and one further back
    restarts the core's clock with a catch: either way the same stance walks on."""
    loop = take_over(walking, robot, "early_single", "true_frame")
    loop.run(0.01, WALK)
    gait = loop.core.gait
    stance, step_start = gait.stance, gait.t_step_start
    assert gait.in_swing
    out = loop.tick(WALK, utime_shift=-int(round((loop.time - step_start + back) * 1e6)))
    assert not out.damping and np.isfinite(out.tau).all()
    assert out.status.support_side == {"left": 1, "right": 2}[stance]
    assert bool(out.status.message) == (back > loop.core.config.walking.catch.max_time_step)
    loop.run(2.0, WALK)
    assert_no_fall(loop)


def test_times_that_repeat_or_go_back_never_raise_and_the_walk_goes_on(walking, robot, record_property):
    """5 % of the states repeat the last time, 5 % are 1-200 ms stale, and twice the clock jumps
    5 s back for one state (two catches: back, then forward again)."""
    loop = take_over(walking, robot, "mid_single", "offset_frame")
    rng = np.random.default_rng(3)
    t_swap, last_utime = loop.time, None
    for k in range(4000):
        utime = int(round(loop.time * 1e6))
        u = rng.random()
        shift = (last_utime - utime if u < 0.05 and last_utime is not None else
                 -int(rng.integers(1_000, 200_000)) if u < 0.1 else
                 -5_000_000 if k in (1500, 2600) else 0)
        out = loop.tick(WALK, utime_shift=shift)
        assert not out.damping and np.isfinite(out.tau).all()
        last_utime = utime + shift
    v = achieved_speed(loop, t_swap + 0.5, t_swap + 4.0)
    record_property("measured", f"vx {v:.3f} m/s over 0.5-4.0 s, {margins(loop)}")
    assert_no_fall(loop)
    assert v == pytest.approx(V_D, abs=0.1)


def test_a_standing_robot_still_stands_and_starts_walking_with_the_weight_shift(robot):
    """From the stand keyframe (the CoM settles 3 cm forward over the first 0.7 s), a fresh core
    at 1 s keeps the robot standing where it is, and a walk request starts the weight shift."""
    loop = ClosedLoop(robot, Quickster(robot))
    loop.run(1.0, STOP)
    loop.core = Quickster(robot)
    n = len(loop.samples)
    loop.run(1.0, STOP)
    after = loop.samples[n:]
    assert all(x.fsm_state == "stand" for x in loop.samples)
    assert np.linalg.norm((after[-1].p_com_in_world - after[0].p_com_in_world)[:2]) < 0.002
    assert max(np.linalg.norm(x.v_com_in_world[:2]) for x in after) < 0.01
    loop.tick(WALK)
    assert loop.samples[-1].fsm_state == "start"
