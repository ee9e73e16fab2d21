"""`quickster-hil bus-check` and the controller's disarmed start on a robot bus: the checks
(pure), then real processes against the sim's bus and a test-only fake driver."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import lcm
import pytest

import lcmtypes
from fake_driver import at_rest
from helpers.host import realtime_machine
from helpers.procs import ROOT, fresh_url, quickster, started
from quickster_hil import channels
from quickster_hil.bus_check import Limits, check_robot_states, failed, rate_check
from quickster_hil.robot import load_robot

DRIVER = Path(__file__).resolve().parent / "fake_driver.py"
PD = ROOT / "tests" / "helpers" / "pd_responder.py"
ROBOT = load_robot().config


def messages(fault: str = "none", n: int = 50):
    import numpy as np

    rng = np.random.default_rng(0)
    out = []
    for k in range(n):
        msg = at_rest(ROBOT.joint_names, ROBOT.nominal_posture, rng, fault)
        msg.utime = 1000 * k
        out.append(lcmtypes.robot_state_t.decode(msg.encode()))
    return out


def test_checks_pass_at_rest_and_name_each_fault():
    times = [k * 1e-3 for k in range(50)]
    assert failed(check_robot_states(messages(), ROBOT.joint_names, Limits(), times)) == []
    assert failed(check_robot_states(messages("wrong_names"), ROBOT.joint_names, Limits(), times)) == ["joint names"]
    assert failed(check_robot_states(messages("zero_quat"), ROBOT.joint_names, Limits(), times)) == ["imu orientation"]
    assert failed(check_robot_states(messages("nan_imu"), ROBOT.joint_names, Limits(), times)) == ["accelerometer"]
    assert failed(check_robot_states([], ROBOT.joint_names)) == ["received"]
    moving = messages()
    for m in moving:
        m.imu_accel = [0.0, 3.0, 12.0]
    assert failed(check_robot_states(moving, ROBOT.joint_names, Limits(), times)) == ["accelerometer"]
    assert failed(check_robot_states(moving, ROBOT.joint_names, Limits(), None, at_rest=False)) == []
    backwards = messages()
    backwards[10].utime = 0
    assert failed(check_robot_states(backwards, ROBOT.joint_names, Limits(), times)) == ["utime"]


def test_rate_check_uses_the_robot_clock_and_bounds_the_arrival_rate():
    utimes_950 = [round(k * 1e6 / 950.0) for k in range(100)]
    burst = [0.0] + [0.05 + k / 1200.0 for k in range(99)]  # a stalled listener draining: ~1070 Hz arriving
    assert rate_check(utimes_950, [k / 950.0 for k in range(100)], Limits(1000.0, 0.1)).passed
    assert rate_check(utimes_950, burst, Limits(1000.0, 0.1)).passed
    slow = rate_check([round(k * 1e6 / 850.0) for k in range(100)], [k / 850.0 for k in range(100)], Limits(1000.0, 0.1))
    assert not slow.passed and slow.detail.startswith("850.0 Hz on the robot's clock")
    lying = rate_check([k * 1000 for k in range(100)], [k / 400.0 for k in range(100)], Limits(1000.0, 0.1))
    assert not lying.passed and "400.0 Hz arriving" in lying.detail
    lost = rate_check([k * 1000 for k in range(0, 200, 2)], [k / 500.0 for k in range(100)], Limits(1000.0, 0.1))
    assert not lost.passed and lost.detail.startswith("500.0 Hz")


def bus_check(url: str, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(quickster("bus-check", "--lcm-url", url, "--duration", "1.5", *extra), cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


def wait_for(url: str, channel: str, predicate, timeout_s: float):
    """The first message on `channel` for which predicate(msg) holds."""
    lc, found = lcm.LCM(url), []
    lc.subscribe(channel, lambda _c, data: found.append(channels.TYPES[channel].decode(data)))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        lc.handle_timeout(20)
        hits = [m for m in found if predicate(m)]
        if hits:
            return hits[0]
    raise AssertionError(f"no matching {channel} within {timeout_s} s (last: {found[-1:]})")


@pytest.mark.integration
@pytest.mark.realtime  # the rate check needs a sim that keeps 1 kHz in real time
def test_bus_check_passes_on_the_sims_bus(tmp_path):
    with realtime_machine():
        url = fresh_url()
        with started([sys.executable, str(PD), "--lcm-url", url], tmp_path / "pd.log"), \
                started(quickster("sim", "--lcm-url", url, "--realtime", "--duration", "30"), tmp_path / "sim.log"):
            # the PD hold is a statue: it tips over at ~1.6 s and lies at rest from ~2.5 s on
            wait_for(url, channels.SIM_TRUTH, lambda m: m.utime >= 2_700_000, 60.0)
            result = bus_check(url)
        assert result.returncode == 0, result.stdout + result.stderr
        assert "PASS: all checks passed" in result.stdout and "FAIL" not in result.stdout


@pytest.mark.integration
@pytest.mark.parametrize("fault, rate, check, detail", [
    ("wrong_names", 1000, "joint names", "missing ['left_hip_yaw'"),
    ("zero_quat", 1000, "imu orientation", "norm 0.000"),
    ("nan_imu", 1000, "accelerometer", "imu_accel is not finite"),
    ("none", 300, "rate", r"(\d+\.\d) Hz on the robot's clock"),
])
def test_bus_check_fails_naming_the_reason(tmp_path, fault, rate, check, detail):
    url = fresh_url()
    with started([sys.executable, str(DRIVER), "--lcm-url", url, "--fault", fault, "--rate-hz", str(rate)],
                 tmp_path / "driver.log"):
        result = bus_check(url)
    assert result.returncode == 1, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert lines[-1] == f"FAIL: {check}", result.stdout
    row = next(line for line in lines if line.strip().startswith(f"FAIL  {check}"))
    if check == "rate":  # the rate it names is the driver's, which a loaded machine makes 29x-30x Hz
        named = re.search(detail, row)
        assert named and float(named.group(1)) == pytest.approx(rate, rel=0.03), row
    else:
        assert detail in row, row


def test_bus_check_without_any_robot_state_fails(tmp_path):
    result = subprocess.run(quickster("bus-check", "--lcm-url", fresh_url(), "--duration", "0.3"), cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "FAIL  received" in result.stdout and result.stdout.endswith("FAIL: received\n")


def request(url: str, action: str) -> subprocess.CompletedProcess:
    return subprocess.run(quickster("controller", "--lcm-url", url, "--request", action), cwd=ROOT,
                          capture_output=True, text=True, timeout=60)


@pytest.mark.integration
def test_on_a_robot_bus_the_controller_damps_until_an_arm_request_passes_its_checks(tmp_path):
    url = fresh_url()
    with started([sys.executable, str(DRIVER), "--lcm-url", url], tmp_path / "driver.log"), \
            started(quickster("controller", "--lcm-url", url), tmp_path / "controller.log") as controller:
        hb = wait_for(url, channels.HEARTBEAT, lambda m: m.process == "controller"
                      and m.status.startswith("disarmed: robot bus"), 60.0)
        damping = wait_for(url, channels.JOINT_COMMAND, lambda m: True, 5.0)
        assert damping.mode == damping.MODE_DAMPING and damping.state_utime > 0
        armed = request(url, "arm")
        assert armed.returncode == 0 and "armed" in armed.stdout, armed.stdout + armed.stderr
        # no estimator on this bus: once armed, no usable state comes and the wall-time watchdog holds
        hold = wait_for(url, channels.CONTROLLER_STATUS, lambda m: m.safety_state == "hold", 5.0)
        assert hold.message.startswith("stale state: none for")  # ms of robot time, or wall time
        disarmed = request(url, "disarm")
        assert disarmed.returncode == 0, disarmed.stderr
        wait_for(url, channels.CONTROLLER_STATUS, lambda m: m.safety_state == "disarmed", 5.0)
        controller.send_signal(signal.SIGTERM)
        assert controller.wait(timeout=30) == 0
    assert hb.status == "disarmed: robot bus: waiting for an ARM request (or start with --arm)"
    assert "sent damping for 50 cycles" in (tmp_path / "controller.log").read_text()


@pytest.mark.integration
def test_an_arm_request_on_a_bad_bus_is_refused_naming_the_check(tmp_path):
    url = fresh_url()
    with started([sys.executable, str(DRIVER), "--lcm-url", url, "--rate-hz", "300"], tmp_path / "driver.log"), \
            started(quickster("controller", "--lcm-url", url), tmp_path / "controller.log"):
        wait_for(url, channels.HEARTBEAT, lambda m: m.process == "controller" and m.status.startswith("disarmed"),
                 60.0)
        refused = request(url, "arm")
        status = wait_for(url, channels.CONTROLLER_STATUS, lambda m: "arm refused" in m.message, 5.0)
    assert refused.returncode == 1 and "refused: rate:" in refused.stderr, refused.stdout + refused.stderr
    assert status.safety_state == "disarmed" and "rate:" in status.message


@pytest.mark.integration
def test_the_sim_drops_the_configured_fraction_of_states_and_delays_commands(tmp_path):
    url = fresh_url()
    lc = lcm.LCM(url)
    seen = {channels.ROBOT_STATE: set(), channels.SIM_TRUTH: set()}
    for ch, utimes in seen.items():
        lc.subscribe(ch, lambda _c, data, u=utimes: u.add(int.from_bytes(data[8:16], "big", signed=True))) \
            .set_queue_capacity(100_000)
    sim_log = tmp_path / "sim.log"
    argv = quickster("sim", "--lcm-url", url, "--realtime", "--duration", "3", "--set",
                     "faults.state_drop_fraction=0.05", "--set", "faults.command_latency_max=0.002")
    with started([sys.executable, str(PD), "--lcm-url", url], tmp_path / "pd.log"), started(argv, sim_log) as sim:
        deadline = time.monotonic() + 90
        while sim.poll() is None and time.monotonic() < deadline:
            lc.handle_timeout(20)
    ticks = seen[channels.SIM_TRUTH] - {0}
    lost = len(ticks - seen[channels.ROBOT_STATE])
    assert 0.035 < lost / len(ticks) < 0.065, (lost, len(ticks))
    found = re.search(r"faults: dropped (\d+) ROBOT_STATE, delayed (\d+) commands", sim_log.read_text())
    assert found and int(found.group(2)) > 1000, sim_log.read_text()
