"""The launcher's liveness report (quickster_hil/liveness.py): pure, with explicit times."""

from __future__ import annotations

import io

from quickster_hil.liveness import Liveness


def events(live: Liveness) -> list[tuple[str, str]]:
    return [(e.process, e.event) for e in live.events]


def test_silence_is_reported_after_the_timeout_and_its_end_too():
    live = Liveness(0.4, started_wall=100.0, stream=io.StringIO())
    for now in (100.1, 100.2, 100.3, 100.39):
        live.observe(now, 1.0, [("sim", 7, 100.0), ("estimator", 8, now)])
    assert events(live) == []
    live.observe(100.45, 1.0, [("sim", 7, 100.0), ("estimator", 8, 100.45)])
    assert events(live) == [("sim", "silent")]
    assert live.events[0].detail == "no heartbeat for 0.45 s" and abs(live.events[0].t_wall_s - 0.45) < 1e-9
    live.observe(100.5, 1.0, [("sim", 7, 100.0), ("estimator", 8, 100.5)])
    assert len(live.events) == 1  # once per episode
    live.observe(100.6, 1.1, [("sim", 7, 100.58), ("estimator", 8, 100.6)])
    assert events(live)[-1] == ("sim", "heartbeat resumed")


def test_a_late_launcher_does_not_call_its_children_silent():
    live = Liveness(0.4, started_wall=0.0, stream=io.StringIO())
    live.observe(1.0, None, [("sim", 7, 1.0)])
    live.observe(1.5, None, [("sim", 7, 1.0)])  # the launcher itself was away for 0.5 s
    assert events(live) == []
    live.observe(1.55, None, [("sim", 7, 1.0)])
    assert events(live) == [("sim", "silent")]


def test_death_restart_and_return_are_reported_in_order():
    out = io.StringIO()
    live = Liveness(0.4, started_wall=0.0, stream=out)
    live.died(5.0, 3.2, "estimator", 11, "killed by SIGKILL", restarting=True)
    live.restarted(5.01, 3.2, "estimator", 12, 1, 3)
    live.observe(6.0, 3.3, [("estimator", 12, None)])  # not up yet
    live.observe(8.0, 4.0, [("estimator", 12, 7.9)])
    assert events(live) == [("estimator", "died"), ("estimator", "restarted"), ("estimator", "back")]
    assert live.events[-1].detail == "first heartbeat 2.90 s after it died"
    assert "estimator (pid 11) died (sim t = 3.200 s): killed by SIGKILL; restarting it" in out.getvalue()
    assert live.as_json()[0]["wall_monotonic_s"] == 5.0
