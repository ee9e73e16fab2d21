"""The sweep's progress: a tqdm bar on a terminal (points run of those to run, with failed /
running / skipped and tqdm's ETA), one line per finished point otherwise (logs).
A bisection's total is an estimate (its expected probes) and is corrected as searches end."""

from __future__ import annotations

import sys

from tqdm import tqdm


def describe(record: dict) -> str:
    """'axis=value ...: survived | fell at T s | FAILED: error' for one point."""
    values = " ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in record["values"].items())
    if record["status"] != "ok":
        verdict = f"FAILED: {str(record.get('error'))[:300]}"
    elif record["survived"]:
        verdict = "survived"
    else:
        verdict = f"fell at {record['summary'].get('fall_time_s') or 0:.2f} s"
    return f"{values or 'point'}: {verdict}"


class Progress:
    def __init__(self, quiet: bool = False, stream=None):
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.tty = not quiet and self.stream.isatty()
        self.bar = tqdm(total=0, unit="point", file=self.stream, dynamic_ncols=True) if self.tty else None
        self.counts = {"done": 0, "failed": 0, "running": 0, "skipped": 0}

    def update(self, done: int, failed: int, running: int, skipped: int, total: int) -> None:
        self.counts = {"done": done, "failed": failed, "running": running, "skipped": skipped}
        if self.bar is None:
            return
        self.bar.total = max(total, done) - skipped  # ETA from the points run now, not those skipped
        self.bar.n = done - skipped
        self.bar.set_postfix(failed=failed, running=running, skipped=skipped, refresh=False)
        self.bar.refresh()

    def point_done(self, record: dict, skipped: bool) -> None:
        if self.quiet or (skipped and self.bar is not None):
            return
        line = f"[sweep] {'skipped (finished before)' if skipped else 'done'} {describe(record)}"
        if record["status"] == "ok" and not skipped:
            line += f" ({record.get('wall_s', 0):.0f} s)"
        self.note(line)

    def note(self, text: str) -> None:
        if self.quiet:
            return
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
