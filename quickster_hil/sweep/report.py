"""DIR/bisect.csv and DIR/report.md (with figures.py's PNGs) from a sweep's records.

Tables put the first grid axis in columns and the combinations of the others in rows: for a
bisection each cell is "largest survived / smallest failed" ("≥ high": high survived; "< low":
low fell), as the README's push and terrain tables; for a grid each cell is the point's verdict
(survived, fell at T s, failed), with a survived count per column.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from quickster_hil.sweep import figures, store
from quickster_hil.sweep.progress import describe
from quickster_hil.sweep.spec import SweepSpec

ROW_LIMIT = 400  # points listed in report.md (results.csv has them all)
POINT_COLUMNS = ("outcome", "fall_time_s", "achieved_vx", "steps", "max_com_height_accel_g", "rms_power_w",
                 "event_phase", "point_wall_s")


def with_phases(bisections: list[dict], records: list[dict], spec: SweepSpec) -> list[dict]:
    """Each bisection group with the gait phase at its event (from its first probe)."""
    names = [a for a, _ in spec.grid]
    out = []
    for b in bisections:
        phase = next((r["metrics"].get("event_phase") for r in records if r.get("metrics")
                      and all(r["values"].get(n) == b[n] for n in names)), None)
        out.append({**b, "event_phase": phase})
    return out


def bisect_cell(b: dict, spec: SweepSpec) -> str:
    if b["status"] == "error":
        return "error"
    if b["smallest_failed"] is None:
        return f"≥ {spec.bisect.high:g}"
    if b["largest_survived"] is None:
        return f"< {spec.bisect.low:g}"
    return f"{b['largest_survived']:g} / {b['smallest_failed']:g}"


def verdict(record: dict) -> str:
    if record["status"] != "ok":
        return "failed"
    return "survived" if record["survived"] else f"fell {record['summary'].get('fall_time_s') or 0:.2f} s"


def pivot(rows: list[tuple[dict, str]], names: list[str]) -> list[str]:
    """A markdown table of (values, cell) with names[0] in columns, the other names in rows."""
    if not names:
        return ["| all |", "|---|", f"| {rows[0][1]} |"] if rows else []
    first, rest = names[0], names[1:]
    columns = list(dict.fromkeys(v[first] for v, _ in rows))
    keys = list(dict.fromkeys(tuple(v[n] for n in rest) for v, _ in rows))
    cells = {(tuple(v[n] for n in rest), v[first]): c for v, c in rows}
    head = ", ".join(rest) or ""
    lines = [f"| {head} | " + " | ".join(f"{first} = {c}" for c in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for key in keys:
        name = ", ".join(f"{n} = {k}" for n, k in zip(rest, key)) or "—"
        lines.append(f"| {name} | " + " | ".join(cells.get((key, c), "") for c in columns) + " |")
    return lines


def bisect_csv(spec: SweepSpec, bisections: list[dict]) -> str:
    names = [a for a, _ in spec.grid]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    columns = ["largest_survived", "smallest_failed", "probes", "status", "event_phase", "error"]
    writer.writerow(names + [f"{spec.bisect.name}_{c}" if c in columns[:2] else c for c in columns])
    for b in bisections:
        writer.writerow(["" if b.get(c) is None else b[c] for c in names + columns])
    return buffer.getvalue()


def _header(spec: SweepSpec, result) -> list[str]:
    lines = [f"# Sweep `{spec.name}`", ""]
    if spec.description:
        lines += [spec.description, ""]
    fixed = ", ".join(f"{k} = {v!r}" for k, v in spec.args) or "none"
    axes = "; ".join(f"{a} ∈ {list(v)}" for a, v in spec.grid) or "none"
    lines += [f"- scenario `{spec.scenario}`; fixed arguments: {fixed}", f"- grid: {axes}"]
    if spec.bisect:
        b = spec.bisect
        lines.append(f"- bisection: largest surviving `{b.name}` in [{b.low:g}, {b.high:g}], "
                     f"resolution {b.resolution:g}")
    lines += [f"- points: {len(result.records)} ({result.ran} run now, {result.skipped} finished before, "
              f"{result.failed} failed)" + (" — **interrupted**" if result.interrupted else ""), ""]
    return lines


def _points_table(records: list[dict], axes: list[str]) -> list[str]:
    header = axes + list(POINT_COLUMNS)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    paths = dict(store.COLUMNS)
    for r in records[:ROW_LIMIT]:
        cells = [r["values"].get(a) for a in axes] + [store.field(r, paths[c]) for c in POINT_COLUMNS]
        lines.append("| " + " | ".join("" if c is None else (f"{c:.3f}" if isinstance(c, float) else str(c))
                                       for c in cells) + " |")
    if len(records) > ROW_LIMIT:
        lines.append(f"\n({len(records) - ROW_LIMIT} more in results.csv)")
    return lines


def write_report(spec: SweepSpec, out_dir: Path, result) -> Path:
    """bisect.csv (with a bisection), the figures and report.md; returns report.md's path."""
    names = [a for a, _ in spec.grid]
    lines = _header(spec, result)
    bisections = with_phases(result.bisections, result.records, spec)
    if spec.bisect:
        store.write_atomic(out_dir / "bisect.csv", bisect_csv(spec, bisections))
        lines += [f"## Largest surviving {spec.bisect.name} (survived / failed)", ""]
        lines += pivot([({n: b[n] for n in names}, bisect_cell(b, spec)) for b in bisections], names) + [""]
    elif names and result.records:
        lines += ["## Verdicts", ""]
        lines += pivot([(r["values"], verdict(r)) for r in result.records], names) + [""]
        first = names[0]
        for value in dict.fromkeys(r["values"][first] for r in result.records):
            group = [r for r in result.records if r["values"][first] == value]
            lines.append(f"- {first} = {value}: survived {sum(bool(r['survived']) for r in group)} of {len(group)}")
        lines.append("")
    for path in figures.all_figures(spec, result.records, bisections, out_dir):
        lines += [f"![{path.stem}]({path.name})", ""]
    failed = [r for r in result.records if r["status"] != "ok"]
    if failed:
        lines += ["## Failed points", ""] + [f"- `{r['folder']}`: {describe(r)}" for r in failed] + [""]
    lines += ["## Points", ""] + _points_table(result.records, spec.axes) + [""]
    path = out_dir / "report.md"
    store.write_atomic(path, "\n".join(lines))
    return path
