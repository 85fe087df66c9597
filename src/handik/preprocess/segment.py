"""From a depth image to the tracker's target points (paper section 3's preprocessing).

Steps, each of which can end the frame with a reason:

1. **Working volume**: keep depths within ``[min_depth_m, max_depth_m]`` (and an optional box
   in the camera frame). Nothing left: ``empty``.
2. **The hand among the objects** (:mod:`handik.preprocess.candidates`): depth-continuous
   pieces, joined where one object (a curled hand) split; large flat surfaces (a table the
   hand touches) taken out (:mod:`handik.preprocess.surfaces`); each object's near part
   (``hand_depth_m`` behind its own nearest surface), or where the image border cuts that or
   it holds a disc wider than a hand, the part that sticks out farthest from the border and
   the wide parts. The nearest hand-like candidate (``min_blob_area_m2`` of area or more, no
   disc wider than ``max_hand_radius_m``, a base no wider than ``max_base_m``) is the hand.
   None: ``too small``, ``too wide: a wall, a table or a body``, ``no free end: a limb
   between a body and the image border`` or ``too far``.
3. **Skin colour** (optional, with a colour image): keep pixels inside the YCrCb skin box of
   Chai & Ngan (1999), ``Cr in [133, 173]``, ``Cb in [77, 127]``.
   An object held in the hand, one depth-continuous piece with it, is found by the shape of
   its surface (a sphere or a cylinder, :mod:`handik.preprocess.held`) and left out; the hand
   is then what lies within the grip's reach of it, the forearm cut there.
4. **Forearm removal** (where no held object cut it already): with an arm attached (the blob
   meets the image border, or its object goes on beyond it), the hand is the far end: within
   ``hand_length_m`` of the tip, cut ``forearm_keep_m`` past the palm (the widest place within
   ``palm_search_m`` of the tip) but never nearer the tip than ``min_hand_length_m``. Without,
   the palm centre is the blob's widest place (a metric distance transform) and the forearm the
   widest piece of the blob outside the palm disc (at least ``min_forearm_radius_m`` in
   inscribed radius and ``min_forearm_area_m2`` in area), cut ``forearm_keep_m`` past the
   palm's edge; given where the hand was in an earlier frame (``hand_hint_m``, the tracker's),
   the widest place within ``palm_hint_radius_m`` of the palm's centre then (a palm seen edge
   on is narrower than the forearm), and the forearm a piece on the wrist's side of it. The
   hand model has a forearm stub, so a little forearm is kept on purpose. Then finger-sized
   pieces of other objects in the hand's depth range within ``finger_reach_m`` of the palm
   centre are added: a fingertip cut off by a depth gap (beside a held object, only where it
   meets the hand or the object in the image: not the mug's handle).
5. **Uniform subsampling** to ``n_points`` pixels (seeded), with a normal per point estimated
   from the depth image's neighbours.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import numba
import numpy as np

from handik.preprocess.candidates import choose_hand, nearby_pieces
from handik.preprocess.held import HeldConfig, Primitive
from handik.preprocess.inputs import check_colour, check_depth_image, check_instance, check_mask
from handik.preprocess.morphology import NUMBA, Morphology
from handik.preprocess.regions import distance_beyond
from handik.sensor.camera import CameraIntrinsics


@dataclass(frozen=True)
class SegmentConfig:
    """Settings of :func:`segment_hand` (metres unless named otherwise).

    ``min_points``: fewer hand pixels than this after the forearm cut is no hand (``too few
    points``): a fit to a handful of pixels is no estimate. ``normals``: estimate a normal per
    target point (the tracker skips it unless it matches with normals). ``working_width``
    (pixels): an image at least twice as wide is segmented on every ``f``-th pixel of every
    ``f``-th row, ``f = width // working_width`` (a 640x480 frame at 320x240; the target points
    are a few hundred pixels either way), and the mask scaled back up; 0: at full resolution.
    ``crease_m`` (0: off, the default): split the pieces also along creases (a valley more than
    this deep over ``crease_step_m``) and drop held objects (pieces wider than ``wide_piece_m``
    that a sphere or a cylinder explains; :func:`handik.preprocess.candidates._held_objects`).
    Experimental, superseded by ``held``: 0.002 leaves most held objects out, but the crease
    splits also cost hands elsewhere (docs/recovery.md). ``held`` (a
    :class:`~handik.preprocess.held.HeldConfig`, the default; None: not looked for): an object
    held in the hand (a ball, a bottle, a mug), found in the hand's candidate as a sphere or a
    cylinder its surface fits (:mod:`handik.preprocess.held`), is left out, and the hand is
    what lies within the grip's reach of it (the forearm cut there). It is the segmentation's
    costliest step (a bare hand's segmentation takes 2.3 times as long with it); the tracker
    skips it where its fit of two frames before explained the hand and no object was held
    then (:func:`segment_hand`'s ``look_for_held``).
    ``palm_hint_radius_m``: with a hand hint (:func:`segment_hand`), how near its palm centre
    the palm centre of a blob without an arm attached is looked for (0: the hint is not used).
    """

    min_depth_m: float = 0.1
    max_depth_m: float = 1.5
    box_min_m: tuple[float, float, float] | None = None
    box_max_m: tuple[float, float, float] | None = None
    hand_depth_m: float = 0.15
    jump_m: float = 0.02
    crease_m: float = 0.0
    crease_step_m: float = 0.008
    wide_piece_m: float = 0.02
    min_object_radius_m: float = 0.025
    max_object_radius_m: float = 0.3
    object_fit_m: float = 0.002
    object_inliers: float = 0.5
    join_px: int = 4
    join_m: float = 0.05
    min_piece_area_m2: float = 1e-4
    max_hand_radius_m: float = 0.065
    finger_reach_m: float = 0.12
    min_fingertip_area_m2: float = 0.5e-4
    max_fingertip_area_m2: float = 15e-4
    max_hand_depth_m: float = 1.2
    min_blob_area_m2: float = 0.002
    use_skin: bool = True
    remove_forearm: bool = True
    forearm_keep_m: float = 0.03
    palm_search_m: float = 0.14
    hand_length_m: float = 0.2
    min_hand_length_m: float = 0.15
    max_base_m: float = 0.14
    min_protrusion_m: float = 0.05
    min_surface_area_m2: float = 0.01
    surface_m: float = 0.012
    min_forearm_area_m2: float = 0.0005
    min_forearm_radius_m: float = 0.014
    palm_hint_radius_m: float = 0.05
    held: HeldConfig | None = field(default_factory=HeldConfig)
    n_points: int = 512
    min_points: int = 16
    seed: int = 0
    normals: bool = True
    working_width: int = 0

    def __post_init__(self) -> None:
        if self.min_points < 1:
            raise ValueError(f"min_points must be at least 1, got {self.min_points}")
        if self.n_points < self.min_points:
            raise ValueError(
                f"n_points (target points per frame) must be at least {self.min_points}, the segmentation's "
                f"min_points (a fit to fewer is no estimate), got {self.n_points}"
            )
        if self.working_width < 0:
            raise ValueError(f"working_width must be 0 (off) or more, got {self.working_width}")


@dataclass
class Segmentation:
    """Result of :func:`segment_hand`.

    Attributes
    ----------
    reason : str
        Why there is no hand (``"empty"``, ``"too far"``, ``"too small"``, ``"too wide: a wall,
        a table or a body"``, ``"no free end: a limb between a body and the image border"``,
        ``"too few points"``), ``""`` where one was found.
    mask : ndarray of bool, shape (H, W)
        The hand pixels kept (before subsampling).
    points : ndarray, shape (k, 3)
        Subsampled target points (camera frame, m).
    normals : ndarray, shape (k, 3)
        Unit normals facing the camera, zero where they could not be estimated.
    pixels : ndarray of int, shape (k, 2)
        ``(v, u)`` of each target point.
    palm_centre_px : tuple of int or None
        ``(v, u)`` of the palm centre.
    forearm_pixels : int
        Blob pixels dropped as forearm.
    depth_m : ndarray, shape (H, W), or None
        Where a hand was found: the depth image it was found in (m, 0 where nothing was
        measured; the caller's array when it held no NaN), for the fit monitor.
    held_pixels : int
        Pixels left out as an object held in the hand (``SegmentConfig.held``; 0: none found,
        or not looked for).
    held_object : Primitive or None
        That object's shape (a sphere or a cylinder, camera frame), for the fit monitor (a
        right fit does not reach into it).
    """

    reason: str
    mask: np.ndarray
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    palm_centre_px: tuple[int, int] | None = None
    forearm_pixels: int = 0
    depth_m: np.ndarray | None = field(default=None, repr=False)
    held_pixels: int = 0
    held_object: Primitive | None = None

    @property
    def found(self) -> bool:
        """Whether a hand was found (then ``points`` holds its target points)."""
        return not self.reason

    @property
    def span_m(self) -> float:
        """The largest distance between two target points (m; 0 for fewer than two)."""
        return span_m(self.points)


def span_m(points: np.ndarray) -> float:
    """The largest distance between two of ``points`` (k, 3), in their units; 0 for k < 2.

    Only points on the convex hull can be farthest apart, so beyond a few hundred points the
    pairs are those of the hull's vertices, compared in blocks: memory stays O(k), not the
    O(k^2) of all pairs at once (5000 points would take 1.8 GB)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) > 256:
        from scipy.spatial import ConvexHull

        # QJ: joggle flat or collinear input by ~1e-11 so the hull exists; the vertices stay input points
        points = points[ConvexHull(points, qhull_options="QJ").vertices]
    best = 0.0
    for i in range(0, len(points), 256):
        block = points[i : i + 256]
        best = max(best, float(np.max(np.sum((block[:, None] - points[None]) ** 2, axis=-1), initial=0.0)))
    return best**0.5


def skin_mask(colour: np.ndarray) -> np.ndarray:
    """Skin-coloured pixels of an RGB uint8 image (H, W, 3) by the YCrCb box of Chai & Ngan."""
    colour = np.asarray(colour, dtype=np.float64)
    r, g, b = colour[..., 0], colour[..., 1], colour[..., 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    cr = (r - y) * 0.713 + 128.0
    cb = (b - y) * 0.564 + 128.0
    return (cr >= 133) & (cr <= 173) & (cb >= 77) & (cb <= 127)


def _pixel_area_m2(camera: CameraIntrinsics, depth: np.ndarray) -> np.ndarray:
    return depth**2 / (camera.fx * camera.fy)


def segment_hand(
    depth_m: np.ndarray,
    camera: CameraIntrinsics,
    config: SegmentConfig | None = None,
    colour: np.ndarray | None = None,
    mask: np.ndarray | None = None,
    morphology: Morphology = NUMBA,
    hand_hint_m: np.ndarray | None = None,
    look_for_held: bool = True,
) -> Segmentation:
    """Segment the hand in a metric depth image (H, W) and subsample target points.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth in metres, 0 or NaN where there is no measurement.
    camera : CameraIntrinsics
    config : SegmentConfig, optional
    colour : ndarray of uint8, shape (H, W, 3), optional
        Registered RGB image for the skin test.
    mask : ndarray of bool, shape (H, W), optional
        Pixels that may belong to the hand (a recording's own segmentation): only those are
        considered; every step after that is the same.
    morphology : Morphology
        The binary-image operations (:data:`~handik.preprocess.morphology.NUMBA`, or ``SCIPY``:
        the specification; the same result).
    hand_hint_m : ndarray, shape (2, 3), optional
        Where the palm's centre and the wrist were in an earlier frame (camera frame, m; the
        tracker gives those of its fit of two frames before where the monitor passed it,
        :func:`handik.hand.keypoints.hand_hint`): a blob without an arm attached has its palm
        looked for within ``palm_hint_radius_m`` of that centre, and its forearm on the wrist's
        side. The frame alone decides everything else.
    look_for_held : bool
        False: no held object is looked for, whatever ``config.held`` (the tracker's gate: its
        fit of two frames before explained the hand, and no object was held then).
    """
    cfg = check_instance(config, SegmentConfig, "config", optional=True) or SegmentConfig()
    if not look_for_held and cfg.held is not None:
        cfg = _no_held_test(cfg)
    check_instance(camera, CameraIntrinsics, "camera")
    shape = (camera.height, camera.width)
    depth, colour, mask = check_depth_image(depth_m, shape), check_colour(colour, shape), check_mask(mask, shape)
    if not np.isfinite(depth.sum()):  # (a sum is finite only if every depth is: a copy spared)
        depth = np.nan_to_num(depth, nan=0.0, posinf=0.0, neginf=0.0)
    factor = camera.width // cfg.working_width if cfg.working_width > 0 else 1
    if factor >= 2:
        return _decimated(depth, camera, cfg, colour, mask, morphology, factor, hand_hint_m)
    valid = (depth >= cfg.min_depth_m) & (depth <= cfg.max_depth_m)
    if mask is not None:
        valid &= mask
    if cfg.box_min_m is not None or cfg.box_max_m is not None:
        points = camera.backproject(np.where(valid, depth, 0.0))
        lo = np.asarray(cfg.box_min_m if cfg.box_min_m is not None else (-np.inf,) * 3)
        hi = np.asarray(cfg.box_max_m if cfg.box_max_m is not None else (np.inf,) * 3)
        with np.errstate(invalid="ignore"):
            valid &= np.all((points >= lo) & (points <= hi), axis=-1)
    if not valid.any():
        return Segmentation("empty", valid)
    region = choose_hand(depth, valid, camera, cfg, morphology)
    if isinstance(region, str):
        return Segmentation(region, np.zeros_like(valid))
    # the hand's pixels: its pieces with their rims (and the pixels around dropouts) back,
    # within its depth range and on the near side of every depth jump
    full_shape = depth.shape
    v0, v1, u0, u1 = morphology.window(region.pieces)
    origin, window = (v0, u0), np.s_[v0:v1, u0:u1]
    full_depth, depth = depth, depth[window]
    band = valid[window] & ~region.far[window] & (depth <= region.far_m)  # (in the window only: all that is used)
    if colour is not None and cfg.use_skin:  # (without the skin test the colour is not read)
        colour = colour[window]
    area = _pixel_area_m2(camera, depth)
    blob = band & morphology.dilate(region.pieces[window], iterations=2)
    if region.held is not None:  # (the object held in the hand, its rims too)
        blob &= ~region.held[window]
    if colour is not None and cfg.use_skin:
        blob &= skin_mask(colour)
        if not blob.any() or area[blob].sum() < cfg.min_blob_area_m2:
            return Segmentation("too small", uncrop(blob, full_shape, origin))
    centre, forearm = (None, 0)
    if cfg.remove_forearm and region.held is not None:
        # the forearm was cut where the hand grips the object (handik.preprocess.held); the
        # palm holds it: the hand's pixel nearest the one nearest the object's centre
        rows, cols = np.nonzero(blob)
        if len(rows) == 0:
            return Segmentation("too small", uncrop(blob, full_shape, origin))
        pv, pu = region.palm_px[0] - origin[0], region.palm_px[1] - origin[1]
        k = int(np.argmin((rows - pv) ** 2 + (cols - pu) ** 2))
        centre = (int(rows[k]), int(cols[k]))
    elif cfg.remove_forearm:
        # where the hand's object goes on beyond its depth range: an arm attached at that end
        # (looked for in the window grown by join_px: the object beyond may lie just outside it)
        r = cfg.join_px
        g0, g1 = max(v0 - r, 0), min(v1 + r, full_shape[0])
        h0, h1 = max(u0 - r, 0), min(u1 + r, full_shape[1])
        beyond = region.object[g0:g1, h0:h1] & ~region.pieces[g0:g1, h0:h1]
        attached = None
        if beyond.any():
            grown = np.zeros((g1 - g0, h1 - h0), dtype=bool)
            grown[v0 - g0 : v1 - g0, u0 - h0 : u1 - h0] = blob
            touching = _touching(grown, beyond, full_depth[g0:g1, h0:h1], r, cfg.join_m)
            attached = touching[v0 - g0 : v1 - g0, u0 - h0 : u1 - h0]
        hint = None if hand_hint_m is None or cfg.palm_hint_radius_m <= 0 else np.asarray(hand_hint_m, dtype=float)
        blob, centre, forearm = _remove_forearm(
            blob, depth, camera, area, cfg, morphology, origin, attached, full_shape, region.pieces[window], region.tip,
            hint,
        )  # fmt: skip
    if cfg.remove_forearm:
        centre = (centre[0] + origin[0], centre[1] + origin[1])
        # a fingertip cut off from the hand by a depth gap: another piece within reach of the palm
        cv, cu = centre
        palm = camera.backproject_pixels(np.array([cu]), np.array([cv]), np.array([full_depth[cv, cu]]))[0]
        tips = nearby_pieces(region, full_depth, camera, palm, cfg.finger_reach_m, cfg)
        if tips.any() and region.held is not None:
            tips = _meeting(tips, uncrop(blob, full_shape, origin) | region.held, 2 * cfg.join_px, morphology)
        if tips.any():  # (they may lie outside the hand's window: added in the whole image)
            blob = uncrop(blob, full_shape, origin)
            v0, v1, u0, u1 = morphology.window(tips)
            tip_band = valid[v0:v1, u0:u1] & ~region.far[v0:v1, u0:u1]
            tip_band &= full_depth[v0:v1, u0:u1] <= region.far_m
            blob[v0:v1, u0:u1] |= tip_band & morphology.dilate(tips[v0:v1, u0:u1], iterations=2)
            v0, v1, u0, u1 = morphology.window(blob)
            origin, blob, depth = (v0, u0), blob[v0:v1, u0:u1], full_depth[v0:v1, u0:u1]
    if int(blob.sum()) < cfg.min_points:
        return Segmentation("too few points", uncrop(blob, full_shape, origin), palm_centre_px=centre,
                            forearm_pixels=forearm)  # fmt: skip
    held = 0 if region.held is None else int(region.held.sum())
    result = Segmentation("", uncrop(blob, full_shape, origin), palm_centre_px=centre, forearm_pixels=forearm,
                          depth_m=full_depth, held_pixels=held, held_object=region.held_object)  # fmt: skip
    result.pixels, result.points, result.normals = subsample(
        depth, camera, blob, cfg.n_points, cfg.seed, origin, with_normals=cfg.normals
    )
    return result


def _meeting(tips: np.ndarray, around: np.ndarray, px: int, morphology) -> np.ndarray:
    """The pieces of ``tips`` (H, W) bool that meet ``around`` (H, W) bool within ``px``
    pixels in the image. Beside a held object a fingertip across a depth gap still meets the
    hand or the object that hides the rest of its finger; a piece apart from both (a mug's
    handle) is something else within the finger's reach."""
    v0, v1, u0, u1 = morphology.window(tips)
    v0, v1, u0, u1 = max(v0 - px, 0), min(v1 + px, tips.shape[0]), max(u0 - px, 0), min(u1 + px, tips.shape[1])
    pieces, _ = morphology.label(tips[v0:v1, u0:u1])
    near = morphology.dilate(around[v0:v1, u0:u1], iterations=px)
    out = np.zeros_like(tips)
    out[v0:v1, u0:u1] = np.isin(pieces, np.unique(pieces[near & (pieces > 0)]))
    return out


@functools.lru_cache(maxsize=8)
def _no_held_test(cfg: SegmentConfig) -> SegmentConfig:
    """``cfg`` without the held-object test (the tracker asks for it on most frames: a copy of
    the dataclass each time took 20 us, the cached one takes 7, for its hash)."""
    return replace(cfg, held=None)


def _decimated(
    depth, camera: CameraIntrinsics, cfg: SegmentConfig, colour, mask, morphology, f: int, hand_hint_m=None
) -> Segmentation:
    """:func:`segment_hand` on every ``f``-th pixel of every ``f``-th row of ``depth`` (H, W)
    (pixel ``(v, u)`` of the small image is ``(f v, f u)`` of the full one, so its camera is the
    full one's with ``fx, fy, cx, cy`` divided by ``f``), its result in full-image pixels: the
    mask scaled up by ``f`` (within the measured pixels), the target points as found."""
    H, W = depth.shape
    small = camera.grid(f)
    if colour is not None and colour.shape[:2] != depth.shape:
        raise ValueError(f"colour image has shape {colour.shape[:2]}, the depth image {depth.shape}")
    if mask is not None and np.shape(mask) != depth.shape:
        raise ValueError(f"mask has shape {np.shape(mask)}, the depth image {depth.shape}")
    inner = segment_hand(
        np.ascontiguousarray(depth[::f, ::f]), small, replace(cfg, working_width=0),
        None if colour is None else colour[::f, ::f], None if mask is None else np.asarray(mask)[::f, ::f], morphology,
        hand_hint_m,
    )  # fmt: skip
    full = np.zeros((H, W), dtype=bool)
    if inner.mask.any():  # (scaled up within the mask's box: most of the image is not the hand)
        v0, v1, u0, u1 = morphology.window(inner.mask)
        block = np.repeat(np.repeat(inner.mask[v0:v1, u0:u1], f, axis=0), f, axis=1)
        rows, cols = slice(v0 * f, min(v1 * f, H)), slice(u0 * f, min(u1 * f, W))
        full[rows, cols] = block[: rows.stop - rows.start, : cols.stop - cols.start] & (depth[rows, cols] > 0)
    centre = None if inner.palm_centre_px is None else (inner.palm_centre_px[0] * f, inner.palm_centre_px[1] * f)
    return Segmentation(inner.reason, full, inner.points, inner.normals, inner.pixels * f, centre,
                        inner.forearm_pixels * f * f, None if inner.depth_m is None else depth,
                        inner.held_pixels * f * f, inner.held_object)  # fmt: skip


def uncrop(mask: np.ndarray, shape: tuple[int, int], origin: tuple[int, int]) -> np.ndarray:
    """``mask`` of a crop at ``origin`` ``(v, u)`` pasted into an all-False image of ``shape``."""
    if mask.shape == shape:
        return mask
    out = np.zeros(shape, dtype=bool)
    out[origin[0] : origin[0] + mask.shape[0], origin[1] : origin[1] + mask.shape[1]] = mask
    return out


def _label_sums(values: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """Sum of ``values`` over each label 1..n (``ndi.sum`` computes the same by bincount)."""
    return np.bincount(labels.ravel(), weights=values.ravel(), minlength=n + 1)[1:]


def _touching(mask: np.ndarray, other: np.ndarray, depth: np.ndarray, radius: int, within_m: float) -> np.ndarray:
    """Pixels of ``mask`` with a pixel of ``other`` at most ``radius`` pixels away (in both
    directions) whose depth differs by less than ``within_m``: where a surface goes on."""
    out = np.zeros(mask.shape, dtype=np.bool_)
    _touching_kernel(np.ascontiguousarray(mask, dtype=np.bool_), np.ascontiguousarray(other, dtype=np.bool_),
                     np.ascontiguousarray(depth), int(radius), float(within_m), out)  # fmt: skip
    return out


@numba.njit(cache=True, nogil=True)
def _touching_kernel(mask, other, depth, radius, within_m, out):
    H, W = mask.shape
    for v in range(H):
        for u in range(W):
            if not mask[v, u]:
                continue
            z = depth[v, u]
            found = False
            for q in range(max(v - radius, 0), min(v + radius + 1, H)):
                for p in range(max(u - radius, 0), min(u + radius + 1, W)):
                    if other[q, p] and abs(z - depth[q, p]) < within_m:
                        found = True
                        break
                if found:
                    break
            out[v, u] = found


def _remove_forearm(
    blob, depth, camera, area, cfg, ops: Morphology, origin=(0, 0), attached=None, shape=None, core=None, tip=None,
    hand_hint=None,
):  # fmt: skip
    """Drop the forearm; returns (mask, palm centre, pixels dropped).

    With an arm attached (blob pixels at the image border, or ``attached`` (crop) bool: where
    the object goes on beyond the hand's depth range), the hand is the far end: the pixels
    within ``hand_length_m`` of the farthest point from the attachment (in 3D), the palm the
    widest place within ``palm_search_m`` of that point. Without, the palm is the widest place
    of the blob, and the forearm the widest piece outside the palm disc (at least
    ``min_forearm_radius_m`` wide and ``min_forearm_area_m2`` in area), cut ``forearm_keep_m``
    past the palm's edge. ``blob, depth, area`` are a crop at ``origin`` ``(v, u)`` of the image
    (the centre is in crop pixels) of an image of ``shape`` (H, W); ``core`` (crop) bool, the
    blob's eroded pieces, is where the palm and the far end may lie (not a flying pixel at its
    edge, whose depth lies anywhere between the hand's and what is behind it). ``hand_hint``
    (2, 3) m, an earlier palm centre and wrist: without an arm attached, the palm is the widest
    place within ``palm_hint_radius_m`` of that centre where the blob reaches there, the forearm
    a piece on the wrist's side of it (and the forearm then never taken for the hand)."""
    rows, cols = np.nonzero(blob)
    v0, v1, u0, u1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    # missing pixels inside the hand (sensor dropouts) are not its border
    crop = np.pad(blob[v0:v1, u0:u1], 1)
    edt = ops.distance_transform(ops.fill_holes(crop))[1:-1, 1:-1]
    # metres per pixel at each pixel's depth: the widest part in space is the palm, even if
    # the forearm is closer to the camera
    metric = edt * depth[v0:v1, u0:u1] / camera.fx
    # the blob's points (n, 3) in raster order, as camera.backproject computes them
    z = depth[rows, cols]
    points = np.stack(
        [(cols + origin[1] - camera.cx) / camera.fx * z, (rows + origin[0] - camera.cy) / camera.fy * z, z], axis=-1
    )
    h, w = shape if shape is not None else blob.shape  # the image's border, not the crop's
    v, u = rows + origin[0], cols + origin[1]
    exits = (v == 0) | (v == h - 1) | (u == 0) | (u == w - 1)
    if attached is not None:
        exits |= attached[rows, cols]
    inner = core[rows, cols] if core is not None else np.ones(len(rows), dtype=bool)
    if exits.any() and inner.any():
        if tip is not None:
            # the end chosen among the candidates; exits near it are fingers the border cuts
            far_from_tip = _squared_distances(points, tip) > (0.6 * cfg.hand_length_m) ** 2
            exits &= far_from_tip
        if exits.any():
            return _hand_end(blob, rows, cols, points, metric, (v0, u0), exits, inner, cfg, ops, tip)
    hinted = None
    if hand_hint is not None:
        # a palm seen edge on is narrower than the forearm: where the palm was decides
        hinted = _squared_distances(points, hand_hint[0]) <= cfg.palm_hint_radius_m**2
        hinted = hinted if hinted.any() else None
    if hinted is None:
        cv, cu = np.unravel_index(np.argmax(np.where(blob[v0:v1, u0:u1], metric, -1.0)), metric.shape)
        cv, cu = cv + v0, cu + u0
        centre = points[np.flatnonzero((rows == cv) & (cols == cu))[0]]
    else:
        widest = int(np.argmax(np.where(hinted, metric[rows - v0, cols - u0], -1.0)))
        cv, cu, centre = rows[widest], cols[widest], points[widest]
    palm_radius = metric[cv - v0, cu - u0]
    outside = np.zeros_like(blob)
    outside[rows, cols] = np.sqrt(_squared_distances(points, centre)) > 1.6 * palm_radius
    labels, n = ops.label(outside)
    if n == 0:
        return blob, (int(cv), int(cu)), 0
    piece_area = _label_sums(area, labels, n)
    # a piece's width is the blob's largest inscribed radius within it (metric): the forearm is
    # wider than a finger (about 2.5 cm against 1 cm), however short the piece of it in view
    full = np.zeros(blob.shape)
    full[v0:v1, u0:u1] = metric
    width = np.zeros(n + 1)
    np.maximum.at(width, labels.ravel(), full.ravel())  # ndi.maximum sorts the whole image
    width = width[1:]
    score = np.where(piece_area >= cfg.min_forearm_area_m2, width, 0.0)
    if hinted is not None:  # the forearm goes on from the wrist, away from the palm's centre
        piece = labels[rows, cols]
        count = np.maximum(np.bincount(piece, minlength=n + 1)[1:], 1)
        means = np.stack([np.bincount(piece, weights=points[:, a], minlength=n + 1)[1:] for a in range(3)], 1)
        towards_wrist = (means / count[:, None] - hand_hint[0]) @ (hand_hint[1] - hand_hint[0])
        score = np.where(towards_wrist > 0, score, 0.0)
    arm = int(np.argmax(score)) + 1
    if score[arm - 1] < cfg.min_forearm_radius_m:  # only fingers stick out: no forearm seen
        return blob, (int(cv), int(cu)), 0
    on_arm = labels[rows, cols] == arm
    keep = _palm_side(blob, rows, cols, points, (cv, cu), centre, palm_radius, points[on_arm].mean(axis=0), cfg, ops)
    kept = keep[rows, cols]
    swap = hinted is None and 2 * int(kept.sum()) < len(rows)
    if swap and points[on_arm, 2].mean() < points[kept, 2].mean() - _NEARER_M:
        # more cut off than kept, and what is cut off is nearer the camera: the widest place
        # was the forearm (a palm seen edge on is narrower), and the "forearm" the hand (a hand
        # is held towards the camera, the arm goes back); the palm is the widest place of that
        # piece, and the forearm lies towards the place first taken for the palm
        widest = np.flatnonzero(on_arm)[np.argmax(full[rows[on_arm], cols[on_arm]])]
        cv, cu, towards = rows[widest], cols[widest], centre
        centre, palm_radius = points[widest], full[cv, cu]
        keep = _palm_side(blob, rows, cols, points, (cv, cu), centre, palm_radius, towards, cfg, ops)
    return keep, (int(cv), int(cu)), int(blob.sum() - keep.sum())


_NEARER_M = 0.01  # see _remove_forearm: how much nearer the piece cut off must be to be the hand


def _squared_distances(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Squared distances (n,) of ``points`` (n, 3) from ``centre`` (3,), summed x + y + z (the
    order of ``np.sum(..., axis=1)`` and of ``np.linalg.norm``), without their temporaries."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    return _squared_distances_kernel(pts, np.asarray(centre, dtype=np.float64))


@numba.njit(cache=True, nogil=True)
def _squared_distances_kernel(points, centre):
    out = np.empty(len(points))
    cx, cy, cz = centre[0], centre[1], centre[2]
    for k in range(len(points)):
        dx, dy, dz = points[k, 0] - cx, points[k, 1] - cy, points[k, 2] - cz
        out[k] = dx * dx + dy * dy + dz * dz
    return out


def _projections(points: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """``(points - origin) @ direction`` (n,) of ``points`` (n, 3), without the temporaries."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    return _projections_kernel(pts, np.asarray(origin, dtype=np.float64), np.asarray(direction, dtype=np.float64))


@numba.njit(cache=True, nogil=True)
def _projections_kernel(points, origin, direction):
    out = np.empty(len(points))
    for k in range(len(points)):
        out[k] = ((points[k, 0] - origin[0]) * direction[0] + (points[k, 1] - origin[1]) * direction[1]
                  + (points[k, 2] - origin[2]) * direction[2])  # fmt: skip
    return out


def _palm_side(blob, rows, cols, points, palm_px, palm, palm_radius, towards_arm, cfg, ops: Morphology):
    """The pixels of ``blob`` (crop bool) on the palm's side of a cut ``forearm_keep_m`` past
    the palm's edge (``palm`` (3,) its centre at crop pixel ``palm_px``, ``palm_radius`` m) on
    the way to the point ``towards_arm`` (3,), connected to the palm (what is cut off must not
    come back as a separate island). ``rows, cols, points``: the blob's pixels and points."""
    direction = towards_arm - palm
    direction /= max(float(np.linalg.norm(direction)), 1e-12)
    keep = np.zeros_like(blob)
    keep[rows, cols] = _projections(points, palm, direction) <= palm_radius + cfg.forearm_keep_m
    labels, _ = ops.label(keep)
    return labels == labels[palm_px]


def _hand_end(blob, rows, cols, points, metric, corner, exits, inner, cfg, ops: Morphology, tip_m=None):
    """The far end of a blob with an arm attached at ``exits`` (n,) bool: ``(mask, palm
    centre, pixels dropped)`` (see :func:`_remove_forearm`). ``rows, cols`` (n,) are the blob's
    pixels, ``points`` (n, 3) theirs, ``inner`` (n,) bool the ones the far end and the palm may
    be, ``metric`` the inscribed radius (m) on the blob's box at ``corner`` (v, u)."""
    ends = points[exits]
    ends = ends[:: max(1, len(ends) // 200)]
    reach = distance_beyond(points, ends, np.zeros(len(ends)))  # (3D distance to the nearest exit)
    if tip_m is None:
        tip = int(np.argmax(np.where(inner, reach, -1.0)))
    else:  # (the inner pixel nearest the tip given)
        tip = int(np.argmin(np.where(inner, _squared_distances(points, tip_m), np.inf)))
    hand = reach >= reach[tip] - cfg.hand_length_m
    search = hand & inner & (np.sqrt(_squared_distances(points, points[tip])) <= cfg.palm_search_m)
    radius = metric[rows - corner[0], cols - corner[1]]
    palm = int(np.argmax(np.where(search, radius, -1.0)))
    # and no further towards the arm than forearm_keep_m past the palm's edge
    towards = ends.mean(axis=0) - points[palm]
    towards /= max(float(np.linalg.norm(towards)), 1e-12)
    # (and never nearer the tip than min_hand_length_m: side on, the fingers side by side can
    # look wider than the palm)
    past_palm = _projections(points, points[palm], towards) <= radius[palm] + cfg.forearm_keep_m
    hand &= past_palm | (_projections(points, points[tip], towards) <= cfg.min_hand_length_m)
    keep = np.zeros_like(blob)
    keep[rows[hand], cols[hand]] = True
    labels, _ = ops.label(keep)  # what is cut off must not come back as a separate island
    keep = labels == labels[rows[palm], cols[palm]]
    return keep, (int(rows[palm]), int(cols[palm])), int(blob.sum() - keep.sum())


def subsample(
    depth: np.ndarray,
    camera: CameraIntrinsics,
    mask: np.ndarray,
    n_points: int,
    seed: int = 0,
    origin: tuple[int, int] = (0, 0),
    with_normals: bool = True,
):
    """``n_points`` pixels of ``mask`` drawn uniformly without replacement (all if fewer).

    ``depth`` and ``mask`` may be a crop whose top-left pixel is ``origin`` ``(v, u)`` of the
    image; the pixels returned are the image's.

    Returns
    -------
    pixels : ndarray, shape (k, 2) of ``(v, u)``
    points : ndarray, shape (k, 3)
    normals : ndarray, shape (k, 3)
        From the cross product of the central differences of neighbouring points, facing the
        camera; zero where a neighbour is missing or on the other side of a depth jump (or
        everywhere without ``with_normals``).
    """
    rows, cols = np.nonzero(mask)
    if len(rows) > n_points:
        pick = np.sort(np.random.default_rng(seed).choice(len(rows), size=n_points, replace=False))
        rows, cols = rows[pick], cols[pick]
    z = depth[rows, cols]
    normals = estimate_normals(depth, camera, rows, cols, origin=origin) if with_normals else np.zeros((len(z), 3))
    rows, cols = rows + origin[0], cols + origin[1]
    points = camera.backproject_pixels(cols, rows, z)
    return np.stack([rows, cols], axis=1), points, normals


def estimate_normals(
    depth: np.ndarray,
    camera: CameraIntrinsics,
    rows: np.ndarray,
    cols: np.ndarray,
    jump_m: float = 0.01,
    origin: tuple[int, int] = (0, 0),
):
    """Camera-facing unit normals (n, 3) at pixels ``(rows, cols)`` of ``depth``; zero where
    undefined (a neighbour missing, or more than ``jump_m`` nearer or farther). ``depth`` may be
    a crop at ``origin`` ``(v, u)`` of the image. The normal is the cross product of the central
    differences of the neighbouring points (left to right, up to down), clamped at the border.
    A compiled loop (the NumPy one, :func:`estimate_normals_reference`, took 1 ms for 512
    points: a dozen small arrays)."""
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    depth = np.ascontiguousarray(depth, dtype=np.float64)
    c = camera
    return _normals(depth, rows, cols, jump_m, float(c.fx), float(c.fy), float(c.cx), float(c.cy), *origin)


@numba.njit(cache=True, nogil=True)
def _normals(depth, rows, cols, jump_m, fx, fy, cx, cy, v0, u0):
    H, W = depth.shape
    out = np.zeros((len(rows), 3))
    for k in range(len(rows)):
        r, c = rows[k], cols[k]
        z = depth[r, c]
        up, down = max(r - 1, 0), min(r + 1, H - 1)
        left, right = max(c - 1, 0), min(c + 1, W - 1)
        zl, zr, zu, zd = depth[r, left], depth[r, right], depth[up, c], depth[down, c]
        ok = True
        for d in (zl, zr, zu, zd):
            if not (d > 0 and abs(d - z) < jump_m):
                ok = False
        if not ok:
            continue
        # the neighbours' points, as CameraIntrinsics.backproject_pixels computes them
        ax = (right + u0 - cx) / fx * zr - (left + u0 - cx) / fx * zl
        ay = (r + v0 - cy) / fy * zr - (r + v0 - cy) / fy * zl
        az = zr - zl
        bx = (c + u0 - cx) / fx * zd - (c + u0 - cx) / fx * zu
        by = (down + v0 - cy) / fy * zd - (up + v0 - cy) / fy * zu
        bz = zd - zu
        nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
        norm = np.sqrt(nx * nx + ny * ny + nz * nz)
        if not norm > 0:
            continue
        nx, ny, nz = nx / norm, ny / norm, nz / norm
        px, py = (c + u0 - cx) / fx * z, (r + v0 - cy) / fy * z
        if nx * px + ny * py + nz * z > 0:  # face the camera
            nx, ny, nz = -nx, -ny, -nz
        out[k, 0], out[k, 1], out[k, 2] = nx, ny, nz
    return out


def estimate_normals_reference(
    depth: np.ndarray,
    camera: CameraIntrinsics,
    rows: np.ndarray,
    cols: np.ndarray,
    jump_m: float = 0.01,
    origin: tuple[int, int] = (0, 0),
):
    """:func:`estimate_normals` in NumPy: its specification (the same to rounding, tested)."""
    H, W = depth.shape
    up, down = np.clip(rows - 1, 0, H - 1), np.clip(rows + 1, 0, H - 1)
    left, right = np.clip(cols - 1, 0, W - 1), np.clip(cols + 1, 0, W - 1)
    z = depth[rows, cols]
    neighbours = [depth[rows, left], depth[rows, right], depth[up, cols], depth[down, cols]]
    ok = np.all([(d > 0) & (np.abs(d - z) < jump_m) for d in neighbours], axis=0)
    v0, u0 = origin
    pl = camera.backproject_pixels(left + u0, rows + v0, neighbours[0])
    pr = camera.backproject_pixels(right + u0, rows + v0, neighbours[1])
    pu = camera.backproject_pixels(cols + u0, up + v0, neighbours[2])
    pd = camera.backproject_pixels(cols + u0, down + v0, neighbours[3])
    n = np.cross(pr - pl, pd - pu)
    norm = np.linalg.norm(n, axis=1)
    ok &= norm > 0
    n = np.where(ok[:, None], n / np.where(norm > 0, norm, 1.0)[:, None], 0.0)
    centre = camera.backproject_pixels(cols + u0, rows + v0, z)
    flip = np.einsum("ki,ki->k", n, centre) > 0  # face the camera
    n[flip] *= -1
    return n
