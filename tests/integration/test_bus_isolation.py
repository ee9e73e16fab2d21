"""Runs never cross: a private bus per run, a bus in use refused before anything starts, a bad URL
refused, and a second sim joining a walking run's bus named and damped by the controller, with
no process dying (real processes, real LCM, each test on buses of its own)."""

from __future__ import annotations

import json
import subprocess
import time

import lcm
import pytest

from helpers.procs import ROOT, fresh_url, quickster, started, stop
from quickster_hil import channels
from quickster_hil.bus import with_receive_buffer

pytestmark = pytest.mark.integration


def launch(argv: list[str], log_path) -> subprocess.Popen:
    with open(log_path, "wb") as out:
        return subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT, start_new_session=True)


def decoded(log_path, channel: str) -> list:
    out = []
    for event in lcm.EventLog(str(log_path), "r"):
        if event.channel == channel:
            try:
                out.append(channels.TYPES[channel].decode(event.data))
            except Exception:  # noqa: BLE001 - not one of ours
                continue
    return out


def run_cli(args: list[str], timeout_s: float = 600.0) -> subprocess.CompletedProcess:
    return subprocess.run(quickster(*args), cwd=ROOT, capture_output=True, text=True, timeout=timeout_s)


def test_four_runs_started_together_get_four_buses_and_all_pass(tmp_path):
    procs = [subprocess.Popen(quickster("run", "stand", "--duration", "2", "--out", str(tmp_path / f"r{i}"),
                                        "--no-recorder", "--quiet"), cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, start_new_session=True) for i in range(4)]
    try:
        codes = [p.wait(timeout=600) for p in procs]
    finally:
        for p in procs:
            stop(p)
    summaries = [json.loads((tmp_path / f"r{i}" / "summary.json").read_text()) for i in range(4)]
    assert codes == [0] * 4, [p.stdout.read() for p in procs]
    assert [s["outcome"] for s in summaries] == ["completed"] * 4
    assert len({s["lcm_url"] for s in summaries}) == 4
    for s in summaries:
        assert s["lcm_url"].startswith("udpm://239.255.76.67:") and s["lcm_url"].endswith("?ttl=0")
        assert s["fell"] is False and s["error"] is None
        assert s["rejected"]["launcher"] == {} and "foreign" not in json.dumps(s["rejected"])


@pytest.mark.parametrize("url, why", [("foo", "only udpm://"), ("udpm://239.255.76.67:7667?ttl=1", "ttl=1"),
                                      ("udpm://10.0.0.1:7667?ttl=0", "not a multicast"),
                                      ("udpm://239.255.76.67?ttl=0", "give a port")])
def test_a_bad_url_is_refused_and_nothing_starts(tmp_path, url, why):
    out = tmp_path / "run"
    result = run_cli(["run", "stand", "--duration", "1", "--out", str(out), "--lcm-url", url], timeout_s=60)
    assert result.returncode == 2 and why in result.stderr, result.stderr
    assert not out.exists()


def test_a_bus_in_use_is_refused_before_anything_starts(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    with started(quickster("sim", "--lcm-url", url, "--no-noise"), tmp_path / "squatter.log") as squatter:
        deadline = time.monotonic() + 60
        while b"waiting for JOINT_COMMAND" not in (tmp_path / "squatter.log").read_bytes():
            assert time.monotonic() < deadline and squatter.poll() is None
            time.sleep(0.1)
        result = run_cli(["run", "stand", "--duration", "1", "--out", str(out), "--lcm-url", url], timeout_s=120)
        assert squatter.poll() is None  # left alone
    assert result.returncode == 1, result.stdout + result.stderr
    assert "is in use, nothing was started" in result.stderr
    assert "ROBOT_STATE" in result.stderr and f"sim (pid {squatter.pid})" in result.stderr
    assert "written to" not in result.stdout and "open it with" not in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"] == "error" and "is in use" in summary["error"] and summary["processes"] == {}
    assert sorted(p.name for p in (out / "logs").iterdir()) == []


class Clock:
    """Sim time on a bus, from SIM_TRUTH's header (any publisher)."""

    def __init__(self, url: str):
        self.lc, self.utime = lcm.LCM(with_receive_buffer(url)), -1
        self.lc.subscribe(channels.SIM_TRUTH, self._on)

    def _on(self, _channel, data: bytes) -> None:
        self.utime = max(self.utime, int.from_bytes(data[8:16], "big", signed=True))

    def until(self, utime: int, timeout_s: float, alive) -> None:
        deadline = time.monotonic() + timeout_s
        while self.utime < utime:
            assert time.monotonic() < deadline and alive(), f"sim time {self.utime} us, waiting for {utime}"
            self.lc.handle_timeout(50)


def test_a_second_sim_on_a_walking_runs_bus_is_named_and_damped_and_nothing_dies(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    clock = Clock(url)
    proc = launch(quickster("run", "walk", "--vx", "0.5", "--duration", "12", "--state-source", "truth",
                            "--out", str(out), "--lcm-url", url, "--quiet"), tmp_path / "launcher.log")
    try:
        clock.until(3_000_000, 600, lambda: proc.poll() is None)
        with started(quickster("sim", "--lcm-url", url, "--no-noise"), tmp_path / "intruder.log") as intruder:
            code = proc.wait(timeout=300)
            assert intruder.poll() is None  # the intruder itself is left alone, alive
    finally:
        stop(proc)
    s = json.loads((out / "summary.json").read_text())
    assert code == 1 and s["outcome"] == "error" and "did not start" in s["error"], s["error"]
    assert f"sim (pid {intruder.pid})" in s["error"]
    assert [e for e in s["process_events"] if e["event"] == "died"] == []
    assert all(p["stopped_by"] == "SIGINT" and p["exit_code"] == 0 for p in s["processes"].values()), s["processes"]
    for name in ("sim", "estimator", "controller", "logger"):
        assert "Traceback" not in (out / "logs" / f"{name}.log").read_text(errors="replace"), name
    damped = [c for c in s["controller_safety"] if c["state"] == "damping"]
    assert damped and damped[0]["message"].startswith("second publisher on "), s["controller_safety"]
    assert f"pid {intruder.pid}" in damped[0]["message"]
    assert "second publisher on" in (out / "logs" / "controller.log").read_text()
    controller = next(b.publisher_id for b in decoded(out / "log.lcm", channels.HEARTBEAT) if b.process == "controller")
    statuses = [m for m in decoded(out / "log.lcm", channels.CONTROLLER_STATUS) if m.publisher_id == controller]
    assert statuses[-1].safety_state == "damping" and statuses[-1].message.startswith("second publisher on")


class Statuses:
    """CONTROLLER_STATUS (whole, first-seen messages only) and the newest SIM_TRUTH on a bus."""

    def __init__(self, url: str):
        from quickster_hil.bus import Bus

        self.bus = Bus(url, log_errors=False)
        self.statuses, self.truth = [], None
        self.bus.subscribe(channels.CONTROLLER_STATUS, self.statuses.append)
        self.bus.subscribe(channels.SIM_TRUTH, lambda m: setattr(self, "truth", m))

    def until(self, predicate, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            if self.bus.wait_readable(0.05):
                self.bus.drain()


def test_a_restarted_sim_is_damped_until_its_clock_is_confirmed_then_the_controller_stands_it_up(tmp_path):
    url = fresh_url()
    watch = Statuses(url)
    sim = ["sim", "--lcm-url", url, "--no-noise"]
    with started(quickster("estimator", "--lcm-url", url), tmp_path / "estimator.log") as estimator, \
            started(quickster("controller", "--lcm-url", url), tmp_path / "controller.log") as controller:
        with started(quickster(*sim), tmp_path / "sim1.log"):
            watch.until(lambda: watch.truth is not None and watch.truth.utime >= 2_000_000, 600, "sim t = 2 s")
        before = len(watch.statuses)
        time.sleep(0.3)  # the first sim is gone
        with started(quickster(*sim), tmp_path / "sim2.log"):
            watch.until(lambda: watch.truth is not None and watch.truth.utime < 1_000_000, 120, "the new sim")
            watch.until(lambda: watch.truth.utime >= 1_500_000, 600, "the new sim at t = 1.5 s")
            standing = watch.truth.base_position_in_world[2]
        assert estimator.poll() is None and controller.poll() is None  # nothing died
    after = watch.statuses[before:]
    first = next(i for i, m in enumerate(after) if m.safety_state == "damping")
    assert after[first].message.startswith("robot restarted: clock restarted"), after[first].message
    armed = [m for m in after[first:] if m.safety_state == "armed"]
    assert armed and armed[0].message == "catch: stand" and armed[0].utime >= 50_000  # 50 ms confirmed first
    assert standing > 0.8, standing  # on its feet at t = 1.5 s of the new sim
    for name in ("estimator.log", "controller.log"):
        assert "Traceback" not in (tmp_path / name).read_text(), name
