"""The launcher reports a silent child (SIGSTOPped) within 0.5 s and its return, with the fast
stand-ins for sim and estimator (tests/launcher/fake_nodes.py) and the PD responder."""

from __future__ import annotations

import json
import os
import signal
import time

import pytest

from helpers.procs import ROOT, fresh_url, stop
from safety_support import launch, run_argv
from test_safety_kill import Watcher

pytestmark = pytest.mark.integration

FAKE = ROOT / "tests" / "launcher" / "fake_nodes.py"
PD = ROOT / "tests" / "helpers" / "pd_responder.py"


def test_a_stopped_process_is_reported_silent_within_half_a_second_and_back_when_continued(tmp_path):
    url, out = fresh_url(), tmp_path / "run"
    argv = run_argv(url, out, "stand", "--duration", "120", "--no-recorder",
                    "--process-cmd", f"sim={{python}} {FAKE} sim --lcm-url {{lcm_url}}",
                    "--process-cmd", f"estimator={{python}} {FAKE} estimator --lcm-url {{lcm_url}}",
                    "--process-cmd", f"controller={{python}} {PD} --lcm-url {{lcm_url}}")
    proc = launch(argv, tmp_path / "launcher.log")
    watch = Watcher(url)
    try:
        watch.until(lambda: watch.sim_utime >= 300_000 and "estimator" in watch.pids, 60.0, "sim t = 0.3 s")
        pid = watch.pids["estimator"]
        os.kill(pid, signal.SIGSTOP)
        stopped_at = time.monotonic()
        time.sleep(1.0)
        while watch.lc.handle_timeout(0):  # what was sent before the stop
            pass
        before = watch.heartbeats["estimator"]
        os.kill(pid, signal.SIGCONT)
        watch.until(lambda: watch.heartbeats["estimator"] > before, 10.0, "the estimator's heartbeat again")
        time.sleep(0.5)  # the launcher saw the same heartbeat; let it report the return
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        stop(proc)
    s = json.loads((out / "summary.json").read_text())
    mine = [e for e in s["process_events"] if e["process"] == "estimator" and e["pid"] == pid]
    assert [e["event"] for e in mine][:2] == ["silent", "heartbeat resumed"], s["process_events"]
    assert mine[0]["wall_monotonic_s"] - stopped_at < 0.5
    assert mine[1]["wall_monotonic_s"] > stopped_at + 1.0
    print(f"\nsilent reported {mine[0]['wall_monotonic_s'] - stopped_at:.3f} s after SIGSTOP")
