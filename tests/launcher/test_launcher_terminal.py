"""The launcher's terminal: a progress line with an ETA, and warnings that never land on it."""

from __future__ import annotations

import io
import time

from quickster_hil.progress_line import FIRST_SHOWN, ProgressLine, Warnings
from test_launcher_monitor import make_monitor, truth

from quickster_hil import channels


def test_warnings_get_their_own_line_and_a_flood_is_thinned_and_counted():
    progress_out, warn_out = io.StringIO(), io.StringIO()
    bus, monitor = make_monitor(end_s=10.0)
    for k in range(2):
        bus.deliver(channels.SIM_TRUTH, truth(k * 1.0))
    monitor.first_truth_wall, monitor.last_truth_wall = time.monotonic() - 4.0, time.monotonic()
    progress = ProgressLine(monitor, 10.0, progress_out)
    progress.update()
    assert "sim   1.00 / 10.0 s  RTF 0.25  ETA   36 s" in progress_out.getvalue()
    warnings = Warnings(warn_out)
    warnings.progress = progress
    for i in range(100):
        warnings.warn("recorder silent", f"[launcher] recorder silent #{i + 1}")
    warnings.warn("controller died", "[launcher] controller died")
    lines = warn_out.getvalue().splitlines()
    shown = [n for n in range(1, 101) if n <= FIRST_SHOWN or n & (n - 1) == 0]
    assert [line.split("#")[1].split()[0] for line in lines[:-1]] == [str(n) for n in shown]
    assert lines[-1] == "[launcher] controller died"
    assert "[recorder silent: 64 so far; only some are shown]" in lines[-2]
    # the progress line was cleared before each warning and drawn again after it
    assert progress_out.getvalue().count("\r" + " " * 79 + "\r") == len(lines)
    assert warnings.summary() == "warnings: controller died x1, recorder silent x100"
