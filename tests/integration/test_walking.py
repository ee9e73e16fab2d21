"""Quickster walking, real processes over LCM, 20 s runs: means over the steady window
(the run's second half, from SIM_TRUTH, heading frame), on truth and on the estimate."""

import pytest

from runs import describe, run

pytestmark = pytest.mark.integration
SOURCES = ["truth", "estimate"]

# (id, walk args, achieved key, expected, tolerance) — tolerances from the walking issue
CASES = [
    ("forward_0.5", ("--vx", "0.5"), "vx", 0.5, 0.05),
    ("forward_1.0", ("--vx", "1.0"), "vx", 1.0, 0.1),
    ("backward_0.4", ("--vx", "-0.4"), "vx", -0.4, 0.08),
    ("left_0.25", ("--vx", "0", "--vy", "0.25"), "vy", 0.25, 0.06),
    ("right_0.25", ("--vx", "0", "--vy", "-0.25"), "vy", -0.25, 0.06),
    ("turn_0.5", ("--vx", "0", "--yaw-rate", "0.5"), "yaw_rate", 0.5, 0.1),
]


@pytest.mark.parametrize("source", SOURCES)
@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_walks_at_the_commanded_velocity(tmp_path, record_property, case, source):
    name, args, key, expected, tolerance = case
    r = run(tmp_path, "walk", "--duration", "20", "--state-source", source, *args)
    s = r.summary
    record_property("measured", describe(r))
    assert r.exit_code == 0 and not s["fell"], describe(r)
    assert s["achieved"][key] == pytest.approx(expected, abs=tolerance), describe(r)
    assert s["steps"] >= 20
    if name == "forward_0.5" and source == "estimate":  # the estimator issue's recorded-run check
        e = s["estimator_error"]
        assert e["velocity_rms_mps"] <= 0.05, e
        assert e["orientation_rms_rad"] <= 0.01, e
        assert e["horizontal_drift_m"] <= 0.01 * s["distance_m"], e


@pytest.mark.parametrize("source", SOURCES)
def test_survives_30_Ns_pushes_from_four_sides_while_walking(tmp_path, record_property, source):
    pushes = [f"{t},300,{d},0.1" for t, d in ((7.0, 0), (10.0, 180), (13.0, 90), (16.0, 270))]
    r = run(tmp_path, "walk", "--vx", "0.5", "--duration", "20", "--state-source", source,
            *[a for p in pushes for a in ("--push", p)])
    s = r.summary
    record_property("measured", f"{describe(r)}, survived={[p['survived'] for p in s['pushes']]}")
    assert not s["fell"], describe(r)
    assert [p["survived"] for p in s["pushes"]] == [True] * 4, s["pushes"]
    assert s["achieved"]["vx"] == pytest.approx(0.5, abs=0.1)


@pytest.mark.parametrize("source, drop", [("estimate", 0.05), ("truth", 0.10)])
def test_walks_blind_over_two_terrain_drops_at_0_7(tmp_path, record_property, source, drop):
    """The paper's blind drops at 0.7 m/s: the floor falls by `drop` under the robot at 9 s (on
    the estimate, late in a right stance: the left foot is about to land) and by as much again
    at 12 s, unannounced to controller and estimator. On the estimate, with the late swing held
    at its frozen target (`walking.swing.late_target = "hold"`, the code before 2026-12-21), the
    robot fell sideways 1.9 s after the first 5 cm drop. On truth, with the references fully
    latched (`walking.follow_floor_height = false`, before 2026-12-22), it fell after the first
    10 cm drop."""
    r = run(tmp_path, "walk", "--vx", "0.7", "--duration", "15", "--state-source", source,
            "--terrain", f"9,{-drop}", "--terrain", f"12,{-2 * drop}")
    s = r.summary
    assert r.exit_code == 0 and not s["fell"], describe(r)
    truth = r.truth()
    t, height = truth["t"], truth["com"][:, 2] - truth["terrain"]  # CoM above the floor [m]
    assert truth["terrain"][t < 8.9].max() == 0.0  # the drops happened when scheduled
    assert truth["terrain"][(t > 9.1) & (t < 11.9)] == pytest.approx(-drop)
    assert truth["terrain"][t > 12.1] == pytest.approx(-2 * drop)
    before, after = height[(t > 8.0) & (t < 9.0)].mean(), height[t > 14.0].mean()
    record_property("measured", f"{describe(r)}, CoM above the floor {before:.3f} m before, {after:.3f} after")
    assert after == pytest.approx(before, abs=0.04)  # walking on at its height, 2 drops lower
    assert s["achieved"]["vx"] == pytest.approx(0.7, abs=0.1), describe(r)
