"""The sweep's log metrics on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from quickster_hil.robot import DEFAULT_MODEL
from quickster_hil.sweep import metrics


def test_rms_power_of_sinusoidal_joint_power():
    t = np.linspace(0.0, 1.0, 1000, endpoint=False)
    knee = 100.0 * np.sin(2 * np.pi * 5 * t)  # W, RMS 100/√2
    hip = np.full_like(t, 30.0)  # W, constant
    power = np.column_stack([knee, hip, np.zeros_like(t)])
    out = metrics.power_metrics(["left_knee", "left_hip_roll", "left_ankle_pitch"], power)
    assert out["rms_power_w"] == pytest.approx(np.sqrt(100.0 ** 2 / 2 + 30.0 ** 2), rel=1e-9)
    assert out["rms_power_leg_pitch_w"] == pytest.approx(100.0 / np.sqrt(2), rel=1e-9)
    assert out["sum_rms_power_w"] == pytest.approx(100.0 / np.sqrt(2) + 30.0, rel=1e-9)


def test_com_work_per_step_of_a_speed_swing():
    t = np.linspace(0.0, 2.0, 2001)
    v = 0.7 + 0.1 * np.sin(2 * np.pi * t)  # two periods: up 0.2 m/s then down, twice
    out = metrics.com_work_per_step(np.concatenate([t, t[:10]]), np.concatenate([v, v[:10]]), 80.0, 5)
    swing = 0.5 * 80.0 * (0.8 ** 2 - 0.6 ** 2)  # J per rise (and per fall) of ½ m v²
    assert out["com_positive_work_per_step_j"] == pytest.approx(2 * swing / 4, rel=2e-3)
    assert out["com_negative_work_per_step_j"] == pytest.approx(2 * swing / 4, rel=2e-3)


def test_model_mass_equals_pinocchios():
    from quickster_hil.model import load_model

    assert metrics.model_mass_kg(DEFAULT_MODEL) == pytest.approx(load_model().total_mass, rel=1e-12)
