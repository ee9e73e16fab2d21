"""The real sim process in --realtime mode against the PD responder over real LCM."""

from __future__ import annotations

import re

import pytest

from helpers.host import realtime_machine
from helpers.procs import fresh_url, started
from quickster_hil import channels
from sim_support import Listener, responder_argv, sim_argv

pytestmark = [pytest.mark.integration, pytest.mark.realtime]  # real time needs the CPU to itself


def test_sim_time_tracks_wall_time_within_2_percent(tmp_path):
    """Over 10 s after start-up, the sim's own heartbeats (sim utime and the wall clock they
    were sent at) advance at the same rate within 2 %, once the time the sim says it dropped
    (machine stalls beyond its catch-up limit) is counted."""
    with realtime_machine():
        url = fresh_url()
        listener = Listener(url, (channels.HEARTBEAT,))
        log_path = tmp_path / "sim.log"
        with started(responder_argv(url), tmp_path / "responder.log"), \
                started(sim_argv(url, "--realtime", "--duration", "10.5"), log_path) as sim:
            assert listener.pump_until_exit(sim, 60.0) == 0
        beats = [hb for hb in listener.sim_heartbeats() if hb.utime >= 500_000]
        first, last = beats[0], beats[-1]
        assert first.utime < 700_000 and last.utime == 10_500_000
        sim_s = (last.utime - first.utime) * 1e-6
        wall_s = (last.wall_utime - first.wall_utime) * 1e-6
        log = log_path.read_text()
        counts = re.search(r"overruns \d+, dropped ([\d.]+) s", log)
        assert counts, log
        # A stall of the whole machine (seen here: 75-280 ms, every process silent) is more than the
        # sim may catch up on (realtime.max_catchup_ticks): it skips that time and reports it as
        # dropped. The pacing itself must account for every wall second: sim + dropped = wall.
        dropped_s = float(counts.group(1))
        assert abs((sim_s + dropped_s) / wall_s - 1.0) < 0.02, (sim_s, dropped_s, wall_s, log)
        assert dropped_s < 0.5, log  # and stalls are rare
