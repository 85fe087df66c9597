"""Overlay images that show what segmentation kept: depth in grey, the hand in red, the
target points in yellow, the palm centre as a cyan cross; optionally the outline of a fitted
hand model in green."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from handik.preprocess.segment import Segmentation


def grey_depth(depth_m: np.ndarray) -> np.ndarray:
    """RGB float (H, W, 3) 0-255 of a depth image (H, W) m: near light, far dark, nothing black."""
    valid = depth_m > 0
    grey = np.zeros(depth_m.shape)
    if valid.any():
        lo, hi = np.percentile(depth_m[valid], [1, 99])
        grey[valid] = 1.0 - np.clip((depth_m[valid] - lo) / max(hi - lo, 1e-6), 0, 1) * 0.8
    return np.repeat((grey * 255)[..., None], 3, axis=-1)


def outline(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels of ``mask`` with a 4-neighbour outside it (or on the border)."""
    inner = mask.copy()
    inner[1:-1, 1:-1] &= mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    return mask & ~inner


def overlay_image(depth_m: np.ndarray, segmentation: Segmentation, model_mask: np.ndarray | None = None) -> np.ndarray:
    """RGB uint8 image (H, W, 3) of a depth frame (H, W) with its segmentation drawn on it, and
    the outline of ``model_mask`` (H, W) bool (the pixels a fitted model covers) if given."""
    rgb = grey_depth(depth_m)
    mask = segmentation.mask
    rgb[mask] = 0.45 * rgb[mask] + 0.55 * np.array([230.0, 40.0, 40.0])
    if len(segmentation.pixels):
        v, u = segmentation.pixels[:, 0], segmentation.pixels[:, 1]
        rgb[v, u] = (255, 230, 0)
    if segmentation.palm_centre_px is not None:
        cv, cu = segmentation.palm_centre_px
        H, W = depth_m.shape
        for d in range(-6, 7):
            if 0 <= cv + d < H:
                rgb[cv + d, max(cu, 0) if 0 <= cu < W else 0] = (0, 220, 255)
            if 0 <= cu + d < W and 0 <= cv < H:
                rgb[cv, cu + d] = (0, 220, 255)
    if model_mask is not None:
        rgb[outline(model_mask)] = (40, 230, 60)
    return rgb.astype(np.uint8)


def write_overlay(
    path: str | Path, depth_m: np.ndarray, segmentation: Segmentation, model_mask: np.ndarray | None = None
) -> None:
    Image.fromarray(overlay_image(depth_m, segmentation, model_mask)).save(path)
