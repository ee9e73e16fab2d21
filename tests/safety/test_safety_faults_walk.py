"""Walking 0.5 m/s under sim-side faults (real time: 5 % of ROBOT_STATE dropped, 0-2 ms extra
command latency) and under model mismatch (lockstep: ±10 % link masses, joint friction); the
controller and the estimator keep the nominal model."""

from __future__ import annotations

import os
import re

import pytest

from helpers.host import realtime_machine
from helpers.procs import fresh_url
from safety_support import log_tail, run

pytestmark = pytest.mark.integration


# Real time at 1 kHz needs about a core each for the sim, the estimator and the controller (each
# tick costs them 0.8 + 0.7 + 1.5 ms of CPU here); on fewer than 4 cores the test runs the same
# stack at a 500 Hz control rate, which this 2-core machine kept in real time at its normal speed
# (not on a slow day: then helpers.host skips the test, see there).
CONTROL_PERIOD = 0.001 if (os.cpu_count() or 1) >= 4 else 0.002  # s
# wall, a safety net for the 21 s real-time run (lockstep runs use safety_support's default)
RUN_TIMEOUT_S = 300.0


@pytest.mark.realtime  # real time needs the CPU to itself
def test_walks_20s_in_real_time_with_dropped_states_and_command_latency(tmp_path):
    with realtime_machine():
        code, s, out = run(tmp_path, fresh_url(), "walk", "--vx", "0.5", "--duration", "21", "--realtime",
                           "--no-recorder", "--sim-set", "faults.state_drop_fraction=0.05",
                           "--sim-set", "faults.command_latency_max=0.002",
                           "--sim-set", f"control_period={CONTROL_PERIOD}", timeout_s=RUN_TIMEOUT_S)
        sim = log_tail(out, "sim", 5)
        assert code == 0, (tmp_path / "launcher.log").read_text()
        print(f"\nreal time at {1 / CONTROL_PERIOD:.0f} Hz: fell {s['fell']} at {s['fall_time_s']}, achieved "
              f"{s['achieved']}, RTF {s['real_time_factor']:.3f}, controller safety "
              f"{[(round(c['t_s'], 3), c['state'], c['message'][:50]) for c in s['controller_safety']][:8]}")
        assert s["fell"] is False, s["fall_time_s"]
        assert s["achieved"]["vx"] == pytest.approx(0.5, abs=0.1)
        assert s["real_time_factor"] == pytest.approx(1.0, abs=0.05)
        # the faults were really injected: the sim's own count over the ticks it stepped (it runs on
        # a little past the scenario's end while the launcher stops it)
        counts = re.search(r"done: ([\d.]+) s sim.*faults: dropped (\d+) ROBOT_STATE, delayed (\d+) commands", sim)
        assert counts, sim
        dropped_fraction = int(counts.group(2)) / (float(counts.group(1)) / CONTROL_PERIOD)
        assert 0.04 < dropped_fraction < 0.06, dropped_fraction
        assert int(counts.group(3)) > 0.5 * float(counts.group(1)) / CONTROL_PERIOD  # 0-2 ms on most commands


MISMATCH = ("--sim-set", "mismatch.mass_scale=0.1", "--sim-set", "mismatch.frictionloss_per_torque_limit=0.005",
            "--sim-set", "mismatch.damping_per_torque_limit=0.0025")


def test_walks_with_10_percent_link_mass_errors_and_joint_friction(tmp_path):
    code, s, out = run(tmp_path, fresh_url(), "walk", "--vx", "0.5", "--duration", "20", "--no-recorder",
                       "--sim-set", "lockstep.tick_wait=2.0", *MISMATCH)
    assert code == 0, (tmp_path / "launcher.log").read_text()
    line = re.search(r"mismatch: mass ([\d.]+) -> ([\d.]+) kg \(link factors ([\d.]+)\.\.([\d.]+)\)",
                     log_tail(out, "sim", 400))
    assert line, log_tail(out, "sim")
    low, high = float(line.group(3)), float(line.group(4))
    assert 0.9 <= low < 0.95 and 1.05 < high <= 1.1  # the draw spans most of ±10 %
    print(f"\nmismatch: fell {s['fell']} at {s['fall_time_s']}, achieved {s['achieved']}")
    assert s["fell"] is False, s["fall_time_s"]
    assert s["achieved"]["vx"] == pytest.approx(0.5, abs=0.1)
