"""The sweep's jobs: a grid point (one point), or a bisection group (its grid values, then one
probe after another). A job hands out its next point only once the previous one is over."""

from __future__ import annotations

from typing import Any

from quickster_hil.sweep.points import Bisection, Point, make_point
from quickster_hil.sweep.spec import SweepSpec


class GridJob:
    def __init__(self, spec: SweepSpec, values: dict[str, Any]):
        self.values = values
        self.point = make_point(spec, values)
        self.records: list[dict] = []
        self.waiting = False  # a point of this job is out

    @property
    def over(self) -> bool:
        return bool(self.records)

    def next_point(self) -> Point | None:
        return None if self.over or self.waiting else self.point

    def record(self, point: Point, record: dict) -> None:
        self.records.append(record)

    def remaining_estimate(self) -> int:
        return 0 if self.over else 1


class BisectJob:
    """One bisection group: the grid's values, searched along the spec's bisection axis. A probe
    that fails to run (status "failed", not a fall) ends the search with status "error"."""

    def __init__(self, spec: SweepSpec, values: dict[str, Any]):
        self.spec, self.values = spec, values
        self.search = Bisection(spec.bisect)
        self.records: list[dict] = []
        self.waiting = False
        self.error: str | None = None

    @property
    def over(self) -> bool:
        return self.error is not None or (not self.waiting and self.search.next_value() is None)

    def next_point(self) -> Point | None:
        if self.waiting or self.error is not None:
            return None
        value = self.search.next_value()
        return None if value is None else make_point(self.spec, {**self.values, self.spec.bisect.name: value})

    def record(self, point: Point, record: dict) -> None:
        self.records.append(record)
        if record["status"] != "ok":
            self.error = record.get("error") or "the point failed"
            return
        self.search.record(dict(point.values)[self.spec.bisect.name], bool(record["survived"]))

    def remaining_estimate(self) -> int:
        if self.over:
            return 0
        return max(1, self.search.expected_probes() - len(self.records))

    def result(self) -> dict:
        """The group's row of bisect.csv."""
        return {**self.values, "largest_survived": self.search.survived, "smallest_failed": self.search.failed,
                "probes": len(self.records), "status": "error" if self.error else ("done" if self.over else "stopped"),
                "error": self.error}
