"""Bad input never corrupts the filter; duplicate and backwards utimes; the strict config."""

import numpy as np
import pytest

import lcmtypes
from estimator.config import EstimatorConfig, load_config
from estimator.core import BadInput, Estimator
from estimator_synthetic import sensor_messages
from quickster_hil.bus import MessageRejected
from quickster_hil.cli_common import parse_overrides
from quickster_hil.config import ConfigError, dump_toml
from quickster_hil.validate import make_robot_state


def copy(msg):
    return lcmtypes.robot_state_t.decode(msg.encode())


def bad_variants(msg):
    """(name, message) pairs that must be refused; all but the size ones also by the validator."""
    out = []

    def variant(name, **changes):
        m = copy(msg)
        for field, value in changes.items():
            setattr(m, field, value)
        out.append((name, m))

    q = list(msg.q)
    variant("NaN joint angle", q=q[:3] + [float("nan")] + q[4:])
    variant("inf accelerometer", imu_accel=[float("inf"), 0.0, 0.0])
    variant("NaN foot force", wrench_left_in_sole=[0.0, 0.0, float("nan"), 0.0, 0.0, 0.0])
    variant("NaN quaternion", imu_quat_wxyz=[float("nan"), 0.0, 0.0, 0.0])
    variant("non-unit quaternion", imu_quat_wxyz=[2.0, 0.0, 0.0, 0.0])
    variant("q one short", q=q[:-1])
    variant("num_joints wrong", num_joints=msg.num_joints - 1)
    names = list(msg.joint_name)
    variant("joint names swapped", joint_name=[names[1], names[0]] + names[2:])
    variant("gyro too short", imu_gyro=[0.0, 0.0])
    return out


@pytest.fixture(scope="module")
def stream(stand_truth):
    from estimator_synthetic import Noise
    return sensor_messages(stand_truth, Noise(), seed=8)[:600]


def test_bad_messages_are_refused_and_leave_the_state_untouched(robot, stream):
    reference = [m.encode() for m in map(Estimator(load_config(), robot).update, stream)]
    est = Estimator(load_config(), robot)
    validate = make_robot_state(robot.joint_names)
    for k, msg in enumerate(stream):
        if k in (0, 300):  # before initialisation, and mid-run
            for name, bad in bad_variants(msg):
                x = est.filter.x.copy() if k else None
                P = est.filter.P.copy() if k else None
                with pytest.raises(BadInput):
                    est.update(bad)
                if name not in ("gyro too short",):
                    with pytest.raises(MessageRejected):
                        validate(bad)
                if k:
                    np.testing.assert_array_equal(est.filter.x, x)
                    np.testing.assert_array_equal(est.filter.P, P)
        assert est.update(msg).encode() == reference[k], f"estimate {k} differs after bad input"
    assert est.diagnostics.bad_inputs == 2 * len(bad_variants(stream[0]))


def test_duplicate_utime_returns_the_previous_estimate(robot, stream):
    est = Estimator(load_config(), robot)
    first = est.update(stream[0]).encode()
    assert est.update(copy(stream[0])).encode() == first  # the sim re-publishing at start-up
    for msg in stream[1:100]:
        last = est.update(msg)
    x, P = est.filter.x.copy(), est.filter.P.copy()
    again = est.update(copy(stream[99]))
    assert again.encode() == last.encode() and again is not last
    np.testing.assert_array_equal(est.filter.x, x)
    np.testing.assert_array_equal(est.filter.P, P)
    assert est.diagnostics.duplicates == 2 and est.diagnostics.ticks == 100


def test_utime_going_backwards_resets_the_filter(robot, stream):
    est = Estimator(load_config(), robot)
    for msg in stream[:400]:
        est.update(msg)
    restarted = est.update(stream[10])
    fresh = Estimator(load_config(), robot).update(stream[10])
    assert restarted.status.startswith("reset: utime went backwards (399000 -> 10000)")
    assert est.diagnostics.resets == 1
    np.testing.assert_array_equal(restarted.base_position_in_world, fresh.base_position_in_world)
    np.testing.assert_array_equal(restarted.covariance_diagonal, fresh.covariance_diagonal)
    assert est.update(stream[11]).status == fresh.status == "ok; bias_init"


def test_initial_pose_from_kinematics_and_config(robot, stand_truth, stream):
    est = Estimator(load_config(overrides={"init.position_xy": [1.5, -2.0]}), robot)
    first = est.update(stream[0])
    feet = np.array(first.foot_position_in_world)
    assert feet[:, 2].min() == pytest.approx(0.0, abs=2e-3)  # lowest sole on the ground
    assert first.base_position_in_world[0:2] == pytest.approx([1.5, -2.0], abs=1e-3)
    assert first.base_position_in_world[2] == pytest.approx(stand_truth.p_base[0, 2], abs=2e-3)
    assert first.num_states == 12 and first.state_name[0] == "base_position_x"
    assert first.num_innovations == 12 and first.utime == stream[0].utime


def test_config_file_overrides_and_strict_keys(tmp_path):
    path = tmp_path / "estimator.toml"
    path.write_text("joint_velocity_cutoff_hz = 50.0\n[noise]\ngyro_std = 0.004\n[contact]\nforce_on = 150.0\n")
    cfg = load_config(path, parse_overrides(["contact.force_off=70.0", "slip.enabled=false"]))
    assert (cfg.noise.gyro_std, cfg.contact.force_on, cfg.contact.force_off) == (0.004, 150.0, 70.0)
    assert cfg.joint_velocity_cutoff_hz == 50.0 and cfg.slip.enabled is False
    round_trip = tmp_path / "resolved.toml"
    round_trip.write_text(dump_toml(cfg))
    assert load_config(round_trip) == cfg
    with pytest.raises(ConfigError, match="noise.gyro_sd"):
        load_config(None, {"noise.gyro_sd": 0.1})
    with pytest.raises(ConfigError, match="force_on"):
        load_config(None, {"contact.force_on": 10.0})  # below force_off
    with pytest.raises(ConfigError, match="noise.accel_std"):
        load_config(None, {"noise.accel_std": -1.0})
    assert load_config() == EstimatorConfig()


def test_joint_velocity_low_pass(robot, stream):
    """With a cutoff, the published q̇ is the first-order low-pass of the measured q̇."""
    est = Estimator(load_config(overrides={"joint_velocity_cutoff_hz": 20.0}), robot)
    alpha = 1.0 - np.exp(-2 * np.pi * 20.0 * 1e-3)
    qd_f = np.array(stream[0].qd)
    for msg in stream[:50]:
        out = est.update(msg)
        if msg is not stream[0]:
            qd_f = qd_f + alpha * (np.array(msg.qd) - qd_f)
        np.testing.assert_allclose(out.qd, qd_f, atol=1e-12)
    raw_std = np.std([m.qd for m in stream[100:400]], axis=0).mean()
    filtered = [est.update(m).qd for m in stream[50:400]][50:]
    assert np.std(filtered, axis=0).mean() < 0.5 * raw_std


def test_a_filter_started_on_a_walking_robot_starts_at_its_velocity(robot, walk_truth):
    """A restarted estimator mid-walk: its first estimate already has the base moving at the
    walk's speed (from the loaded foot's kinematics), not at rest."""
    from estimator_synthetic import Noise, sensor_messages

    stream = sensor_messages(walk_truth, Noise(), seed=3)
    for start_s in (4.0, 5.13, 6.27):  # a few phases of the 0.5 m/s walk
        i = int(round(start_s / walk_truth.dt))
        est = Estimator(load_config(), robot)
        first = est.update(stream[i])
        error = np.linalg.norm(np.subtract(first.base_velocity_in_world, walk_truth.v_base[i]))
        assert np.linalg.norm(walk_truth.v_base[i][:2]) > 0.3 and error < 0.05, (start_s, error)
