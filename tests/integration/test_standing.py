"""Standing balance on the whole-body QP, real processes over LCM (issue: WBC and standing)."""

import numpy as np
import pytest

from runs import describe, run

pytestmark = pytest.mark.integration


def scenario_file(tmp_path, segments: dict[str, dict], duration: float) -> str:
    """A stand scenario TOML with timed standing commands (CoM offsets, pelvis height)."""
    lines = ['name = "stand_shift"', f"duration_s = {duration}", f"steady_window_s = [{duration / 2}, {duration}]"]
    for name, fields in segments.items():
        lines.append(f"\n[segments.{name}]")
        lines += [f"{k} = {v}" for k, v in fields.items()]
    lines += ["\n[pushes]", "\n[terrain]"]
    path = tmp_path / "stand_shift.toml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.mark.parametrize("source", ["truth", "estimate"])
def test_stands_ten_seconds_with_little_com_drift(tmp_path, source):
    r = run(tmp_path, "stand", "--duration", "10", "--state-source", source)
    s = r.summary
    assert r.exit_code == 0 and not s["fell"], describe(r)
    truth = r.truth()
    settled = truth["t"] >= 1.0
    drift = np.linalg.norm(truth["com"][settled, :2] - truth["com"][settled][0, :2], axis=1)
    assert drift.max() < 0.01, f"CoM drift {drift.max():.4f} m"
    assert s["state_source"] == source and s["steps"] == 0
    for key in ("controller_tick", "qp_solve", "estimator_tick"):
        assert s["timing_ms"][key]["p50"] > 0, s["timing_ms"]


def test_follows_a_lateral_com_shift_and_a_pelvis_height_change(tmp_path):
    path = scenario_file(tmp_path, {
        "stand": {"t_s": 0.0},
        "shift": {"t_s": 2.0, "com_offset_y": 0.03},
        "lower": {"t_s": 6.0, "com_offset_y": 0.03, "pelvis_height_offset": -0.05},
    }, duration=10.0)
    r = run(tmp_path, path, "--state-source", "truth")
    assert not r.summary["fell"], describe(r)
    truth = r.truth()
    t, com, base = truth["t"], truth["com"], truth["base_position"]
    before = com[(t > 1.0) & (t < 2.0), 1].mean()
    shifted = com[(t > 4.5) & (t < 6.0), 1].mean()
    assert shifted - before == pytest.approx(0.03, abs=0.005)
    z_before = base[(t > 4.5) & (t < 6.0), 2].mean()
    z_after = base[(t > 8.5), 2].mean()
    assert z_after - z_before == pytest.approx(-0.05, abs=0.01)


@pytest.mark.parametrize("source", ["truth", "estimate"])
def test_rejects_10_Ns_pushes_from_four_sides_without_stepping(tmp_path, source):
    pushes = [f"{t},100,{d},0.1" for t, d in ((2.0, 0), (5.0, 180), (8.0, 90), (11.0, 270))]
    r = run(tmp_path, "stand", "--duration", "15", "--state-source", source,
            *[a for p in pushes for a in ("--push", p)])
    s = r.summary
    assert not s["fell"], describe(r)
    assert s["steps"] == 0
    assert [p["survived"] for p in s["pushes"]] == [True] * 4, s["pushes"]
    assert all(p["force_n"] * p["duration_s"] == pytest.approx(10.0) for p in s["pushes"])
