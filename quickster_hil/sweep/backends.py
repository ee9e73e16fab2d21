"""Where points run: Ray (the engine), or a point function called in this process (tests).

RayBackend, local (no address): `ray.init(num_cpus=N)` starts a private one-node Ray on this
machine on the loopback address, without dashboard or usage stats, and stops it at the end;
each point takes one CPU, so N points run at once. With an address (`auto`, `HOST:PORT`) it joins
that cluster, whose nodes either have quickster-hil installed (the same version) or get it
shipped: `ship` sends this source tree as Ray's `runtime_env` working_dir (and `ship_pip` adds
the pinned dependencies of its pyproject.toml as the runtime_env's pip list). Ray is started
only when the first point is submitted: a sweep whose points are all finished never starts it.
"""

from __future__ import annotations

import os
import signal
import sys
import time
import tomllib
from typing import Any, Callable

from quickster_hil.sweep import worker

OBJECT_STORE_BYTES = 200 * 1024 * 1024  # points return small dicts; Ray's default is 30 % of RAM
SHIP_EXCLUDES = [".git", ".venv", "runs", "out", "build", "**/__pycache__", "*.rrd", "*.lcm", "*.egg-info"]
# Ray resolves a loopback --node-ip-address to the machine's routable address unless this is 0
# (its own switch for single-machine clusters); a local sweep keeps all its traffic on 127.0.0.1.
RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def runtime_env(ship: bool, ship_pip: bool) -> dict | None:
    """Ray runtime_env shipping this source tree (and its pinned dependencies), or None."""
    if not (ship or ship_pip):
        return None
    root = worker.package_root()
    pyproject = root / "pyproject.toml"
    if not pyproject.is_file():
        raise ValueError(f"--ship needs a source checkout; {root} has no pyproject.toml")
    env: dict[str, Any] = {"working_dir": str(root), "excludes": SHIP_EXCLUDES}
    if ship_pip:
        env["pip"] = list(tomllib.loads(pyproject.read_text())["project"]["dependencies"])
    return env


class RayBackend:
    def __init__(self, workers: int, address: str | None = None, ship: bool = False, ship_pip: bool = False):
        self.workers, self.address = workers, address
        self.env = runtime_env(ship, ship_pip)
        self.refs: dict[Any, dict] = {}  # ObjectRef -> task
        self.driver_node: str | None = None
        self._remote = None

    def _start(self) -> None:
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
        if self.address is None:
            os.environ.setdefault(RAY_LOOPBACK_ENV, "0")
        import ray

        handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
        if self.address is None:
            ray.init(num_cpus=self.workers, include_dashboard=False, object_store_memory=OBJECT_STORE_BYTES,
                     runtime_env=self.env, log_to_driver=False)
        else:
            ray.init(address=self.address, runtime_env=self.env, log_to_driver=False)
        for sig, handler in handlers.items():  # Ray's own SIGTERM handler would end the driver at once
            signal.signal(sig, handler)
        self.driver_node = ray.get_runtime_context().get_node_id()
        if self.address is not None:  # a point per CPU of the cluster
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote = ray.remote(num_cpus=1, max_retries=0)(worker.run_point)

    def submit(self, task: dict) -> Any:
        if self._remote is None:
            self._start()
        ref = self._remote.remote({**task, "driver_node": self.driver_node})
        self.refs[ref] = task
        return ref

    def wait(self, timeout_s: float) -> list[tuple[Any, dict | BaseException]]:
        """(ticket, result or the exception Ray raised for it) of every point over within timeout_s."""
        import ray

        if not self.refs:
            return []
        ready, _ = ray.wait(list(self.refs), num_returns=1, timeout=timeout_s)
        if ready:
            ready, _ = ray.wait(list(self.refs), num_returns=len(self.refs), timeout=0)
        out = []
        for ref in ready:
            del self.refs[ref]
            try:
                out.append((ref, ray.get(ref)))
            except Exception as exc:  # noqa: BLE001 - a worker that died, a cancelled task: a failed attempt
                out.append((ref, exc))
        return out

    def cancel_all(self, grace_s: float = worker.STOP_GRACE_S + 5.0) -> None:
        """Interrupt every running point (its run stops and writes its summary), then kill what is left."""
        import ray

        try:
            for ref in self.refs:
                ray.cancel(ref)
            deadline = time.monotonic() + grace_s
            while self.refs and time.monotonic() < deadline:
                self.wait(0.5)
            for ref in self.refs:
                ray.cancel(ref, force=True)
        except Exception as exc:  # noqa: BLE001 - a Ctrl-C on the terminal may have stopped Ray itself
            print(f"[sweep] note: cancelling the running points: {type(exc).__name__}: {exc}", file=sys.stderr)
        self.refs.clear()

    def close(self) -> None:
        if self._remote is not None:
            import ray

            ray.shutdown()
            self._remote = None


class InProcessBackend:
    """Runs `point_fn(task) -> result` in this process, one point at a time (a synthetic point
    function for tests of the sweep logic; no processes, no Ray)."""

    def __init__(self, point_fn: Callable[[dict], dict]):
        self.point_fn = point_fn
        self.queue: list[tuple[int, dict]] = []
        self.workers = 1
        self.submitted = 0

    def submit(self, task: dict) -> int:
        self.submitted += 1
        self.queue.append((self.submitted, task))
        return self.submitted

    def wait(self, timeout_s: float) -> list[tuple[int, dict | BaseException]]:
        if not self.queue:
            return []
        ticket, task = self.queue.pop(0)
        try:
            return [(ticket, self.point_fn(task))]
        except Exception as exc:  # noqa: BLE001 - as a worker's exception
            return [(ticket, exc)]

    def cancel_all(self) -> None:
        self.queue.clear()

    def close(self) -> None:
        pass

    @property
    def refs(self) -> list:
        return self.queue
