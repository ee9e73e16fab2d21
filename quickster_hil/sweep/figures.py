"""PNG figures of a sweep, chosen by its axes (report.py embeds them):

- push map (polar): a bisection on push_impulse_ns / push_force_n over a push_direction_deg grid;
  the largest survived push per direction, one ring per combination of the other axes (phases);
- phase map: a grid over push_time_s or terrain_time_s without a bisection; survived / fell per
  time (columns) and combination of the other axes (rows);
- bisection bars (terrain chart): any other bisection, e.g. terrain_drop_m over terrain_time_s;
  the largest survived value per group, with the gait phase at the event;
- speed ladder: a vx grid; achieved against commanded forward speed, falls marked;
- power by speed: a vx grid; RMS joint mechanical power against commanded speed.
Each returns the written path, or None when the sweep's axes do not call for it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quickster_hil.sweep.spec import SweepSpec  # noqa: E402

PUSH_MAGNITUDES = ("push_impulse_ns", "push_force_n")
TIME_AXES = ("push_time_s", "terrain_time_s")


def label(values: dict) -> str:
    return ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in values.items()) or "all"


def _others(values: dict, axis: str) -> dict:
    return {k: v for k, v in values.items() if k != axis}


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def push_map(spec: SweepSpec, bisections: list[dict], out: Path) -> Path | None:
    grid = dict(spec.grid)
    if not spec.bisect or spec.bisect.name not in PUSH_MAGNITUDES or "push_direction_deg" not in grid:
        return None
    rings: dict[str, dict[float, float]] = {}
    for b in bisections:
        key = label(_others({k: b[k] for k in grid}, "push_direction_deg"))
        survived = b["largest_survived"]
        rings.setdefault(key, {})[float(b["push_direction_deg"])] = 0.0 if survived is None else survived
    fig = plt.figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(projection="polar")
    for key, ring in rings.items():
        directions = sorted(ring)
        theta = np.radians(directions + directions[:1])
        r = [ring[d] for d in directions + directions[:1]]
        ax.plot(theta, r, marker="o", label=key)
    ax.set_theta_zero_location("N")  # 0° = forward, up; 90° = left, counter-clockwise
    ax.set_rlim(0, spec.bisect.high)
    unit = "N s" if spec.bisect.name == "push_impulse_ns" else "N"
    ax.set_title(f"largest survived push [{unit}] by direction (0° forward, 90° left)\n"
                 f"search {spec.bisect.low:g}–{spec.bisect.high:g}, resolution {spec.bisect.resolution:g}")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.15), fontsize="small")
    return _save(fig, out / "push_map.png")


def phase_map(spec: SweepSpec, records: list[dict], out: Path) -> Path | None:
    grid = dict(spec.grid)
    axis = next((a for a in TIME_AXES if a in grid), None)
    if spec.bisect or axis is None:
        return None
    times = sorted(float(t) for t in grid[axis])
    rows = sorted({label(_others(r["values"], axis)) for r in records})
    cells = np.full((len(rows), len(times)), np.nan)
    for r in records:
        i, j = rows.index(label(_others(r["values"], axis))), times.index(float(r["values"][axis]))
        cells[i, j] = np.nan if r["status"] != "ok" else float(bool(r["survived"]))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.5 * len(times) + 2), 1.0 + 0.5 * len(rows)))
    ax.imshow(cells, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(times)), [f"{t:g}" for t in times], rotation=90)
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlabel(f"{axis} (green: survived, red: fell, blank: failed to run)")
    ax.set_title("survival by event time")
    return _save(fig, out / "phase_map.png")


def bisection_bars(spec: SweepSpec, bisections: list[dict], out: Path) -> Path | None:
    if not spec.bisect or push_map_applies(spec) or not bisections:
        return None
    names = [a for a, _ in spec.grid]
    labels = [label({k: b[k] for k in names}) for b in bisections]
    survived = [b["largest_survived"] or 0.0 for b in bisections]
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(labels) + 2), 4.0))
    bars = ax.bar(range(len(labels)), survived, color="tab:green")
    for bar, b in zip(bars, bisections):
        text = "≥ cap" if b["smallest_failed"] is None else f"fails {b['smallest_failed']:g}"
        ax.annotate(text, (bar.get_x() + bar.get_width() / 2, bar.get_height()), ha="center", va="bottom",
                    fontsize="small")
    ax.set_xticks(range(len(labels)), [f"{t}\n{b.get('event_phase') or ''}" for t, b in zip(labels, bisections)],
                  fontsize="small")
    ax.set_ylim(0, spec.bisect.high * 1.1)
    ax.set_ylabel(f"largest survived {spec.bisect.name}")
    ax.set_title(f"bisection {spec.bisect.low:g}–{spec.bisect.high:g}, resolution {spec.bisect.resolution:g}")
    return _save(fig, out / "bisection.png")


def push_map_applies(spec: SweepSpec) -> bool:
    return bool(spec.bisect) and spec.bisect.name in PUSH_MAGNITUDES and "push_direction_deg" in dict(spec.grid)


def _by_speed(records: list[dict], column) -> dict[str, list[tuple[float, float, bool]]]:
    lines: dict[str, list[tuple[float, float, bool]]] = {}
    for r in records:
        value = column(r) if r["status"] == "ok" else None
        if value is not None:
            key = label(_others(r["values"], "vx"))
            lines.setdefault(key, []).append((float(r["values"]["vx"]), value, bool(r["survived"])))
    return {k: sorted(v) for k, v in lines.items()}


def speed_ladder(spec: SweepSpec, records: list[dict], out: Path) -> Path | None:
    if "vx" not in dict(spec.grid):
        return None
    lines = _by_speed(records, lambda r: (r["summary"].get("achieved") or {}).get("vx"))
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    speeds = [float(v) for v in dict(spec.grid)["vx"]]
    ax.plot(speeds, speeds, color="0.7", linestyle="--", label="achieved = commanded")
    for key, points in lines.items():
        ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", label=key)
        fell = [p for p in points if not p[2]]
        ax.scatter([p[0] for p in fell], [p[1] for p in fell], marker="x", s=90, color="red", zorder=3)
    ax.set_xlabel("commanded vx [m/s]")
    ax.set_ylabel("achieved vx over the steady window [m/s]")
    ax.set_title("speed ladder (x: fell)")
    ax.legend(fontsize="small")
    return _save(fig, out / "speed_ladder.png")


def power_by_speed(spec: SweepSpec, records: list[dict], out: Path) -> Path | None:
    if "vx" not in dict(spec.grid):
        return None
    lines = _by_speed(records, lambda r: (r.get("metrics") or {}).get("rms_power_w"))
    if not lines:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for key, points in lines.items():
        ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", label=key)
    ax.set_xlabel("commanded vx [m/s]")
    ax.set_ylabel("RMS of Σ τ q̇ over the steady window [W]")
    ax.set_title("RMS joint mechanical power")
    ax.legend(fontsize="small")
    return _save(fig, out / "power_by_speed.png")


def all_figures(spec: SweepSpec, records: list[dict], bisections: list[dict], out: Path) -> list[Path]:
    made = [push_map(spec, bisections, out), phase_map(spec, records, out), bisection_bars(spec, bisections, out),
            speed_ladder(spec, records, out), power_by_speed(spec, records, out)]
    return [p for p in made if p is not None]
