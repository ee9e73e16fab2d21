"""One sweep point on the node that runs it: `python -m quickster_hil run ... --out DIR --quiet`
as a subprocess, then the log metrics (metrics.py) for its row.

The subprocess runs in a session of its own (a Ctrl-C on the terminal reaches the sweep, which
stops it) with a parent-death signal (SIGTERM: the launcher then stops its children and writes
its summary), from the folder that holds this very quickster_hil package, so `-m quickster_hil`
is the code Ray shipped or installed here. Without a recorder it is pinned to a CPU no other
point on this node holds, when one is free: the lockstep stack is then one core's serial work,
and spread over two CPUs its wake-ups cross CPUs (tests/conftest.py). The recorder is not part of
that pipeline and keeps up only with a core of its own, so a recorded point is not pinned.
`$QUICKSTER_LCM_URL` is dropped: each run picks a private bus of its own.
"""

from __future__ import annotations

import ctypes
import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import quickster_hil
from quickster_hil.lcm_url import URL_ENV
from quickster_hil.sweep import metrics, run_args

PR_SET_PDEATHSIG = 1  # linux/prctl.h
STOP_GRACE_S = 30.0  # s for an interrupted run to stop its processes and write its summary
CPU_LOCKS = Path(tempfile.gettempdir()) / "quickster-hil-sweep-cpus"
TAIL_CHARS = 2000
BAD_ARGUMENTS = 2  # `run`'s exit code for arguments or a configuration it refuses
# summary.json keys a row needs (the rest stays in the point's own summary.json)
SUMMARY_KEYS = ("outcome", "error", "fell", "fall_time_s", "commanded", "achieved", "steady_window_s", "steps",
                "max_com_height_accel_g", "timing_ms", "estimator_error", "pushes", "sim_time_s", "wall_time_s",
                "real_time_factor", "total_wall_time_s", "lcm_url", "lcm_log", "recording")
SMALL_FILE_BYTES = 1 << 20  # files shipped back from another node (summary, configs, logs)


def run_point(task: dict) -> dict:
    """Run one point. task: argv (list, `run SCENARIO ...`), point_dir (str), record ("full" |
    "lcm" | "none"), timeout_s (wall s), event_s (sim s or None), driver_node (str or None: the
    node of the sweep's driver; a point on another node runs in a scratch folder and ships its
    small files back). Returns a JSON-able result (see _result)."""
    here = _node_id()
    remote = task.get("driver_node") is not None and here != task["driver_node"]
    out = _scratch(task["point_dir"]) if remote else Path(task["point_dir"])
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with claimed_cpu(enabled=task["record"] != "full") as cpu:
        code, error = _run(task, out, cpu)
    result = _result(task, out, code, error, time.monotonic() - start, cpu)
    if remote:
        result["files"] = _small_files(out)
    return result


def command(task: dict, out: Path) -> list[str]:
    argv = [sys.executable, "-m", "quickster_hil", *task["argv"], "--out", str(out), "--quiet"]
    return argv + (["--no-recorder"] if task["record"] != "full" else [])


def _run(task: dict, out: Path, cpu: int | None) -> tuple[int | None, str | None]:
    """(exit code, None) or (None, why it has none: a timeout)."""
    env = {k: v for k, v in os.environ.items() if k != URL_ENV}
    (out / "summary.json").unlink(missing_ok=True)  # an earlier attempt's must not pass for this one's
    with open(out / "launcher.log", "wb") as log:
        proc = subprocess.Popen(command(task, out), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                cwd=package_root(), env=env, start_new_session=True,
                                preexec_fn=_child_setup(os.getpid(), cpu))
        try:
            return proc.wait(timeout=task["timeout_s"]), None
        except subprocess.TimeoutExpired:
            stop(proc)
            return None, f"timed out after {task['timeout_s']:.0f} s of wall time"
        finally:
            if proc.poll() is None:  # the task was cancelled (KeyboardInterrupt) or failed
                stop(proc)


def package_root() -> Path:
    """The folder holding the quickster_hil package this worker imported."""
    return Path(quickster_hil.__file__).resolve().parents[1]


def _child_setup(parent_pid: int, cpu: int | None):
    libc = ctypes.CDLL(None, use_errno=True)

    def setup() -> None:
        if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0) != 0 or os.getppid() != parent_pid:
            os._exit(125)
        if cpu is not None:
            os.sched_setaffinity(0, {cpu})

    return setup


def stop(proc: subprocess.Popen, grace_s: float = STOP_GRACE_S) -> None:
    """SIGINT the run (it stops its processes and writes summary.json), SIGKILL after grace_s."""
    try:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@contextmanager
def claimed_cpu(enabled: bool = True):
    """A CPU of this process's affinity that no other point on this node holds (flock on
    CPU_LOCKS/cpuN, released when the point ends, however it ends), or None if all are held
    (or not enabled)."""
    CPU_LOCKS.mkdir(exist_ok=True)
    held = None
    for cpu in sorted(os.sched_getaffinity(0)) if enabled else ():
        f = open(CPU_LOCKS / f"cpu{cpu}", "a")  # noqa: SIM115 - held while the point runs
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.close()
            continue
        held = (cpu, f)
        break
    try:
        yield None if held is None else held[0]
    finally:
        if held is not None:
            held[1].close()


def _result(task: dict, out: Path, code: int | None, error: str | None, wall_s: float, cpu: int | None) -> dict:
    summary = _read_summary(out)
    if error is None and code == BAD_ARGUMENTS:
        error = f"run refused its arguments: {_tail(out / 'launcher.log')}"
    elif error is None and summary is None:
        error = f"no summary.json (exit code {code}): {_tail(out / 'launcher.log')}"
    elif error is None and code != 0:
        error = (summary or {}).get("error") or f"exit code {code}: {_tail(out / 'launcher.log')}"
    result = {"exit_code": code, "error": error, "wall_s": wall_s, "host": socket.gethostname(), "cpu": cpu,
              "ran_in": str(out), "summary": None, "metrics": {}}
    if summary is not None:
        result["summary"] = {k: summary.get(k) for k in SUMMARY_KEYS}
    if error is None and summary is not None:
        result["metrics"], result["metrics_s"] = _metrics(task, out, summary)
    if task["record"] == "none":
        (out / "log.lcm").unlink(missing_ok=True)
    return result


def _metrics(task: dict, out: Path, summary: dict) -> tuple[dict, float]:
    start = time.monotonic()
    log = out / "log.lcm"
    if not log.exists():
        return {}, 0.0
    window = summary.get("steady_window_s")
    if summary.get("fell"):  # a window cut at a fall holds the fall itself: no gait to measure
        window = None
    model = run_args.parse_run_argv(list(task["argv"])).model
    values = metrics.log_metrics(log, tuple(window) if window else None, task.get("event_s"),
                                 metrics.model_mass_kg(model))
    return values, time.monotonic() - start


def _read_summary(out: Path) -> dict | None:
    try:
        return json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def _tail(path: Path) -> str:
    try:
        return path.read_text(errors="replace")[-TAIL_CHARS:].strip()
    except OSError:
        return ""


def _node_id() -> str | None:
    try:
        import ray

        return ray.get_runtime_context().get_node_id() if ray.is_initialized() else None
    except ImportError:
        return None


def _scratch(point_dir: str) -> Path:
    """A folder on this node for a point whose sweep folder is on another node."""
    return Path(tempfile.gettempdir()) / "quickster-hil-sweep-points" / Path(point_dir).name


def _small_files(out: Path) -> dict[str, str]:
    """Text of the point's small files (summary, configs, logs), relative path -> text."""
    files = {}
    for path in sorted(out.rglob("*")):
        if path.is_file() and path.stat().st_size <= SMALL_FILE_BYTES and path.suffix in (".json", ".toml", ".log"):
            files[str(path.relative_to(out))] = path.read_text(errors="replace")
    return files
