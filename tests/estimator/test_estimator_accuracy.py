"""Estimator accuracy against synthetic truth: standing, walking, contact switches, slips.

All runs use the default estimator config and the sim's sensor noise with constant biases
(tests/estimator/estimator_synthetic.py `Noise`), unless a test says otherwise. Numbers are
printed (pytest -s) so the report can quote them.
"""

import numpy as np
import pytest

from estimator.evaluation import count_touchdowns
from estimator_synthetic import Gait, Noise, run_estimator
from estimator_trajectory import Slip

MS = 1000  # ticks per second at 1 kHz


def norm_rows(a):
    return np.linalg.norm(a, axis=-1)


def test_standing_still_converges(robot, stand_truth, noise):
    run = run_estimator(robot, stand_truth, noise, seed=1)
    ep, ev = norm_rows(run.position_error(stand_truth)), norm_rows(run.velocity_error(stand_truth))
    print(f"\nstanding, after 1 s: max |position error| {1e3 * ep[MS:].max():.2f} mm, "
          f"max |velocity error| {1e3 * ev[MS:].max():.2f} mm/s")
    assert ep[MS:].max() < 5e-3
    assert ev[MS:].max() < 1e-2
    assert run.contact[MS:].all()
    assert all(s == "ok" for s in run.status[MS:])  # bias window (0.5 s) closed, no slips


def test_standstill_biases_are_estimated_within_their_uncertainty(robot, stand_truth, noise):
    run = run_estimator(robot, stand_truth, noise, seed=2)
    bias = run.estimator.bias
    assert bias.closed_reason == "done" and bias.count >= 500  # 0.5 s at 1 kHz
    sigma_g = noise.gyro_std / np.sqrt(bias.count)  # rad/s, mean of N white samples
    sigma_a = np.hypot(noise.accel_std, noise.ahrs_std * 9.81) / np.sqrt(bias.count)  # m/s²
    assert np.abs(bias.b_g - noise.gyro_bias).max() < 5 * sigma_g
    assert np.abs(bias.b_a - noise.accel_bias).max() < 5 * sigma_a


def test_bias_window_closes_when_the_robot_moves(robot, truth_for, noise):
    truth = truth_for(Gait(stand_time=0.3, ramp_time=0.5), 1.5)
    run = run_estimator(robot, truth, noise, overrides={"bias.init_time": 1.2})
    assert run.estimator.bias.closed_reason == "moved"
    assert run.estimator.bias.elapsed < 1.2


@pytest.mark.parametrize("exact", [True, False], ids=["exact_sensors", "noisy_sensors"])
def test_walking_at_constant_velocity(robot, walk_truth, exact):
    """0.5 m/s with alternating stance feet (after the 1 s stand and 1 s ramp)."""
    noise = Noise.exact() if exact else Noise()
    run = run_estimator(robot, walk_truth, noise, seed=3)
    steady = slice(int(2.5 * MS), None)
    ev, ep = run.velocity_error(walk_truth), run.position_error(walk_truth)
    v_rms = np.sqrt(np.mean(norm_rows(ev[steady]) ** 2))
    drift = norm_rows(ep[-1, :2] - ep[0, :2])
    distance = walk_truth.p_base[-1, 0] - walk_truth.p_base[0, 0]
    steps = count_touchdowns(walk_truth.load_share > 0)
    print(f"\nwalk 0.5 m/s ({'exact' if exact else 'noisy'}): {steps} steps over {distance:.2f} m; "
          f"velocity rms {1e3 * v_rms:.2f} mm/s, max {1e3 * norm_rows(ev[steady]).max():.2f} mm/s, "
          f"mean {1e3 * ev[steady].mean(axis=0).round(5)} mm/s; horizontal drift {1e3 * drift:.2f} mm; "
          f"max |z error| {1e3 * np.abs(ep[:, 2]).max():.2f} mm")
    assert steps >= 10
    if exact:  # the model is exact: anything left is the generator's finite differences
        assert v_rms < 1e-4 and drift < 5e-4 and np.abs(ep).max() < 5e-4
        return
    assert v_rms < 5e-3
    assert norm_rows(ev[steady]).max() < 2e-2
    assert np.abs(ev[steady].mean(axis=0)).max() < 2e-3
    assert drift < 2e-2
    assert np.abs(ep[:, 2]).max() < 1e-2
    assert run.estimator.diagnostics.slip_events == {"left": 0, "right": 0}


def switch_metrics(run, truth):
    """Largest per-tick change of the estimation error within 50 ms of a contact switch (near)
    and elsewhere (far), after the first second: velocity [m/s] and position [m]."""
    dv = norm_rows(np.diff(run.velocity_error(truth), axis=0))
    dp = norm_rows(np.diff(run.position_error(truth), axis=0))
    switches = np.nonzero(np.any(run.contact[1:] != run.contact[:-1], axis=1))[0]
    near = np.zeros(len(dv), dtype=bool)
    for k in switches:
        near[max(0, k - 50):k + 50] = True
    near[:MS] = False
    far = ~near
    far[:MS] = False
    return len(switches), dv[near].max(), dv[far].max(), dp[near].max(), dp[far].max()


@pytest.mark.parametrize("lead", [0.0, 0.04], ids=["clean_touchdown", "force_before_foot_stops"])
def test_contact_switches_cause_no_jumps(robot, truth_for, noise, lead):
    """With `lead`, the force sensor reports contact 40 ms before the foot stops (impact,
    compliance): the zero-velocity gate and the touchdown ramp must keep the estimate smooth."""
    truth = truth_for(Gait(force_lead_time=lead), 3.5)
    n, dv_near, dv_far, dp_near, dp_far = switch_metrics(run_estimator(robot, truth, noise, seed=4), truth)
    print(f"\n{n} contact switches, lead {lead} s: max per-tick |Δ error| near switches "
          f"{1e3 * dv_near:.2f} mm/s, {1e6 * dp_near:.0f} µm; elsewhere {1e3 * dv_far:.2f} mm/s, "
          f"{1e6 * dp_far:.0f} µm")
    assert n >= 8
    assert dv_near < max(2.0 * dv_far, 2e-3)
    assert dp_near < max(2.0 * dp_far, 5e-4)


def test_jump_metric_detects_switching_without_gate_or_ramp(robot, truth_for, noise):
    """Control for the test above: hard switching (no ramp, no gate) on the same data jumps."""
    truth = truth_for(Gait(force_lead_time=0.04), 3.5)
    hard = {"contact.touchdown_ramp_time": 0.0, "slip.enabled": False}
    _, dv_near, dv_far, _, _ = switch_metrics(run_estimator(robot, truth, noise, 4, hard), truth)
    assert dv_near > 5.0 * dv_far and dv_near > 1e-2


@pytest.mark.parametrize("speed, start, duration", [(0.0, 1.0, 2.6), (0.5, 2.3, 3.0)],
                         ids=["standing", "walking"])
def test_slipping_stance_foot_is_flagged(robot, truth_for, noise, speed, start, duration):
    """The left foot slides 5.4 cm in 0.2 s (peak 0.4 m/s) while its force sensor says loaded."""
    truth = truth_for(Gait(speed=speed, slip=Slip("left", start, 0.2, (0.05, 0.02, 0.0))), duration)
    assert truth.load_share[int(start * MS):int((start + 0.2) * MS), 0].min() > 0.3  # loaded
    window = slice(int(start * MS), int((start + 0.4) * MS))
    run = run_estimator(robot, truth, noise, seed=5)
    flagged = np.array(["slip:left" in s for s in run.status])
    first = int(np.argmax(flagged))
    ev = norm_rows(run.velocity_error(truth))
    d = run.estimator.diagnostics
    off = run_estimator(robot, truth, noise, seed=5, overrides={"slip.enabled": False})
    ev_off = norm_rows(off.velocity_error(truth))
    print(f"\nslip ({'walking' if speed else 'standing'}): flagged {1e3 * (first / MS - start):.0f} ms "
          f"after it starts, for {flagged.sum()} ticks; max velocity error {1e3 * ev[window].max():.1f} "
          f"mm/s (without the gate {1e3 * ev_off[window].max():.1f} mm/s)")
    assert d.slip_events == {"left": 1, "right": 0}
    assert not any("slip:right" in s for s in run.status)
    assert start * MS <= first <= start * MS + 30
    assert flagged[window].sum() >= 150  # flagged through the slide, not one tick
    assert ev[window].max() < 1e-2
    assert ev_off[window].max() > 5e-2
    assert norm_rows(run.position_error(truth))[-1] < 5e-3


def test_slip_flag_sequence_resets_after_the_slide(robot, truth_for, noise):
    truth = truth_for(Gait(speed=0.0, slip=Slip("left", 1.0, 0.2, (0.05, 0.02, 0.0))), 2.6)
    run = run_estimator(robot, truth, noise, seed=6)
    assert all(s == "ok" for s in run.status[int(1.5 * MS):])
