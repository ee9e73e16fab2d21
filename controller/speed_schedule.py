"""Gait parameters that change with the commanded forward speed (step time, l_max, K_v)."""

from __future__ import annotations


def by_speed(vx: float, speeds: tuple[float, float], at_slow: float, at_fast: float) -> float:
    """at_slow up to |vx| = speeds[0], at_fast from speeds[1], linear in between (vx in m/s)."""
    v_lo, v_hi = speeds
    s = min(max((abs(vx) - v_lo) / max(v_hi - v_lo, 1e-9), 0.0), 1.0)
    return at_slow + s * (at_fast - at_slow)
