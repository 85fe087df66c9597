"""Render a ground-truth motion into a recording folder (the paper's synthetic input)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import COLOUR_FOLDER, GROUND_TRUTH, INTRINSICS, write_recording
from handik.synthetic.render import SensorNoise, render_hand


@dataclass(frozen=True)
class SynthResult:
    """What :func:`synthesize` wrote: the folder, the frame count and the hand pixels per frame."""

    path: Path
    frames: int
    hand_pixels: np.ndarray


def render_sequence(
    theta: np.ndarray,
    camera: CameraIntrinsics,
    model: HandModel | None = None,
    noise: SensorNoise | None = None,
    seed: int = 0,
):
    """Yield the noisy metric depth image (H, W) of each pose of ``theta`` (n, 26)."""
    model = model or HandModel.default()
    noise = SensorNoise() if noise is None else noise
    rng = np.random.default_rng(seed)
    for pose in np.atleast_2d(theta):
        yield noise.apply(render_hand(model, pose, camera), camera, rng)


def synthesize(
    theta: np.ndarray,
    out: str | Path,
    camera: CameraIntrinsics | None = None,
    model: HandModel | None = None,
    noise: SensorNoise | None = None,
    seed: int = 0,
    progress=None,
) -> SynthResult:
    """Render ``theta`` (n, 26) and write 16-bit depth PNGs, ``intrinsics.json`` and
    ``ground_truth.csv`` into ``out``; ``progress(1)`` is called after each frame if given."""
    theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
    camera = camera or CameraIntrinsics.default()
    pixels = []

    def frames():
        for depth in render_sequence(theta, camera, model, noise, seed):
            pixels.append(int((depth > 0).sum()))
            yield depth
            if progress is not None:
                progress(1)

    files = write_recording(out, camera, frames(), ground_truth=theta)
    return SynthResult(Path(out), len(files), np.asarray(pixels))


LABELS = "labels"  # a scene's per-pixel labels, beside its depth PNGs


def synthesize_scene(
    scene,
    out: str | Path,
    model: HandModel | None = None,
    noise: SensorNoise | None = None,
    seed: int = 0,
    progress=None,
    colour: bool = False,
) -> SynthResult:
    """Render a real-like :class:`~handik.synthetic.scenes.Scene` into ``out``: the depth PNGs
    and ``intrinsics.json`` of its own camera, ``ground_truth.csv`` (scenes with a hand) and
    ``labels/NNNNNN.png``, 8-bit, each pixel's :mod:`~handik.synthetic.scenes` label (0 none,
    1 hand, 2 arm, 3 other); with ``colour``, ``color/NNNNNN.png`` too
    (:meth:`~handik.synthetic.scenes.SceneFrame.colour`: the hand and arm in a skin tone, the
    rest not). ``hand_pixels`` counts the pixels labelled hand."""
    from handik.synthetic.scenes import HAND

    out = Path(out)
    (out / LABELS).mkdir(parents=True, exist_ok=True)
    if colour:
        (out / COLOUR_FOLDER).mkdir(exist_ok=True)
    pixels = []

    def frames():
        for i, frame in enumerate(scene.render(model, seed, noise)):
            Image.fromarray(frame.labels).save(out / LABELS / f"{i:06d}.png")
            if colour:
                Image.fromarray(frame.colour(i)).save(out / COLOUR_FOLDER / f"{i:06d}.png")
            pixels.append(int((frame.labels == HAND).sum()))
            yield frame.depth_m
            if progress is not None:
                progress(1)

    truth = None if scene.theta is None else scene.theta[: scene.frames]
    files = write_recording(out, scene.camera, frames(), ground_truth=truth)
    return SynthResult(out, len(files), np.asarray(pixels))


def foreign_files(folder: str | Path) -> list[Path]:
    """The files in ``folder`` that are not part of a recording folder (depth PNGs,
    ``intrinsics.json``, ``ground_truth.csv``, PNGs in ``color/``, ``mask/`` and ``labels/``):
    what ``handik synth --overwrite`` will not delete by replacing the folder."""
    folder = Path(folder)
    foreign = []
    for path in sorted(folder.iterdir()):
        if path.is_dir() and not path.is_symlink() and path.name in (COLOUR_FOLDER, "mask", LABELS):
            foreign += [p for p in sorted(path.iterdir()) if p.suffix.lower() != ".png" or not p.is_file()]
        elif not (path.is_file() and (path.suffix.lower() == ".png" or path.name in (INTRINSICS, GROUND_TRUTH))):
            foreign.append(path)
    return foreign
