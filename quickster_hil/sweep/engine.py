"""The sweep loop: hand each job's next point to the backend (at most one per worker at a time),
skip points an earlier sweep into the same folder finished, retry failed attempts, record each
point as it ends (point.json, results.csv), and stop cleanly on Ctrl-C.

An attempt fails when the run errors (exit code 1), times out, or its worker dies (Ray raises);
it is retried up to `retries` times, except for bad arguments (exit code 2: the same again).
"""

from __future__ import annotations

import shutil
import signal
from dataclasses import dataclass, field
from pathlib import Path

from quickster_hil.sweep import store
from quickster_hil.sweep.worker import BAD_ARGUMENTS
from quickster_hil.sweep.jobs import BisectJob, GridJob
from quickster_hil.sweep.points import Point, expand
from quickster_hil.sweep.progress import Progress
from quickster_hil.sweep.spec import SweepSpec

POLL_S = 0.5  # s between looks at the running points (the progress bar's refresh)


class SweepInterrupted(Exception):
    """SIGINT or SIGTERM stopped the sweep; every finished point is on disk."""


@dataclass
class SweepResult:
    records: list[dict] = field(default_factory=list)  # every point of the sweep, in order
    bisections: list[dict] = field(default_factory=list)  # BisectJob.result() per group
    ran: int = 0  # points run now
    skipped: int = 0  # points finished by an earlier sweep
    interrupted: bool = False

    @property
    def failed(self) -> int:
        return sum(r["status"] != "ok" for r in self.records)


def default_timeout_s(duration_s: float) -> float:
    """Wall s for one point: a safety net for a hung run (the run itself gives up after 20 s
    without progress). A lockstep stack runs at 0.3-0.4x real time here on a quiet machine, at
    0.06x when the 2 cores are shared with 3 other stacks: 16 wall s per simulated second."""
    return 300.0 + 30.0 * duration_s


class Sweep:
    def __init__(self, spec: SweepSpec, out_dir: Path, backend, record: str, retries: int = 1,
                 progress: Progress | None = None):
        self.spec, self.out_dir, self.backend = spec, out_dir.resolve(), backend
        self.record, self.retries = record, retries
        groups = expand(spec)  # SpecError here, before anything runs
        job = BisectJob if spec.bisect else GridJob
        self.jobs = [job(spec, values) for values in groups]
        self.progress = progress or Progress(quiet=True)
        self.result = SweepResult()
        self.in_flight: dict = {}  # ticket -> (job, point, attempt)
        self.stop_signal: int | None = None  # SIGINT / SIGTERM received

    def run(self) -> SweepResult:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        copy = self.out_dir / "spec.toml"
        if not (copy.exists() and copy.samefile(self.spec.path)):  # resuming from DIR/spec.toml itself
            shutil.copyfile(self.spec.path, copy)
        previous = {sig: signal.signal(sig, self._on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            self._loop()
        except (KeyboardInterrupt, SweepInterrupted):
            self.result.interrupted = True
            self.progress.note("interrupted: stopping the running points (finished points are kept)")
            self.backend.cancel_all()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
            self.backend.close()
            self._write_results()
            self.progress.close()
        self.result.bisections = [j.result() for j in self.jobs if isinstance(j, BisectJob)]
        return self.result

    def _on_signal(self, signum, frame) -> None:
        """Only note it: raised inside a Ray call, an exception would come out as Ray's error."""
        self.stop_signal = signum

    def _loop(self) -> None:
        while self.stop_signal is None:
            self._submit_ready()
            if not self.in_flight:
                return
            over = self.backend.wait(POLL_S)
            if self.stop_signal is not None:
                break  # what ended with the signal was cut short by it: not a result
            for ticket, outcome in over:
                self._finish(ticket, outcome)
            self._show()
        raise SweepInterrupted(f"signal {self.stop_signal}")

    def _submit_ready(self) -> None:
        for job in self.jobs:
            while len(self.in_flight) < self.backend.workers:
                point = job.next_point()
                if point is None:
                    break
                previous = store.load_record(self.out_dir, point)
                if store.finished(previous):
                    self.result.skipped += 1
                    self._done(job, point, previous, skipped=True)
                    continue
                self._submit(job, point, attempt=1)
                break
        self._show()

    def _submit(self, job, point: Point, attempt: int) -> None:
        timeout = self.spec.timeout_s or default_timeout_s(point.duration_s)
        task = {"argv": list(point.argv), "point_dir": str(store.point_dir(self.out_dir, point)),
                "record": self.record, "timeout_s": timeout, "event_s": point.event_s}
        ticket = self.backend.submit(task)
        self.in_flight[ticket] = (job, point, attempt)
        job.waiting = True

    def _finish(self, ticket, outcome) -> None:
        job, point, attempt = self.in_flight.pop(ticket)
        result = outcome if isinstance(outcome, dict) else {
            "exit_code": None, "error": f"{type(outcome).__name__}: {outcome}", "summary": None, "metrics": {}}
        record = store.make_record(point, result, attempt)
        if record["status"] != "ok" and attempt <= self.retries and result.get("exit_code") != BAD_ARGUMENTS:
            self.progress.note(f"retrying {point.folder} (attempt {attempt} failed: {record['error']})")
            self._submit(job, point, attempt + 1)
            return
        store.write_record(self.out_dir, point, record, result.get("files"))
        self.result.ran += 1
        self._done(job, point, record)

    def _done(self, job, point: Point, record: dict, skipped: bool = False) -> None:
        job.waiting = False
        job.record(point, record)
        self.result.records = [r for j in self.jobs for r in j.records]  # sweep order, not finishing order
        self.progress.point_done(record, skipped)
        self._write_results()

    def _show(self) -> None:
        done = len(self.result.records)
        remaining = sum(j.remaining_estimate() for j in self.jobs)
        self.progress.update(done=done, failed=self.result.failed, running=len(self.in_flight),
                             skipped=self.result.skipped, total=done + remaining)

    def _write_results(self) -> None:
        store.write_atomic(self.out_dir / "results.csv", store.results_csv(self.spec.axes, self.result.records))
