"""Step-to-step tracking correction converges to the commanded speed on a lossy model."""

import numpy as np
import pytest

from controller.step_correction import StepCorrection, StepCorrectionConfig


def test_learns_the_speed_ratio_of_a_lossy_plant():
    """Plant: achieved stride speed = 0.8 v_eff (20 % collision loss) → g = 1.25."""
    corr = StepCorrection(StepCorrectionConfig())
    T, v_cmd, p, t, y = 0.5775, np.array([0.5, 0.0, 0.0]), np.zeros(3), 0.0, 0.1375
    for k in range(80):
        v_eff, _ = corr.effective(v_cmd, 0.275)
        p = p + np.array([0.8 * v_eff[0] * T, 0.0, 0.0])
        t += T
        y = -y
        corr.on_touchdown(t, p, np.array([p[0], y, 0.0]), 0.0, v_cmd, 0.275)
    assert corr.v_stride[0] == pytest.approx(0.5, abs=0.01)
    assert corr.ratio[0] == pytest.approx(1.25, abs=0.01)
    corr.reset()  # a new walking episode keeps what was learned
    assert corr.ratio[0] == pytest.approx(1.25, abs=0.01)


def test_ignores_strides_while_the_command_changes():
    corr = StepCorrection(StepCorrectionConfig())
    p = np.zeros(3)
    for k in range(20):
        v_cmd = np.array([0.1 * k, 0.0, 0.0])  # ramping
        p = p + np.array([0.01, 0.0, 0.0])
        corr.on_touchdown(0.5 * (k + 1), p, np.array([p[0], 0.1 * (-1) ** k, 0.0]), 0.0, v_cmd, 0.275)
    assert np.all(corr.ratio == 1.0) and corr.I_mu == 0.0


def test_the_speed_gain_falls_linearly_when_walking_fast():
    c = StepCorrectionConfig()
    corr = StepCorrection(c)
    (v_lo, v_hi) = c.fast_speeds
    assert corr.speed_gain_for(0.5) == corr.speed_gain_for(-v_lo) == c.speed_gain
    assert corr.speed_gain_for(v_hi) == corr.speed_gain_for(2.0) == pytest.approx(c.fast_speed_gain)
    assert corr.speed_gain_for(0.5 * (v_lo + v_hi)) == pytest.approx(0.5 * (c.speed_gain + c.fast_speed_gain))


@pytest.mark.parametrize("vx", [0.5, 1.4])
def test_one_learning_step_moves_the_ratio_by_the_gain_of_its_speed(vx):
    """g ← g + K_v(vx) · e/|v_cmd| on one steady stride 10 % short of the command."""
    c = StepCorrectionConfig(settle_time=0.0)
    corr = StepCorrection(c)
    T, v_cmd, y = 0.4, np.array([vx, 0.0, 0.0]), 0.1375
    for k in range(3):  # three touchdowns: the first stride
        p = np.array([0.9 * vx * T * k, 0.0, 0.0])
        corr.on_touchdown(T * (k + 1), p, np.array([p[0], y * (-1) ** k, 0.0]), 0.0, v_cmd, 0.275)
    assert corr.ratio[0] == pytest.approx(1.0 + corr.speed_gain_for(vx) * 0.1, abs=1e-9)
