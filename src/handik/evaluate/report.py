"""Markdown report with figures for :mod:`handik.evaluate.experiments` runs."""

from __future__ import annotations

import platform
from pathlib import Path

import numpy as np

from handik.evaluate.experiments import MethodRun, PreparedFrames
from handik.files import dumps_json
from handik.hand.model import HandModel

COLOURS = {"full": "#d62728", "pca-6": "#1f77b4", "pca-refine": "#9467bd", "adaptive-3+3": "#2ca02c",
           "adaptive-3+6": "#ff7f0e", "adaptive-soft-3+3": "#17becf"}  # fmt: skip


def summary_table(runs: dict[str, MethodRun]) -> str:
    """A Markdown table of the runs' errors and speed."""
    lines = [
        "| method | joint-angle error (deg) | constraint error (mm) | joint-position error (mm) "
        "| frames within 20 / 30 / 40 mm | fps (tracking, warm) |",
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


def hard_frame(runs: dict[str, MethodRun]) -> int:
    """The frame with the highest joint-angle error averaged over the methods (frames where a
    method has no estimate count by the others)."""
    errors = np.array([run.joint_error_deg for run in runs.values()], dtype=float)
    counted = np.isfinite(errors).sum(axis=0)
    mean = np.where(counted > 0, np.nansum(errors, axis=0) / np.maximum(counted, 1), -np.inf)
    return int(np.argmax(mean))


def _crop_box(uv: np.ndarray, shape: tuple[int, int], margin: float = 0.25) -> tuple[int, int, int, int]:
    """A square ``(u0, v0, u1, v1)`` around the pixels ``uv`` (n, 2), ``margin`` of its side
    around them, inside the image of ``shape`` (H, W) where it fits."""
    H, W = shape
    uv = uv[np.all(np.isfinite(uv), axis=1)]
    if not len(uv):
        return 0, 0, W, H
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    side = min(max(float((hi - lo).max()) * (1 + 2 * margin), 48.0), float(min(H, W)))
    centre = 0.5 * (lo + hi)
    u0 = int(np.clip(round(centre[0] - side / 2), 0, max(W - side, 0)))
    v0 = int(np.clip(round(centre[1] - side / 2), 0, max(H - side, 0)))
    return u0, v0, int(u0 + side), int(v0 + side)


def plot_hard_frame(runs: dict[str, MethodRun], frames: PreparedFrames, model: HandModel, path: Path) -> int:
    """The paper's figure 4, from the camera's view: the frame hardest for the methods on
    average (:func:`hard_frame`), one panel each for the input (the depth image in grey, near
    light, and the target points fitted), the ground truth and every method: the hand's
    silhouette (the capsule model ray-cast at that pose) tinted over the depth, its skeleton
    (the 21 keypoints) and fingertips, with the ground truth's skeleton in thin white beside
    each method's, so that a wrong finger shows as two skeletons apart. Titles give each method's
    joint-angle error and mean keypoint distance at that frame. Returns the frame index."""
    from handik.hand.keypoints import BONES, TIPS, keypoints
    from handik.preprocess.overlay import grey_depth, outline
    from handik.synthetic.render import render_hand

    plt = _plt()
    frame = hard_frame(runs)
    camera = frames.camera
    depth = np.asarray(frames.depth[frame], dtype=float)
    truth = frames.truth[frame]
    truth_uv = camera.project(keypoints(model, truth))
    points = frames.segmentations[frame].points
    points_uv = camera.project(points) if points is not None and len(points) else np.zeros((0, 2))
    u0, v0, u1, v1 = _crop_box(truth_uv, depth.shape, margin=0.3)  # the hand (the forearm's stub cut)
    grey = grey_depth(depth) / 255.0
    inside = (points_uv[:, 0] >= u0) & (points_uv[:, 0] < u1) & (points_uv[:, 1] >= v0) & (points_uv[:, 1] < v1)
    outside = f", {int((~inside).sum())} outside this view" if (~inside).any() else ""
    panels = [(f"input: the depth and the\n{len(points_uv)} points fitted{outside}", None, None),
              ("ground truth", truth, "#ffffff")]  # fmt: skip
    for label, run in runs.items():
        error_deg = run.joint_error_deg[frame]
        theta = run.results[frame].theta
        if run.results[frame].has_hand and np.all(np.isfinite(theta)):
            error_mm = 1e3 * float(np.mean(np.linalg.norm(keypoints(model, theta) - keypoints(model, truth), axis=-1)))
            title = f"{label}\n{error_deg:.1f} deg, keypoints {error_mm:.0f} mm"
        else:
            theta, title = None, f"{label}\nno estimate ({run.results[frame].status.value})"
        panels.append((title, theta, COLOURS.get(label, "#cccccc")))
    columns = 4
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(2.9 * columns, 3.3 * rows), squeeze=False, layout="constrained")
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    for ax, (title, theta, colour) in zip(axes.ravel(), panels, strict=False):
        picture = grey.copy()
        if theta is not None:
            mask = render_hand(model, theta, camera).depth_m > 0
            tint = np.array(plt.matplotlib.colors.to_rgb(colour))
            picture[mask] = 0.6 * picture[mask] + 0.4 * tint
            picture[outline(mask)] = tint
        ax.imshow(picture, extent=(-0.5, depth.shape[1] - 0.5, depth.shape[0] - 0.5, -0.5), interpolation="nearest")
        if theta is None and colour is None:
            ax.scatter(points_uv[:, 0], points_uv[:, 1], s=3, color="#ffd700", linewidths=0)
        if theta is not None:
            uv = camera.project(keypoints(model, theta))
            if colour != "#ffffff":  # a method: the truth's skeleton beside its own
                for a, b in BONES:
                    ax.plot(*zip(truth_uv[a], truth_uv[b], strict=True), color="white", lw=0.8, alpha=0.9)
            for a, b in BONES:
                ax.plot(*zip(uv[a], uv[b], strict=True), color="black", lw=2.6)
                ax.plot(*zip(uv[a], uv[b], strict=True), color=colour, lw=1.6)
            ax.scatter(uv[list(TIPS), 0], uv[list(TIPS), 1], s=16, color=colour, edgecolors="black", linewidths=0.6,
                       zorder=3)  # fmt: skip
        ax.set_xlim(u0 - 0.5, u1 - 0.5)
        ax.set_ylim(v1 - 0.5, v0 - 0.5)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=8.5)
    fig.suptitle(
        f"Frame {frames.frame_numbers[frame]} from the camera: each method's silhouette and skeleton (colour, "
        "fingertips dotted) over the depth, the true skeleton in white",
        fontsize=9,
    )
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
    frame = frames.frame_numbers[plot_hard_frame(runs, frames, model, out / "hard_frame.png")]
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
the 21 keypoints. Speed is tracking only (segmentation excluded, it is shared), over the frames
after the first (which loads the compiled kernels); `handik track` reports its warm fps the same
way with segmentation included.

![per-method bars](error_bars.png)

![per-frame errors](error_curves.png)

## The hardest frame (like the paper's figure 4)

Frame {frame}, the one with the highest joint-angle error averaged over the methods, seen from
the camera: the depth image in grey (near is light), the points the methods fitted (yellow, first
panel), then the ground truth and each method, the hand's silhouette tinted in its colour, its
skeleton with the fingertips dotted, and the true skeleton in thin white lines to compare with.

![hard frame](hard_frame.png)

## Median milliseconds per stage

| method | track | refine | adapt |
|---|---|---|---|
{stage_rows}
"""
    path = out / "report.md"
    path.write_text(text)
    return path
