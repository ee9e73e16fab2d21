"""Swing trajectory re-planned toward a moving target (DESIGN §5 pitfall)."""

import numpy as np
import pytest

from controller.swing import SwingConfig, SwingTrajectory, evaluate, quintic, wrap_angle
from quickster_hil.config import ConfigError


def test_quintic_meets_its_boundary_conditions():
    c = quintic(0.1, -0.2, 0.3, 1.0, 0.5, -0.4, 0.7)
    for t, expected in ((0.0, (0.1, -0.2, 0.3)), (0.7, (1.0, 0.5, -0.4))):
        np.testing.assert_allclose([float(v) for v in evaluate(c, t)], expected, atol=1e-12)


def run_swing(targets, dt=0.001, duration=0.55, config=None):
    swing = SwingTrajectory(config or SwingConfig(), np.zeros(3), 0.0, duration)
    refs = []
    for k in range(int(duration / dt) + 1):
        refs.append(swing.update(k * dt, *targets(k * dt)))
    return swing, refs


def test_lands_on_target_at_the_apex_height_in_between():
    _, refs = run_swing(lambda t: (np.array([0.3, -0.05, 0.0]), 0.2))
    end = refs[-1]
    np.testing.assert_allclose(end.p, [0.3, -0.05, 0.0], atol=2e-3)
    assert max(r.p[2] for r in refs) == pytest.approx(SwingConfig().height, abs=5e-3)
    assert end.v[2] == pytest.approx(-SwingConfig().touchdown_speed, abs=0.05)
    assert np.arctan2(end.R[1, 0], end.R[0, 0]) == pytest.approx(0.2, abs=1e-3)


@pytest.mark.parametrize("vx, expected", [(0.0, 0.05), (-0.7, 0.05), (0.85, 0.07), (1.0, 0.09), (1.5, 0.09)])
def test_the_apex_rises_with_the_commanded_speed(vx, expected):
    """height up to |vx| = fast_height_speeds[0], fast_height from [1], linear in between."""
    config = SwingConfig(height=0.05, fast_height=0.09, fast_height_speeds=(0.7, 1.0))
    swing = SwingTrajectory(config, np.zeros(3), 0.0, 0.5, vx)
    apex = max(swing.update(k * 0.001, np.array([0.3, 0.0, 0.0]), 0.0).p[2] for k in range(501))
    assert swing.height == pytest.approx(expected, abs=1e-12)
    assert apex == pytest.approx(expected, abs=2e-3)


def test_a_target_jump_mid_swing_keeps_position_and_velocity_continuous():
    _, refs = run_swing(lambda t: (np.array([0.3 if t < 0.3 else 0.45, 0.0, 0.0]), 0.0))
    p = np.array([r.p for r in refs])
    v = np.array([r.v for r in refs])
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) < 0.01  # no jump at t = 0.3
    assert np.max(np.linalg.norm(np.diff(v, axis=0), axis=1)) < 0.05
    np.testing.assert_allclose(refs[-1].p[:2], [0.45, 0.0], atol=2e-3)


def test_target_frozen_late_in_swing_unless_it_moves_past_the_release_distance():
    d = SwingConfig().release_distance  # freeze from 0.85 x 0.55 = 0.4675 s
    swing, refs = run_swing(lambda t: (np.array([0.3 if t < 0.5 else 0.3 + 0.8 * d, 0.0, 0.0]), 0.0))
    assert refs[-1].p[0] == pytest.approx(0.3, abs=2e-3) and not swing.released  # a small move: ignored
    # a push: the target jumps 1.5 d sideways at 0.49 s, then creeps back 0.8 d: followed to touchdown
    swing, refs = run_swing(lambda t: (np.array([0.3, 0.0 if t < 0.49 else 1.5 * d if t < 0.51 else 0.7 * d,
                                                 0.0]), 0.0))
    assert swing.released
    np.testing.assert_allclose(refs[-1].p[:2], [0.3, 0.7 * d], atol=2e-3)
    never = SwingConfig(release_distance=float("inf"))
    swing, refs = run_swing(lambda t: (np.array([0.3 if t < 0.5 else 0.6, 0.0, 0.0]), 0.0), config=never)
    assert refs[-1].p[0] == pytest.approx(0.3, abs=2e-3) and not swing.released


def test_yaw_turns_the_short_way_across_pi():
    swing = SwingTrajectory(SwingConfig(), np.zeros(3), 3.0, 0.55)
    yaws = [np.arctan2(r.R[1, 0], r.R[0, 0]) for r in
            (swing.update(k * 0.001, np.zeros(3), -3.0) for k in range(551))]
    assert wrap_angle(yaws[-1] - (-3.0)) == pytest.approx(0.0, abs=1e-3)
    assert max(abs(wrap_angle(b - a)) for a, b in zip(yaws, yaws[1:])) < 0.01


def test_speed_up_shortens_but_never_lengthens():
    swing = SwingTrajectory(SwingConfig(), np.zeros(3), 0.0, 0.55)
    swing.speed_up(0.1)
    assert swing.duration == pytest.approx(SwingConfig().min_swing_duration)
    swing.speed_up(0.4)
    assert swing.duration == pytest.approx(SwingConfig().min_swing_duration)


@pytest.mark.parametrize("t_shift", [0.1, 0.3, 0.45])  # rising, descending, after the target froze
def test_a_shifted_swing_is_the_same_curve_moved_by_d(t_shift):
    """shift(d) mid-swing, with the target moved by d too: every later reference is the
    unshifted one plus d in position, with the same velocity and acceleration."""
    d = np.array([0.004, -0.006, 0.002])
    target = np.array([0.3, -0.05, 0.0])
    plain = SwingTrajectory(SwingConfig(), np.zeros(3), 0.0, 0.55)
    moved = SwingTrajectory(SwingConfig(), np.zeros(3), 0.0, 0.55)
    for k in range(551):
        t = k * 0.001
        if k == round(t_shift * 1000):
            moved.shift(d)
        a = plain.update(t, target, 0.2)
        b = moved.update(t, target + (d if t >= t_shift else 0.0), 0.2)
        if t >= t_shift:
            np.testing.assert_allclose(b.p, a.p + d, atol=1e-9)
            np.testing.assert_allclose(np.r_[b.v, b.a, b.omega], np.r_[a.v, a.a, a.omega], atol=1e-7)


def test_a_late_touchdown_holds_the_target_instead_of_extrapolating_the_plan():
    """Past the nominal touchdown the foot keeps descending, at least at the touchdown speed and
    at the late descent speed by the end, and x, y, yaw stay on the target at rest (the last plan
    ends MIN_HORIZON before touchdown)."""
    config, duration, target = SwingConfig(), 0.3, np.array([0.4, -0.2, 0.0])
    swing = SwingTrajectory(config, np.zeros(3), 0.0, duration)
    for k in range(int(0.5 / 0.001)):  # 0.2 s late
        ref = swing.update(k * 0.001, target, 0.1)
        if k * 0.001 > duration:
            np.testing.assert_allclose(ref.p[:2], target[:2], atol=1e-3)
            np.testing.assert_allclose(ref.v[:2], 0.0, atol=1e-6)
            assert np.arctan2(ref.R[1, 0], ref.R[0, 0]) == pytest.approx(0.1, abs=1e-3)
            assert ref.v[2] <= -config.touchdown_speed + 1e-9
    assert ref.v[2] == pytest.approx(-max(config.touchdown_speed, config.late_descent_speed))


def test_a_slow_touchdown_speeds_up_its_late_descent_smoothly():
    """Past the nominal touchdown ż goes from −v₀ (touchdown_speed) to −v₁ (late_descent_speed)
    at late_descent_accel, and z is the integral of ż (no jump in z or ż at the nominal end)."""
    config = SwingConfig(touchdown_speed=0.1, late_descent_speed=0.3, late_descent_accel=4.0)
    duration, dt = 0.3, 1e-3
    swing = SwingTrajectory(config, np.zeros(3), 0.0, duration)
    target = np.array([0.3, 0.1, 0.0])
    refs = [swing.update(k * dt, target, 0.0) for k in range(int(0.6 / dt))]
    z, vz = np.array([r.p[2] for r in refs]), np.array([r.v[2] for r in refs])
    t = np.arange(len(refs)) * dt
    late = t > duration
    np.testing.assert_allclose(np.diff(z) / dt, 0.5 * (vz[1:] + vz[:-1]), atol=2e-3)  # z = ∫ż
    assert vz[np.searchsorted(t, duration) - 1] == pytest.approx(-0.1, abs=0.01)
    s = t[late] - duration
    np.testing.assert_allclose(vz[late], -np.minimum(0.1 + 4.0 * s, 0.3), atol=1e-9)
    assert z[-1] == pytest.approx(-(0.5 * (0.1 + 0.3) * 0.05 + 0.3 * (0.3 - 0.05)), abs=2e-3)


@pytest.mark.parametrize("vx, expected", [(0.5, 0.3), (1.0, 0.3), (1.2, 0.4), (1.4, 0.5), (-1.6, 0.5)])
def test_the_touchdown_speed_rises_with_the_commanded_forward_speed(vx, expected):
    config = SwingConfig(touchdown_speed=0.3, fast_touchdown_speed=0.5, fast_touchdown_speeds=(1.0, 1.4))
    assert SwingTrajectory(config, np.zeros(3), 0.0, 0.3, vx).touchdown_speed == pytest.approx(expected)


@pytest.mark.parametrize("mode", ["track", "hold"])
def test_a_late_touchdown_follows_a_moving_target_when_tracking(mode):
    """Past the nominal touchdown (a terrain drop: no contact yet) the step law's target keeps
    moving with the CoM. "track": x/y chase it smoothly (velocity continuous, one re-planned
    quintic per tick over late_horizon) and settle on it; "hold": the frozen target stays."""
    config, duration = SwingConfig(late_target=mode), 0.3
    swing = SwingTrajectory(config, np.zeros(3), 0.0, duration)
    target, moved = np.array([0.4, -0.2, 0.0]), np.array([0.4, -0.1, 0.0])
    refs = [swing.update(k * 0.001, moved if k * 0.001 > duration + 0.01 else target, 0.0)
            for k in range(int(0.6 / 0.001))]
    vy = np.array([r.v[1] for r in refs])
    assert np.abs(np.diff(vy)).max() < 0.05  # m/s per tick: no jump in the reference velocity
    settled = refs[int((duration + 0.01 + 2 * config.late_horizon) / 0.001)]
    expected = moved if mode == "track" else target
    np.testing.assert_allclose(settled.p[:2], expected[:2], atol=2e-3)
    np.testing.assert_allclose(refs[-1].p[:2], expected[:2], atol=5e-4)
    # still descending to find the floor
    assert refs[-1].v[2] == pytest.approx(-max(config.touchdown_speed, config.late_descent_speed))


@pytest.mark.parametrize("bad", [0.0, -0.05])
def test_release_distance_must_be_positive(bad):
    with pytest.raises(ConfigError, match="swing.release_distance"):
        SwingConfig(release_distance=bad)


@pytest.mark.parametrize("bad", [dict(height=0.0), dict(fast_height=-0.01), dict(fast_height_speeds=(1.0, 0.7))])
def test_apex_heights_and_their_speeds_are_checked(bad):
    with pytest.raises(ConfigError, match="swing.(height|fast_height_speeds)"):
        SwingConfig(**bad)


def caught(t: float, z: float, vz: float, duration: float = 0.55) -> tuple[SwingTrajectory, list]:
    p, v = np.array([0.1, -0.12, z]), np.array([0.8, 0.05, vz])
    swing = SwingTrajectory.caught(SwingConfig(), p, v, 0.1, 0.2, 0.0, duration, t)
    target = np.array([0.45, -0.14, 0.0])
    refs = [swing.update(t + k * 1e-3, target, 0.0) for k in range(int(round((duration - t) / 1e-3)) + 1)]
    return swing, refs


@pytest.mark.parametrize("t, z, vz", [(0.1, 0.02, 0.3), (0.35, 0.04, -0.1), (0.25, 0.08, 0.0)])
def test_a_caught_swing_starts_from_the_foot_and_lands_on_the_target(t, z, vz):
    swing, refs = caught(t, z, vz)
    np.testing.assert_allclose(refs[0].p, [0.1, -0.12, z], atol=1e-12)
    np.testing.assert_allclose(refs[0].v, [0.8, 0.05, vz], atol=1e-12)
    np.testing.assert_allclose(refs[-1].p, [0.45, -0.14, 0.0], atol=2e-3)
    assert refs[-1].v[2] == pytest.approx(-swing.touchdown_speed, abs=0.05)
    z_ref = np.array([r.p[2] for r in refs])
    if t < 0.5 * 0.55 - SwingTrajectory.MIN_RISE and z < swing.height:  # rises to the apex at mid-swing
        assert z_ref.max() == pytest.approx(swing.height, abs=1e-3)
        assert z_ref[int(round((0.5 * 0.55 - t) / 1e-3))] == pytest.approx(swing.height, abs=1e-3)
    else:  # from mid-swing on, or above the apex: straight down
        assert z_ref.max() <= z + 1e-3
