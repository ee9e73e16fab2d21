"""`quickster-hil record --from LOG.lcm`: the same recording, offline, from an lcm-logger-format log."""

from __future__ import annotations

import re
import subprocess
import sys

import lcm
import pytest

from quickster_hil import channels
from quickster_hil.recorder import paths as P
from quickster_hil.recorder.rebuild import rebuild
from rrd_contents import rerun_cli, temporal_rows
from synthetic_stream import UNKNOWN_CHANNEL, SyntheticRun, write_log

RUN = SyntheticRun(duration_s=3.0, push_at_s=1.5)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rebuild")
    counts = write_log(RUN, folder / "log.lcm", bad=4, unknown=2)
    # The same log without one ROBOT_STATE message in the middle.
    src, dst = lcm.EventLog(str(folder / "log.lcm"), "r"), lcm.EventLog(str(folder / "lossy.lcm"), "w", overwrite=True)
    seen = 0
    for event in src:
        seen += event.channel == channels.ROBOT_STATE
        if not (event.channel == channels.ROBOT_STATE and seen == 1500):
            dst.write_event(event.timestamp, event.channel, event.data)
    src.close()
    dst.close()
    return folder, counts


def record_cli(log, out) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quickster_hil", "record", "--from", str(log), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)


def test_cli_rebuild_counts_every_message(logs):
    folder, counts = logs
    result = record_cli(folder / "log.lcm", folder / "cli.rrd")
    assert result.returncode == 0, result.stderr
    assert rerun_cli("rrd", "verify", str(folder / "cli.rrd")).returncode == 0
    rows = temporal_rows(folder / "cli.rrd")
    for channel, n in RUN.message_counts().items():
        assert rows[P.channel_count(channel)] == n
    assert rows[P.channel_decode_errors(channels.ROBOT_STATE)] == 4
    assert rows[P.unknown_channel_count(UNKNOWN_CHANNEL)] == counts[UNKNOWN_CHANNEL] == 2
    assert re.search(r"ROBOT_STATE\s+3000 messages\s+4 undecodable", result.stdout)


def test_rebuilds_of_one_log_compare_equal_and_a_lossy_one_does_not(logs):
    folder, _ = logs
    rebuild(folder / "log.lcm", folder / "a.rrd")
    rebuild(folder / "log.lcm", folder / "b.rrd")
    rebuild(folder / "lossy.lcm", folder / "lossy.rrd")
    # --unordered: the SDK's chunk batcher cuts rr.log data into chunks on a wall-clock timer, so
    # chunk boundaries differ between any two runs of the same conversion; the data do not.
    same = rerun_cli("rrd", "compare", "--unordered", str(folder / "a.rrd"), str(folder / "b.rrd"))
    assert same.returncode == 0, same.stderr[-2000:]
    different = rerun_cli("rrd", "compare", "--unordered", str(folder / "a.rrd"), str(folder / "lossy.rrd"))
    assert different.returncode != 0
    assert temporal_rows(folder / "lossy.rrd")[P.channel_count(channels.ROBOT_STATE)] == RUN.num_ticks - 1


def test_missing_log_is_an_error(tmp_path):
    result = record_cli(tmp_path / "nope.lcm", tmp_path / "x.rrd")
    assert result.returncode == 2 and "no such log file" in result.stderr
