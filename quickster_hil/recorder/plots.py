"""PNG plots of a run from its LogSummary (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from quickster_hil.recorder.log_analysis import LogSummary  # noqa: E402

AXES = (("vx", "m/s"), ("vy", "m/s"), ("yaw_rate", "rad/s"))


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def velocity_tracking(summary: LogSummary, path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    status, truth, estimate = (summary.series[k] for k in ("status", "truth", "estimate"))
    for ax, (axis, unit) in zip(axes, AXES):
        if len(status):
            ax.plot(status.array("t"), status.array(f"cmd_{axis}"), "k--", label="commanded")
        if len(estimate):
            ax.plot(estimate.array("t"), estimate.array(axis), color="tab:orange", label="estimated")
        if len(truth):
            ax.plot(truth.array("t"), truth.array(axis), color="tab:green", label="true")
        ax.set_ylabel(f"{axis} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right")
    axes[0].set_title("Velocity tracking (heading frame)")
    axes[-1].set_xlabel("sim time [s]")
    return _save(fig, path)


def com_cop(summary: LogSummary, path: Path) -> Path:
    fig, (ax_xy, ax_t) = plt.subplots(1, 2, figsize=(12, 5))
    status, truth = summary.series["status"], summary.series["truth"]
    if len(truth):
        ax_xy.plot(truth.array("com_x"), truth.array("com_y"), color="tab:green", label="CoM (true)")
    if len(status):
        ax_xy.plot(status.array("com_x"), status.array("com_y"), color="tab:orange", label="CoM (controller)")
        ax_xy.plot(status.array("cop_des_x"), status.array("cop_des_y"), "k.", ms=1, label="CoP desired")
        ax_xy.plot(status.array("cop_meas_x"), status.array("cop_meas_y"), "m.", ms=1, label="CoP measured")
        t = status.array("t")
        ax_t.plot(t, status.array("cop_des_y") - status.array("com_y"), "k", label="CoP desired − CoM, y")
        ax_t.plot(t, status.array("cop_meas_y") - status.array("com_y"), "m", label="CoP measured − CoM, y")
    ax_xy.set(xlabel="x [m]", ylabel="y [m]", title="CoM and CoP, top view")
    ax_xy.axis("equal")
    ax_t.set(xlabel="sim time [s]", ylabel="[m]", title="Lateral CoP relative to CoM")
    for ax in (ax_xy, ax_t):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def leg_length(summary: LogSummary, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(10, 4))
    status = summary.series["status"]
    if len(status):
        ax.plot(status.array("t"), status.array("leg_length"))
    ax.set(xlabel="sim time [s]", ylabel="stance leg length [m]", title="Leg length (hip pitch to ankle pitch)")
    ax.grid(True, alpha=0.3)
    return _save(fig, path)


def joint_torques(summary: LogSummary, path: Path) -> Path:
    torque, names = summary.series["torque"], summary.torque_joint_names
    legs = [i for i, n in enumerate(names) if n.startswith(("left_", "right_")) and
            any(j in n for j in ("hip", "knee", "ankle"))] or list(range(len(names)))
    fig, axes = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    if len(torque):
        tau = np.asarray(torque.columns["tau"], dtype=float)
        for i in legs:
            ax = axes[0] if names[i].startswith("left_") else axes[1]
            ax.plot(torque.array("t"), tau[:, i], label=names[i], lw=0.8)
    for ax, side in zip(axes, ("left", "right")):
        ax.set(ylabel="measured torque [N m]", title=f"{side} leg joints")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1].set_xlabel("sim time [s]")
    return _save(fig, path)


def write_plots(summary: LogSummary, out_dir: str | Path) -> list[Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [velocity_tracking(summary, out_dir / "velocity_tracking.png"),
            com_cop(summary, out_dir / "com_cop.png"),
            leg_length(summary, out_dir / "leg_length.png"),
            joint_torques(summary, out_dir / "joint_torques.png")]
