"""Markdown report with figures for :mod:`handik.evaluate.experiments` runs."""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np

from handik.evaluate.experiments import MethodRun, PreparedFrames
from handik.files import dumps_json
from handik.hand.kinematics import capsules
from handik.hand.model import HandModel

COLOURS = {"full": "#d62728", "pca-6": "#1f77b4", "pca-refine": "#9467bd", "adaptive-3+3": "#2ca02c",
           "adaptive-3+6": "#ff7f0e", "adaptive-soft-3+3": "#17becf"}  # fmt: skip


def summary_table(runs: dict[str, MethodRun]) -> str:
    """A Markdown table of the runs' errors and speed."""
    lines = [
        "| method | joint-angle error (deg) | constraint error (mm) | joint-position error (mm) "
        "| frames within 20 / 30 / 40 mm | fps |",
        "|---|---|---|---|---|---|",
    ]
    for label, run in runs.items():
        s = run.summary
        lines.append(
            f"| {label} | {s.joint_error_deg:.2f} | {s.constraint_error_mm:.2f} | {s.joint_position_error_mm:.1f} "
            f"| {s.within_20mm:.0%} / {s.within_30mm:.0%} / {s.within_40mm:.0%} | {run.fps:.0f} |"
        )
    return "\n".join(lines)


def results_json(runs: dict[str, MethodRun]) -> dict:
    """``{label: {joint_error_deg, constraint_error_mm, joint_position_error_mm, fps, ...}}``."""
    return {
        label: {
            "joint_error_deg": run.summary.joint_error_deg,
            "constraint_error_mm": run.summary.constraint_error_mm,
            "joint_position_error_mm": run.summary.joint_position_error_mm,
            "fps": run.fps,
            "within_20mm": run.summary.within_20mm,
            "within_30mm": run.summary.within_30mm,
            "within_40mm": run.summary.within_40mm,
            "frames": run.summary.frames,
        }
        for label, run in runs.items()
    }


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_error_curves(runs: dict[str, MethodRun], path: Path, fps: float = 30.0) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(11, 3.6))
    for label, run in runs.items():
        e = run.joint_error_deg
        width = min(9, len(e))  # (mode "same" returns the longer input's length: never the kernel's)
        smooth = np.convolve(e, np.ones(width) / width, mode="same")
        ax.plot(np.arange(len(e)) / fps, smooth, label=label, color=COLOURS.get(label), lw=1.3)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint-angle error (deg)")
    ax.set_title("Per-frame posture error (9-frame running mean)")
    ax.legend(ncol=5, fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_bars(runs: dict[str, MethodRun], path: Path) -> None:
    plt = _plt()
    labels = list(runs)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    values = [
        ("joint-angle error (deg)", [runs[k].summary.joint_error_deg for k in labels]),
        ("constraint error (mm)", [runs[k].summary.constraint_error_mm for k in labels]),
        ("joint-position error (mm)", [runs[k].summary.joint_position_error_mm for k in labels]),
    ]
    for ax, (title, v) in zip(axes, values, strict=True):
        ax.bar(range(len(labels)), v, color=[COLOURS.get(k, "grey") for k in labels])
        ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _draw_hand(ax, model: HandModel, theta: np.ndarray, camera, colour: str) -> None:
    starts, ends, radii = capsules(model, theta)
    a, b = camera.project(starts), camera.project(ends)
    depth = 0.5 * (starts[:, 2] + ends[:, 2])
    for i in np.argsort(-depth):  # far capsules first
        width = 2 * radii[i] * camera.fx / depth[i]
        ax.plot(
            [a[i, 0], b[i, 0]], [a[i, 1], b[i, 1]], color=colour, lw=width * 0.75, solid_capstyle="round", alpha=0.55
        )


def plot_hard_frame(runs: dict[str, MethodRun], frames: PreparedFrames, model: HandModel, path: Path) -> int:
    """The paper's figure 4: the point cloud of the frame hardest for the methods on average,
    against the ground truth and each method's fitted hand. Returns the frame index."""
    plt = _plt()
    errors = np.mean([run.joint_error_deg for run in runs.values()], axis=0)
    frame = int(np.argmax(errors))
    points = frames.segmentations[frame].points
    uv = frames.camera.project(points)
    panels = [("ground truth", frames.truth[frame], "black")] + [
        (f"{label}\n{run.joint_error_deg[frame]:.1f} deg", run.results[frame].theta, COLOURS.get(label, "grey"))
        for label, run in runs.items()
    ]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.6 * len(panels), 3.4))
    centre = uv.mean(axis=0)
    half = max(np.ptp(uv, axis=0).max() * 0.75, 40)
    for ax, (title, theta, colour) in zip(axes, panels, strict=True):
        _draw_hand(ax, model, theta, frames.camera, colour)
        ax.scatter(uv[:, 0], uv[:, 1], s=2, color="#1f3fbf")
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] + half, centre[1] - half)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=9)
    fig.suptitle(f"Frame {frame}: input points (blue) and fitted hands", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return frame


# what write_report writes into its folder
REPORT_FILES = ("report.md", "results.json", "error_curves.png", "error_bars.png", "hard_frame.png")


def write_report(
    out: str | Path,
    runs: dict[str, MethodRun],
    frames: PreparedFrames,
    model: HandModel,
    title: str,
    setup: dict,
) -> Path:
    """Write ``report.md``, ``results.json`` and the figures into ``out``; returns the report path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plot_error_curves(runs, out / "error_curves.png")
    plot_bars(runs, out / "error_bars.png")
    frame = plot_hard_frame(runs, frames, model, out / "hard_frame.png")
    (out / "results.json").write_text(dumps_json({"setup": setup, "methods": results_json(runs)}, indent=2) + "\n")
    stage_rows = "\n".join(
        f"| {label} | " + " | ".join(f"{run.stage_ms().get(k, 0.0):.2f}" for k in ("track", "refine", "adapt")) + " |"
        for label, run in runs.items()
    )
    setup_lines = "\n".join(f"- {k}: {v}" for k, v in setup.items())
    text = f"""# {title}

{setup_lines}
- machine: {platform.machine()}, Python {platform.python_version()}

## Errors per method

{summary_table(runs)}

Joint-angle error: mean absolute error over the 20 posture angles. Constraint error: mean
distance from the sensor points to the fitted model surface. Joint-position error: mean over
the 21 keypoints. Speed is tracking only (segmentation excluded, it is shared).

![per-method bars](error_bars.png)

![per-frame errors](error_curves.png)

## The hardest frame (like the paper's figure 4)

Frame {frame}, the one with the highest joint-angle error averaged over the methods.

![hard frame](hard_frame.png)

## Median milliseconds per stage

| method | track | refine | adapt |
|---|---|---|---|
{stage_rows}
"""
    path = out / "report.md"
    path.write_text(text)
    return path
