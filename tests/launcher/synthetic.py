"""Synthetic SIM_TRUTH streams with known answers, for the summary math tests."""

from __future__ import annotations

import math

import numpy as np

from quickster_hil.monitor import TruthSeries

STANDING_HEIGHT = 0.96  # m


def quat_yaw_tilt(heading: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """(N, 4) quat_wxyz: yaw `heading` about world z, then `tilt` about the body y axis."""
    cy, sy = np.cos(heading / 2), np.sin(heading / 2)
    ct, st = np.cos(tilt / 2), np.sin(tilt / 2)
    return np.stack([cy * ct, -sy * st, cy * st, sy * ct], axis=1)


def walking(duration_s: float, forward: float, left: float, yaw_rate: float, heading0: float = 0.0,
            dt: float = 0.001, sway_amplitude: float = 0.0, step_time: float = 0.5775) -> TruthSeries:
    """A base moving at constant heading-frame velocity [forward, left] while turning at
    yaw_rate, optionally swaying sideways by ±sway_amplitude with period 2 step_time."""
    t = np.arange(0.0, duration_s + dt / 2, dt)
    heading = heading0 + yaw_rate * t
    c, s = np.cos(heading), np.sin(heading)
    v = np.stack([c * forward - s * left, s * forward + c * left, np.zeros_like(t)], axis=1)
    omega_sway = math.pi / step_time
    v_sway = sway_amplitude * omega_sway * np.cos(omega_sway * t)
    v[:, 0] += -s * v_sway
    v[:, 1] += c * v_sway
    p = np.concatenate([np.zeros((1, 3)), np.cumsum(v[:-1] * dt, axis=0)]) + [0.0, 0.0, STANDING_HEIGHT]
    return series(t, p, quat_yaw_tilt(heading, np.zeros_like(t)), v)


def series(t, p, quat, v, com_vz=None, force=None, terrain=None) -> TruthSeries:
    n = len(t)
    zeros = np.zeros(n)
    return TruthSeries(np.round(np.asarray(t) * 1e6).astype(np.int64), np.asarray(p, float),
                       np.asarray(quat, float), np.asarray(v, float),
                       zeros if com_vz is None else np.asarray(com_vz, float),
                       zeros if force is None else np.asarray(force, float),
                       zeros if terrain is None else np.asarray(terrain, float))


def standing(duration_s: float, dt: float = 0.001, **columns) -> TruthSeries:
    t = np.arange(0.0, duration_s + dt / 2, dt)
    n = len(t)
    p = np.tile([0.0, 0.0, STANDING_HEIGHT], (n, 1))
    return series(t, p, quat_yaw_tilt(np.zeros(n), np.zeros(n)), np.zeros((n, 3)), **columns)
