"""SimConfig and the `sim` command line reject bad values with a message naming the key."""

from __future__ import annotations

import os
import subprocess

import pytest

from helpers.procs import ROOT, fresh_url
from quickster_hil.config import ConfigError, dump_toml, load
from quickster_hil.robot import load_robot
from sim_server.config import SimConfig
from sim_server.mujoco_backend import MujocoBackend
from sim_support import sim_argv


def test_defaults_round_trip_through_toml(tmp_path):
    path = tmp_path / "sim.toml"
    path.write_text(dump_toml(SimConfig()))
    assert load(SimConfig, path) == SimConfig()


def test_unknown_key_is_rejected_with_its_name(tmp_path):
    path = tmp_path / "sim.toml"
    path.write_text("[noise]\ngyro_std = 0.01\ngyro_stdev = 0.02\n")
    with pytest.raises(ConfigError, match=r"unknown key 'noise\.gyro_stdev'"):
        load(SimConfig, path)


@pytest.mark.parametrize("key, value", [("command.timeout", 0.0), ("noise.accel_std", -1.0),
                                        ("lockstep.tick_wait", 0.0), ("control_period", 0.5),
                                        ("damping.kd_per_torque_limit", 0.0), ("seed", -1)])
def test_out_of_range_values_are_rejected_with_their_key(key, value):
    with pytest.raises(ConfigError, match=f"'{key}'"):
        load(SimConfig, None, {key: value})


def test_control_period_must_be_a_multiple_of_the_physics_step():
    with pytest.raises(ConfigError, match="'control_period'.*whole multiple"):
        MujocoBackend(load_robot(), SimConfig(control_period=0.0012))


def run_sim(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(sim_argv(fresh_url(), *args), cwd=ROOT, capture_output=True, text=True,
                          timeout=60, env={**os.environ, **(env or {})})


@pytest.mark.integration
def test_the_sim_command_exits_2_naming_the_bad_key(tmp_path):
    path = tmp_path / "sim.toml"
    path.write_text("[lockstep]\ntick_wait = 0.05\nbogus = 1\n")
    result = run_sim("--config", str(path))
    assert result.returncode == 2 and "unknown key 'lockstep.bogus'" in result.stderr
    result = run_sim("--set", "command.timeout=5")
    assert result.returncode == 2 and "'command.timeout' must be in [0.001, 1] s" in result.stderr
    result = run_sim("--duration", "-1")
    assert result.returncode == 2 and "'--duration'" in result.stderr
    result = run_sim("--viewer", env={"DISPLAY": "", "WAYLAND_DISPLAY": ""})
    assert result.returncode == 2 and "'--viewer' needs a display" in result.stderr


@pytest.mark.integration
def test_the_sim_writes_its_config_and_gives_up_clearly_when_no_controller_answers(tmp_path):
    path = tmp_path / "resolved_sim.toml"
    result = run_sim("--set", "lockstep.startup_timeout=0.5", "--seed", "7", "--write-config", str(path))
    assert result.returncode == 1
    assert "no valid JOINT_COMMAND within lockstep.startup_timeout = 0.5 s" in result.stderr
    resolved = load(SimConfig, path)
    assert resolved.seed == 7 and resolved.lockstep.startup_timeout == 0.5
