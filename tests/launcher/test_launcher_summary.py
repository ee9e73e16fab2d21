"""summary.json math on synthetic SIM_TRUTH streams with known answers."""

from __future__ import annotations

import math
from pathlib import Path

import lcm
import numpy as np
import pytest

import lcmtypes
from quickster_hil import channels, scenarios, summary
from quickster_hil.monitor import EstimateSeries, FallCriteria, StatusSeries
from synthetic import STANDING_HEIGHT, quat_yaw_tilt, series, standing, walking

CRITERIA = FallCriteria.for_robot(STANDING_HEIGHT)
CONTRACT_KEYS = {"scenario", "sim_time_s", "wall_time_s", "real_time_factor", "state_source", "fell",
                 "fall_time_s", "commanded", "achieved", "distance_m", "steps", "timing_ms",
                 "estimator_error", "pushes", "messages", "recording", "lcm_log"}


@pytest.mark.parametrize("heading0", [0.0, math.radians(30), math.radians(-135)])
def test_achieved_velocity_is_in_the_heading_frame_when_walking_diagonally(heading0):
    truth = walking(6.0, forward=0.3, left=0.1, yaw_rate=0.0, heading0=heading0)
    a = summary.achieved_velocity(truth, (3.0, 6.0))
    assert a["vx"] == pytest.approx(0.3, abs=1e-9)
    assert a["vy"] == pytest.approx(0.1, abs=1e-9)
    assert a["yaw_rate"] == pytest.approx(0.0, abs=1e-9)


def test_achieved_velocity_while_turning_through_more_than_a_half_turn():
    # 0.6 rad/s over 10 s is 6 rad: the heading wraps; world-frame averaging would give ~0.
    truth = walking(10.0, forward=0.4, left=-0.05, yaw_rate=0.6)
    a = summary.achieved_velocity(truth, (0.0, 10.0))
    assert a["vx"] == pytest.approx(0.4, abs=1e-9)
    assert a["vy"] == pytest.approx(-0.05, abs=1e-9)
    assert a["yaw_rate"] == pytest.approx(0.6, rel=1e-9)
    world_mean = np.linalg.norm(truth.v_base_in_world[:, :2].mean(axis=0))
    assert world_mean < 0.1  # what a naive world-frame mean would have reported


def test_lateral_sway_averages_out_over_whole_steps():
    truth = walking(8.0, forward=0.3, left=0.0, yaw_rate=0.0, sway_amplitude=0.03)
    a = summary.achieved_velocity(truth, (8.0 - 4 * 0.5775, 8.0))  # four steps = two sway periods
    assert a["vx"] == pytest.approx(0.3, abs=1e-9)
    assert a["vy"] == pytest.approx(0.0, abs=2e-3)


def test_achieved_velocity_is_a_time_mean_that_lost_samples_do_not_skew():
    # walk 0.4 m/s for 0.6 s, then stand 0.3 s; the launcher lost 200 of the standing samples
    t = np.arange(0.0, 0.9 + 5e-4, 1e-3)
    v = np.zeros((len(t), 3))
    v[t < 0.6, 0] = 0.4
    kept = np.ones(len(t), bool)
    kept[650:850] = False
    p = np.tile([0.0, 0.0, STANDING_HEIGHT], (len(t), 1))
    full = series(t, p, quat_yaw_tilt(np.zeros(len(t)), np.zeros(len(t))), v)
    lossy = series(t[kept], p[kept], full.quat_wxyz[kept], v[kept])
    expected = 0.4 * 0.6 / 0.9
    for truth in (full, lossy):
        assert summary.achieved_velocity(truth, (0.0, 0.9))["vx"] == pytest.approx(expected, abs=5e-4)
    assert v[kept, 0].mean() > expected + 0.05  # what a plain sample mean would have reported


def test_achieved_is_null_without_samples_in_the_window():
    assert summary.achieved_velocity(standing(1.0), (2.0, 3.0)) == {"vx": None, "vy": None, "yaw_rate": None}


def test_path_length_ignores_sway_and_follows_turns():
    straight = walking(10.0, 0.4, 0.0, 0.0, sway_amplitude=0.03)
    assert summary.path_length(straight.t, straight.p_base_in_world[:, :2]) == pytest.approx(4.0, rel=0.01)
    turning = walking(10.0, 0.2, 0.0, 0.35)
    assert summary.path_length(turning.t, turning.p_base_in_world[:, :2]) == pytest.approx(2.0, rel=0.01)


def _collapse(t_fall: float, *, drop: bool, tip: bool, terrain: float = 0.0):
    truth = standing(3.0)
    after = truth.t >= t_fall
    truth.p_base_in_world[:, 2] += terrain
    truth.terrain_height[:] = terrain
    if drop:
        truth.p_base_in_world[after, 2] = terrain + 0.3
    if tip:
        tilt = np.where(after, math.radians(70), 0.0)
        truth.quat_wxyz[:] = quat_yaw_tilt(np.full(len(tilt), 0.7), tilt)
    return truth


def test_fall_detected_by_height_and_by_tilt_at_the_right_time():
    assert summary.fall_time(_collapse(1.234, drop=True, tip=False), CRITERIA) == pytest.approx(1.234)
    assert summary.fall_time(_collapse(2.5, drop=False, tip=True), CRITERIA) == pytest.approx(2.5)
    assert summary.fall_time(standing(3.0), CRITERIA) is None


def test_standing_on_raised_terrain_is_not_a_fall_but_dropping_onto_it_is():
    assert summary.fall_time(_collapse(9.0, drop=False, tip=False, terrain=0.6), CRITERIA) is None
    assert summary.fall_time(_collapse(1.0, drop=True, tip=False, terrain=0.6), CRITERIA) == pytest.approx(1.0)


def test_percentiles_of_a_known_distribution_and_nan_handling():
    values = np.concatenate([np.arange(1, 101, dtype=float), [np.nan, np.inf]])
    p = summary.percentiles(values)
    assert p["p50"] == pytest.approx(50.5)
    assert p["p99"] == pytest.approx(99.01)
    assert p["max"] == 100.0
    assert summary.percentiles([]) == {"p50": None, "p99": None, "max": None}


@pytest.mark.parametrize("fall_s, sim_end_s, expected", [
    (None, 10.0, True),  # still standing well after the push
    (4.0, 10.0, False),  # fell 1 s after the push
    (9.5, 10.0, True),  # fell long after the recovery window: not this push's doing
    (2.0, 10.0, None),  # had fallen before the push
    (None, 4.0, None),  # the run ended before the recovery window did
    (None, 2.0, None),  # the push never happened
])
def test_push_survival(fall_s, sim_end_s, expected):
    push = scenarios.Push(3.0, 200.0, 90.0, 0.1)
    assert summary.push_outcome(push, sim_end_s, fall_s) is expected


def test_push_report_reads_the_applied_force_from_truth():
    force = np.zeros(len(standing(5.0)))
    t = standing(5.0).t
    force[(t >= 3.0) & (t < 3.1)] = 150.0
    truth = standing(5.0, force=force)
    report = summary.push_report(scenarios.Push(3.0, 150.0, 90.0, 0.1), truth, None, math.radians(120))
    assert report["applied"] and report["applied_at_s"] == pytest.approx(3.0) and report["peak_force_n"] == 150.0
    assert report["direction_world_deg"] == pytest.approx(120.0)
    missed = summary.push_report(scenarios.Push(4.0, 150.0, 90.0, 0.1), truth, None, None)
    assert not missed["applied"] and missed["applied_at_s"] is None and not missed["sent"]


def test_com_height_acceleration_of_a_sinusoid():
    t = np.arange(0.0, 4.0, 0.001)
    amplitude, omega = 0.02, 2 * math.pi  # m, rad/s: z = A sin(ωt), peak accel A ω²
    truth = standing(4.0 - 0.001, com_vz=amplitude * omega * np.cos(omega * t))
    peak_g = summary.max_com_height_accel_g(truth.t, truth.com_vz, (1.0, 3.0))
    assert peak_g == pytest.approx(amplitude * omega ** 2 / 9.81, rel=0.01)


def test_estimates_are_matched_to_truth_by_utime():
    truth = walking(1.0, 0.3, 0.0, 0.2)
    keep = np.arange(0, len(truth), 3)[::-1]  # every third sample, out of order
    offset = np.array([0.02, 0.0, 0.0])
    est = EstimateSeries(truth.utime[keep], truth.p_base_in_world[keep] + offset, truth.quat_wxyz[keep],
                         truth.v_base_in_world[keep], np.zeros(len(keep)))
    matched = summary.match_by_utime(truth, est)
    assert len(matched.utime) == len(keep)
    np.testing.assert_allclose(matched.p_est - matched.p_true, np.tile(offset, (len(keep), 1)))
    error = summary.estimator_error(matched)
    assert error["position_rms_m"] == pytest.approx(0.02)
    assert error["velocity_rms_mps"] == pytest.approx(0.0, abs=1e-12)


def test_message_counts_come_from_the_log_and_errors_from_heartbeats(tmp_path):
    log = lcm.EventLog(str(tmp_path / "log.lcm"), "w")
    for i in range(7):
        log.write_event(i, channels.SIM_TRUTH, b"x")
    log.write_event(8, "CUSTOM", b"y")
    log.close()
    counts = summary.log_counts(tmp_path / "log.lcm")
    beats = {}
    for name, errors in (("controller", 2), ("estimator", 3)):
        hb = lcmtypes.heartbeat_t()
        hb.process, hb.num_channels, hb.channel, hb.received, hb.decode_errors = name, 1, [channels.SIM_TRUTH], [7], [errors]
        beats[name] = hb
    out = summary.messages(counts, summary.decode_errors(beats))
    assert out[channels.SIM_TRUTH] == {"count": 7, "decode_errors": 5}
    assert out["CUSTOM"] == {"count": 1, "decode_errors": 0}
    assert out[channels.JOINT_COMMAND] == {"count": 0, "decode_errors": 0}  # every contract channel
    assert summary.messages(None, {})[channels.ROBOT_STATE]["count"] is None


def _record(truth, scenario, **kw) -> summary.RunRecord:
    empty_status = StatusSeries(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
    empty_est = EstimateSeries(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0))
    fields = dict(scenario=scenario, state_source="estimate", truth=truth, estimates=empty_est,
                  statuses=empty_status, fall=CRITERIA, truth_wall_span_s=4.0, push_angles_rad={},
                  final_heartbeats={}, log_counts={channels.SIM_TRUTH: len(truth)},
                  lcm_log=Path("/x/log.lcm"), recording=None)
    fields.update(kw)
    return summary.RunRecord(**fields)


def test_summary_has_every_contract_key_and_nulls_for_missing_parts():
    scenario = scenarios.walk(8.0, vx=0.3)
    out = summary.summarize(_record(walking(8.0, 0.3, 0.0, 0.0), scenario))
    assert CONTRACT_KEYS <= set(out)
    assert out["commanded"] == {"vx": 0.3, "vy": 0.0, "yaw_rate": 0.0}
    assert out["achieved"]["vx"] == pytest.approx(0.3)
    assert out["real_time_factor"] == pytest.approx(2.0)
    assert out["steps"] is None and out["timing_ms"]["controller_tick"]["p99"] is None
    assert out["estimator_error"] == {"position_rms_m": None, "velocity_rms_mps": None, "orientation_rms_rad": None}
    assert out["fell"] is False and out["fall_time_s"] is None


def test_summary_cuts_the_steady_window_at_a_fall():
    truth = walking(8.0, 0.3, 0.0, 0.0)
    truth.p_base_in_world[truth.t >= 6.0, 2] = 0.2
    out = summary.summarize(_record(truth, scenarios.walk(8.0, vx=0.3)))
    assert out["fell"] and out["fall_time_s"] == pytest.approx(6.0)
    assert out["steady_window_s"] == [4.0, pytest.approx(6.0)]


def test_summary_steps_and_timings_from_controller_status():
    statuses = StatusSeries(np.arange(5.0), np.array([0, 1, 1, 2, 3]), np.array([1.0, 2, 3, 4, 5]),
                            np.array([0.5, 0.5, 0.5, 0.5, 9.0]))
    out = summary.summarize(_record(standing(5.0), scenarios.stand(), statuses=statuses))
    assert out["steps"] == 3
    assert out["timing_ms"]["controller_tick"]["max"] == 5.0
    assert out["timing_ms"]["qp_solve"]["p50"] == 0.5


def test_steps_add_up_over_a_restarted_controller():
    from quickster_hil.summary import steps_taken

    assert steps_taken(np.array([0, 0, 1, 2, 2, 3])) == 3
    assert steps_taken(np.array([0, 1, 2, 5, 0, 0, 1, 4, 4])) == 9  # the second controller counted 4 more
