"""Sim-side fault injection and model mismatch (sim_server/faults.py, mismatch.py), pure."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from quickster_hil.config import ConfigError, load
from sim_server.config import FaultConfig, MismatchConfig, SimConfig
from sim_server.faults import CommandDelay, FaultInjector
from sim_server.mismatch import apply_mismatch


def test_drops_the_configured_fraction_of_states_reproducibly():
    draws = [FaultInjector(FaultConfig(state_drop_fraction=0.05), np.random.default_rng([3, 1])) for _ in range(2)]
    dropped = [[f.drop_state() for _ in range(20_000)] for f in draws]
    assert dropped[0] == dropped[1] and draws[0].dropped_states == sum(dropped[0])
    assert 0.05 * 20_000 - 4 * 31 < sum(dropped[0]) < 0.05 * 20_000 + 4 * 31  # ± 4 σ of the binomial


def test_command_latency_is_uniform_up_to_the_maximum():
    f = FaultInjector(FaultConfig(command_latency_max=0.002), np.random.default_rng(0))
    latency = np.array([f.command_latency() for _ in range(10_000)])
    assert latency.min() >= 0.0 and latency.max() <= 0.002
    assert latency.mean() == pytest.approx(0.001, abs=3e-5) and f.delayed_commands == 10_000


def test_faults_off_draw_nothing():
    rng = np.random.default_rng(0)
    f = FaultInjector(FaultConfig(), rng)
    assert not f.active and not f.drop_state() and f.command_latency() == 0.0
    assert rng.random() == np.random.default_rng(0).random()  # the stream was not touched


def test_delayed_commands_come_out_in_due_order():
    d = CommandDelay()
    d.push(0.003, "c")
    d.push(0.001, "a")
    d.push(0.001, "b")
    assert d.next_due() == 0.001 and d.pop_due(0.0005) == []
    assert d.pop_due(0.002) == ["a", "b"] and d.pop_due(0.01) == ["c"] and len(d) == 0


def fake_model():
    """The arrays apply_mismatch touches: world (0), a 3-link robot rooted at body 1, a floor (4)."""
    return SimpleNamespace(body_rootid=np.array([0, 1, 1, 1, 4]), body_mass=np.array([0.0, 10.0, 5.0, 2.0, 100.0]),
                           body_inertia=np.array([[0.0] * 3, [1.0, 2.0, 3.0], [0.5] * 3, [0.1] * 3, [9.0] * 3]),
                           dof_frictionloss=np.zeros(8), dof_damping=np.full(8, 0.5))


def test_mismatch_scales_each_link_and_adds_joint_friction():
    m = fake_model()
    report = apply_mismatch(m, base_body=1, dof_adr=np.array([6, 7]), torque_limit=np.array([300.0, 20.0]),
                            cfg=MismatchConfig(0.1, 0.01, 0.005), rng=np.random.default_rng(5))
    scale = m.body_mass[1:4] / np.array([10.0, 5.0, 2.0])
    assert np.all((0.9 <= scale) & (scale <= 1.1)) and len(set(np.round(scale, 9))) == 3
    assert np.allclose(m.body_inertia[1] / [1.0, 2.0, 3.0], scale[0])  # the link's density scales
    assert m.body_mass[4] == 100.0 and m.body_mass[0] == 0.0  # not the robot
    assert np.allclose(m.dof_frictionloss[6:], [3.0, 0.2]) and np.allclose(m.dof_damping[6:], [2.0, 0.6])
    assert np.all(m.dof_frictionloss[:6] == 0.0)
    assert report.nominal_mass == 17.0 and report.mass == pytest.approx(m.body_mass[1:4].sum())
    again = fake_model()
    apply_mismatch(again, 1, np.array([6, 7]), np.array([300.0, 20.0]), MismatchConfig(0.1, 0.01, 0.005),
                   np.random.default_rng(5))
    assert np.array_equal(again.body_mass, m.body_mass)  # seeded


@pytest.mark.parametrize("key, value", [("faults.state_drop_fraction", 0.9), ("faults.command_latency_max", 0.5),
                                        ("mismatch.mass_scale", 0.8), ("mismatch.damping_per_torque_limit", -1.0)])
def test_fault_and_mismatch_ranges_are_checked(key, value):
    with pytest.raises(ConfigError, match=key):
        load(SimConfig, None, {key: value})
