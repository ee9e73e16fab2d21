"""Where a recording goes: always the .rrd file, plus a live viewer when asked and available.

The default blueprint is sent with the recording (to the file and to the viewer).
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import rerun as rr

from quickster_hil.recorder.blueprint import default_blueprint
from quickster_hil.recorder.paths import APPLICATION_ID

VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"  # where `rerun` (spawned) listens by default


def open_recording(out: str | Path, spawn: bool = False, connect: str | None = None) -> rr.RecordingStream:
    """A RecordingStream writing `out`; with spawn/connect it also streams to a viewer."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APPLICATION_ID)
    sinks: list = [rr.FileSink(str(out))]
    if spawn:
        url = _spawn_viewer(rec)
        if url:
            sinks.append(rr.GrpcSink(url))
    if connect:
        sinks.append(rr.GrpcSink(connect))
    rec.set_sinks(*sinks, default_blueprint=default_blueprint())
    return rec


def _spawn_viewer(rec: rr.RecordingStream) -> str | None:
    """Start a viewer; None (file only) when there is no viewer binary or it cannot start."""
    if shutil.which("rerun") is None:
        print("[recorder] no `rerun` viewer on PATH: writing the file only", file=sys.stderr)
        return None
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("[recorder] no display for a viewer: writing the file only (use --connect to stream to a "
              "viewer elsewhere)", file=sys.stderr)
        return None
    try:
        rec.spawn(connect=False)
    except Exception as exc:  # noqa: BLE001 - a missing display must not stop the recording
        print(f"[recorder] could not spawn a viewer ({exc}): writing the file only", file=sys.stderr)
        return None
    return VIEWER_URL


def close_recording(rec: rr.RecordingStream, timeout_s: float = 10.0) -> None:
    """Flush everything and close the sinks so the .rrd is complete (footer written).

    An unreachable viewer makes flush raise after its timeout; the file is complete anyway.
    """
    try:
        rec.flush(timeout_sec=timeout_s)
    except RuntimeError as exc:
        print(f"[recorder] live viewer: {exc} (the .rrd file is complete)", file=sys.stderr)
    rec.disconnect()
