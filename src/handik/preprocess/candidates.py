"""Choosing the hand among the objects of a depth image.

1. **Pieces**: the measured pixels of the working volume, split wherever neighbouring depths
   jump by more than ``jump_m`` (a hand in front of the body touches it in the image, not in
   space) and eroded by one pixel (noisy edges and flying pixels make thin bridges).
2. **Objects**: pieces that touch (within ``join_px`` pixels) at nearly the same depth (within
   ``join_m``) are one object again: a curled hand splits at every finger in front of another
   (the split and the erosion leave gaps of three pixels; one hand's pieces lie within 5 cm
   of each other in depth, a hand held before a body 10 cm and more in front of it). Pieces
   smaller than ``min_piece_area_m2`` (specks, flying pixels) join nothing, so a few stray
   pixels near the camera never decide where another object's hand is.
3. **Surfaces**: an object holding a large flat surface (a table the hand touches, a wall;
   :mod:`handik.preprocess.surfaces`) is looked at without it, piece by piece.
4. **Candidates**: each object's near part, the ``hand_depth_m`` behind its own nearest
   surface (the hand is held in front of the arm and the body it belongs to), unless the
   image border cuts that part or it holds a disc wider than a hand (``max_hand_radius_m``):
   then the arm enters there or the hand touches the body, and the candidate is the part
   that sticks out farthest (:func:`protrusion`). Nothing sticks out: a wall, a table or a
   body. Based on a wide part and on the border, far apart: a limb between them (an arm
   hanging down), no hand.
   A candidate holding an object (a sphere or a cylinder its surface fits:
   :mod:`handik.preprocess.held`) is the rest of it within the grip's reach of the object,
   with other objects' pieces beside the object (a wrist behind an object that hides the
   palm, split from it by a depth jump).
5. **The hand**: the nearest candidate with at least ``min_blob_area_m2`` of area whose base
   (where it meets the border, a wide part or the rest of its object) is at most
   ``max_base_m`` across; else the nearest candidate cut wider (more likely the scene beyond
   the hand). None: the nearest object's reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from handik.preprocess.held import Primitive, circle_across, crop_points, fit_held, grip
from handik.preprocess.morphology import Morphology
from handik.preprocess.regions import AREA, FAR, NEAR, U0, U1, V0, V1, distance_beyond, groups, regions
from handik.preprocess.surfaces import find_surface
from handik.sensor.camera import CameraIntrinsics

_FINGER_M = 0.1  # the longest a finger (or a piece of one) is
_SURFACE_M = 0.4  # the least extent of a surface find_surface accepts (spreads of 12 and 4.5 cm)

TOO_WIDE = "too wide: a wall, a table or a body"
NO_FREE_END = "no free end: a limb between a body and the image border"


@dataclass(frozen=True)
class HandRegion:
    """The chosen hand: its ``pieces`` (H, W) bool (the joined, eroded pieces of the hand), its
    depth range ``near_m`` .. ``far_m``, the jump edges ``far`` (H, W) bool, the image's piece
    ``labels`` (H, W) and their ``stats`` (see :mod:`handik.preprocess.regions`), which
    labels are its object's (``own`` (n + 1,) bool) and the object's pixels (``object`` (H, W)
    bool: those labels' pixels, without a surface taken out of them); ``tip`` (3,), camera
    frame (m): the hand's far end from the border or the body it sticks out of (None where the
    hand is the near part of its object). With an object held in the hand
    (:mod:`handik.preprocess.held`): its pixels ``held`` (H, W) bool (with their rims), the
    pieces the hand without it and without the arm beyond it (the forearm already cut),
    ``palm_px`` (v, u) the hand's pixel nearest the object's centre (the palm grips it) and the
    object's shape ``held_object`` (a :class:`~handik.preprocess.held.Primitive`)."""

    pieces: np.ndarray
    near_m: float
    far_m: float
    far: np.ndarray
    labels: np.ndarray
    stats: np.ndarray
    own: np.ndarray
    object: np.ndarray
    tip: np.ndarray | None = None
    held: np.ndarray | None = None
    palm_px: tuple[int, int] | None = None
    held_object: Primitive | None = None


def choose_hand(depth: np.ndarray, valid: np.ndarray, camera: CameraIntrinsics, cfg, ops: Morphology):
    """The hand among the objects of ``depth`` (H, W) metres within ``valid`` (H, W) bool, as a
    :class:`HandRegion`, or the reason there is none (str); ``cfg`` is a :class:`SegmentConfig`."""
    far = ops.far_side_of_jumps(depth, cfg.jump_m)
    edges = far
    if cfg.crease_m > 0:
        edges = far | ops.creases(depth, cfg.crease_step_m, cfg.crease_m, camera.fx, cfg.jump_m)
    labels, n = ops.label(ops.erode(valid & ~edges))
    if n == 0:
        return "too small"
    stats = regions(labels, n, depth, camera.fx, camera.fy)
    eligible = stats[:, AREA] >= cfg.min_piece_area_m2
    eligible[0] = False
    if not eligible.any():
        return "too small"
    if cfg.crease_m > 0:  # (an object in the hand joins nothing, and is no hand)
        eligible &= ~_held_objects(labels, stats, eligible, depth, camera, cfg, ops)
        if not eligible.any():
            return "too small"
    group = groups(labels, n, depth, eligible, cfg.join_px, cfg.join_m)
    ids = np.flatnonzero(eligible)
    roots = np.unique(group[ids])
    near = np.array([stats[ids[group[ids] == r], NEAR].min() for r in roots])
    reason, cut_wide, best, best_stub = "too small", None, None, None
    for k in np.argsort(near, kind="stable"):
        if best is not None and near[k] >= best.near_m:
            break  # (no candidate of this object or the ones after it is nearer)
        if near[k] > cfg.max_hand_depth_m:
            reason = "too far" if reason == "too small" else reason
            break
        members = ids[group[ids] == roots[k]]
        window = _box(stats[members], labels.shape, 2)
        own = np.zeros(n + 1, dtype=bool)
        own[members] = True
        parts, surface = _without_surfaces(own[labels[window]], depth[window], window, camera, cfg, ops, stats[members])
        if surface and reason == "too small":
            reason = TOO_WIDE  # (unless what is left of it holds a hand)
        for obj, near_m in parts:
            found = _candidate(obj, depth[window], window, labels.shape, near_m, camera, cfg, ops)
            if isinstance(found, str):
                if found != "too small":
                    reason = found  # (a small near object does not hide why a large one is no hand)
                continue
            crop, near_m, far_m, base_m, tip, stub = found
            pieces, whole = np.zeros(labels.shape, dtype=bool), np.zeros(labels.shape, dtype=bool)
            pieces[window], whole[window] = crop, obj
            held, palm_px, mine, shape = None, None, own, None
            found_held = _without_held(crop, obj, window, labels, eligible, own, depth, camera, cfg, ops)
            if found_held is not None:
                found_held, big, added = found_held
                pieces[:], held = False, np.zeros(labels.shape, dtype=bool)
                pieces[big], held[big] = found_held.hand, found_held.object
                palm_px = (found_held.palm_px[0] + big[0].start, found_held.palm_px[1] + big[1].start)
                mine = own.copy()
                mine[added] = True
                far_m = max(far_m, float(depth[big][found_held.hand].max()) + cfg.jump_m)
                shape = found_held.primitive
            region = HandRegion(pieces, near_m, far_m, far, labels, stats, mine, whole, tip, held, palm_px, shape)
            if base_m <= cfg.max_base_m:
                # the nearest candidate, not the one of the nearest object: an object's near
                # surface (the other arm reaching out of the image, joined to the body) may lie
                # far from the candidate it holds (the head on the body's shoulders); and a
                # stub on the border (an arm's end, or a hand partly outside the image) only
                # where no whole hand is in view
                if stub:
                    best_stub = best_stub if best_stub is not None and best_stub.near_m <= region.near_m else region
                elif best is None or region.near_m < best.near_m:
                    best = region
                continue
            # cut wide (by the image border, or where it goes on): more likely the body or the
            # scene beyond the hand, chosen only if no other object is a hand
            cut_wide = cut_wide or region
    if best is not None or best_stub is not None:
        return best if best is not None else best_stub
    if cut_wide is not None:
        return cut_wide
    return reason


def _without_held(crop, whole, window, labels, eligible, own, depth, camera: CameraIntrinsics, cfg, ops: Morphology):
    """An object held in the candidate ``crop`` (h, w) bool at ``window`` (slices) of the
    image (:mod:`handik.preprocess.held`): ``(held, big, added)``, the
    :class:`~handik.preprocess.held.HeldObject` in the window ``big`` (``window`` grown by the
    grip's reach; its ``object`` grown by two pixels, the pieces' eroded rims, outside its
    ``hand``) and the labels (k,) of other objects' pieces beside it that it took into the hand
    (a wrist behind an object that hides the palm, split from it by a depth jump). None
    without one (``cfg.held`` None: not looked for), or where the hand without it is smaller
    than ``min_blob_area_m2`` (then the primitive may have been the hand). ``labels``, the
    image's pieces, ``eligible`` and ``own`` (n + 1,) bool: which may join, which are the
    candidate's object's; ``depth`` (H, W) m, the image's."""
    if cfg.held is None:
        return None
    origin = (window[0].start, window[1].start)
    primitives = fit_held(crop, depth[window], origin, camera, cfg.held, depth, cfg.seed)
    if not primitives:
        return None
    (H, W), (v0, v1), (u0, u1) = labels.shape, (window[0].start, window[0].stop), (window[1].start, window[1].stop)
    for primitive in primitives:
        m = int(np.ceil(cfg.held.grip_reach_m * camera.fx / max(float(primitive.centre[2]), 0.1)))
        big = np.s_[max(v0 - m, 0) : min(v1 + m, H), max(u0 - m, 0) : min(u1 + m, W)]
        at = (big[0].start, big[1].start)
        mask = np.zeros((big[0].stop - at[0], big[1].stop - at[1]), dtype=bool)
        mask[v0 - at[0] : v1 - at[0], u0 - at[1] : u1 - at[1]] = crop
        # other objects' pieces that meet the object in the image (within twice the joining
        # distance: the object's rim and theirs eroded, a dropout between)
        rows, cols, points = crop_points(mask, depth[big], at, camera)
        gap = primitive.distance(points)
        inside = gap <= cfg.held.inside_m
        obj = np.zeros_like(mask)
        obj[rows[inside], cols[inside]] = True
        # a primitive that goes on where the candidate was cut from the rest of its object or
        # by the image border is the limb the candidate sticks out on (an arm leaving, the
        # bulge of a wrist), no object in the hand (the hand holds that, at the other end)
        goes_on = np.zeros_like(mask)
        goes_on[v0 - at[0] : v1 - at[0], u0 - at[1] : u1 - at[1]] = (whole & ~crop) | _image_border(
            crop.shape, window, (H, W)
        )
        goes_on = ops.dilate(goes_on, iterations=2) & mask
        if (obj & goes_on).any():
            continue
        piece = labels[big]
        others = eligible[piece] & ~own[piece]
        added = np.zeros(0, dtype=piece.dtype)
        if others.any():
            added = np.unique(piece[ops.dilate(obj, iterations=2 * cfg.join_px) & others])
        extra = others & np.isin(piece, added)
        if extra.any():  # (the grip's pixels are the candidate's and theirs: measured once)
            rows, cols, points = crop_points(mask | extra, depth[big], at, camera)
            gap = primitive.distance(points)
            # a wrist behind the object lies mostly within the grip's reach of it; a piece
            # mostly beyond is something else (the body a forearm's cylinder reaches to)
            of = np.where(extra[rows, cols], piece[rows, cols], 0)
            within = np.bincount(of, weights=gap <= cfg.held.grip_reach_m, minlength=len(own))
            added = added[within[added] >= 0.5 * np.bincount(of, minlength=len(own))[added]]
            kept = ~extra[rows, cols] | mask[rows, cols] | np.isin(piece[rows, cols], added)
            rows, cols, points, gap = rows[kept], cols[kept], points[kept], gap[kept]
            extra = others & np.isin(piece, added)
        found = grip(
            mask, extra, depth[big], at, camera, primitive, cfg.held, ops.label, goes_on, (rows, cols, points, gap)
        )
        if found is not None:
            break
    else:
        return None
    z = depth[big][found.hand]
    if float(np.sum(z**2)) / (camera.fx * camera.fy) < cfg.min_blob_area_m2:
        return None
    return replace(found, object=ops.dilate(found.object, iterations=2) & ~found.hand), big, added


def _held_objects(labels, stats, eligible, depth, camera: CameraIntrinsics, cfg, ops: Morphology):
    """(n + 1,) bool: the pieces that are objects held in the hand (a ball, a cylinder, a mug),
    not the hand.

    A held object touches the hand along creases (:func:`~handik.preprocess.morphology.creases`),
    which split it from the hand; the joining rule, which re-joins a curled hand's fingers,
    would join it back. Such a piece is wider than a finger (an inscribed disc of
    ``wide_piece_m`` radius or more: only a palm, an arm, a body or an object is), it does not
    meet the image border (an arm leaving the image does), and a sphere or a cylinder of
    ``min_object_radius_m`` to ``max_object_radius_m`` radius explains it: at least
    ``object_inliers`` of its points within ``object_fit_m`` of it (a palm, the fingers'
    sides and their gaps, is no such surface)."""
    held = np.zeros(len(stats), dtype=bool)
    h, w = labels.shape
    r = cfg.wide_piece_m
    # (a piece can hold the disc only if its box is twice the radius across, in metres, and
    # its area that of the disc)
    across = np.minimum((stats[:, U1] - stats[:, U0] + 1) / camera.fx, (stats[:, V1] - stats[:, V0] + 1) / camera.fy)
    maybe = eligible & (across * stats[:, FAR] >= 2 * r) & (stats[:, AREA] >= np.pi * r**2)
    maybe &= (stats[:, V0] > 2) & (stats[:, U0] > 2) & (stats[:, V1] < h - 3) & (stats[:, U1] < w - 3)
    for k in np.flatnonzero(maybe):
        window = _box(stats[k : k + 1], labels.shape, 1)
        piece = labels[window] == k
        if _inscribed_radius_m(piece, depth[window], camera, ops) < r:
            continue
        rows, cols = np.nonzero(piece)
        points = _points(rows[_grid_pick(rows, cols, 600)], cols[_grid_pick(rows, cols, 600)], depth[window],
                         window, camera)  # fmt: skip
        held[k] = _explained_by_primitive(points, cfg)
    return held


def _explained_by_primitive(points: np.ndarray, cfg) -> bool:
    """Whether a sphere or a cylinder (its axis along one of the points' two main directions)
    of ``min_object_radius_m`` to ``max_object_radius_m`` radius explains ``points`` (n, 3) m:
    ``object_inliers`` of them within ``object_fit_m`` of its surface (fitted by least squares,
    then again to the points within three times that)."""
    centre = points.mean(axis=0)
    local = points - centre
    _, axes = np.linalg.eigh(np.cov(local.T))  # (ascending: the last is the longest direction)
    fits = [lambda q: _sphere_distance(q)]
    for a in (axes[:, 2], axes[:, 1]):
        fits.append(lambda q, a=a: _cylinder_distance(q, a))
    for fit in fits:
        inside = np.ones(len(local), dtype=bool)
        for _ in range(2):
            found = fit(local[inside])
            if found is None:
                break
            distance, radius = found(local)
            inside = distance <= 3 * cfg.object_fit_m
            if inside.sum() < 10:
                found = None
                break
        if found is None or not cfg.min_object_radius_m <= radius <= cfg.max_object_radius_m:
            continue
        if np.mean(distance <= cfg.object_fit_m) >= cfg.object_inliers:
            return True
    return False


def _sphere_distance(q: np.ndarray):
    """The least-squares sphere through ``q`` (n, 3): a function of points giving (distances
    (m,) to its surface, its radius), or None."""
    A = np.column_stack([q, np.ones(len(q))])
    b = -np.sum(q**2, axis=1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    c = -0.5 * sol[:3]
    r2 = float(c @ c - sol[3])
    if r2 <= 0:
        return None
    r = r2**0.5
    return lambda p: (np.abs(np.linalg.norm(p - c, axis=1) - r), r)


def _cylinder_distance(q: np.ndarray, axis: np.ndarray):
    """The least-squares cylinder along ``axis`` (3,) through ``q`` (n, 3) (a circle fitted to
    the points projected across the axis), as :func:`_sphere_distance`."""
    circle = circle_across(q, axis)
    if circle is None:
        return None
    basis, c, r = circle
    return lambda p: (np.abs(np.linalg.norm(p @ basis - c, axis=1) - r), r)


def _without_surfaces(obj, depth, window, camera: CameraIntrinsics, cfg, ops: Morphology, stats):
    """``([(object (h, w) bool, nearest depth m), ...], surface found)``: ``obj`` itself, or,
    where it holds a large flat surface (:func:`~handik.preprocess.surfaces.find_surface`; only
    objects of at least ``min_surface_area_m2`` are looked at), its pieces without the surface,
    nearest first. ``obj`` and ``depth`` are a crop at ``window`` (slices), ``stats`` the
    :func:`~handik.preprocess.regions.regions` rows of its pieces."""
    if _box_extent_m(stats, camera) < _SURFACE_M:
        # (too small to hold a surface, whatever the sample below: a hand alone; found from the
        # pieces' boxes, which spares a pass over the object's pixels in most frames)
        return [(obj, float(stats[:, NEAR].min()))], False
    rows, cols = np.nonzero(obj)
    z = depth[rows, cols]
    if float(np.sum(z**2)) / (camera.fx * camera.fy) < cfg.min_surface_area_m2:
        return [(obj, float(z.min()))], False
    pick, stride = _grid_pick(rows, cols, 1000, stride=True)
    sample = _points(rows[pick], cols[pick], depth, window, camera)
    if np.linalg.norm(sample.max(axis=0) - sample.min(axis=0)) < _SURFACE_M:
        return [(obj, float(z.min()))], False  # (too small to hold a surface; a hand alone)
    surface = find_surface(sample, cfg.surface_m, cells=np.stack([rows[pick], cols[pick]], axis=1) // stride)
    if surface is None:
        return [(obj, float(z.min()))], False
    normal, offset = surface
    points = _points(rows, cols, depth, window, camera)
    rest = np.zeros_like(obj)
    off = np.abs(points @ normal - offset) > cfg.surface_m
    rest[rows[off], cols[off]] = True
    labels, n = ops.label(rest)
    if n == 0:
        return [], True
    near = np.full(n + 1, np.inf)
    np.minimum.at(near, labels[rest], depth[rest])
    return [(labels == k, float(near[k])) for k in np.argsort(near[1:], kind="stable") + 1], True


def _candidate(obj, depth, window, shape, near_m, camera: CameraIntrinsics, cfg, ops: Morphology):
    """The hand-like part of one object: ``(crop, near_m, far_m, base_m, tip)`` or why it is none.

    ``obj`` (h, w) bool is the object's (eroded) pixels in its ``window`` (slices) of an image
    of ``shape``, ``depth`` (h, w) the depths there, ``near_m`` its nearest depth. The candidate
    is the object's near part, ``hand_depth_m`` behind its nearest surface (the hand is held in
    front of the arm and the body it belongs to), unless that part is cut by the image border
    or holds a disc wider than a hand: then the arm enters there, or the hand touches the body,
    and the candidate is the part of the object that sticks out farthest (:func:`protrusion`).
    ``base_m`` is how wide (m) the candidate's base is (where it meets the border or the wide
    part; 0 where it meets neither), ``tip`` (3,) the point farthest out (None for a near part),
    ``stub`` whether it sticks out less than a hand's length (``min_hand_length_m``) from
    there: the end of an arm the border cuts, or a hand partly outside the image."""
    far_m = near_m + cfg.hand_depth_m
    crop = obj & (depth <= far_m)
    edge = _image_border(crop.shape, window, shape)
    if (crop & edge).any() or _inscribed_radius_m(crop, depth, camera, ops) > cfg.max_hand_radius_m:
        found = protrusion(obj, depth, edge, window, camera, cfg, ops)
        if isinstance(found, str):
            return found
        crop, base_m, tip, sticks_out = found
        stub = sticks_out < cfg.min_hand_length_m
        if _inscribed_radius_m(crop, depth, camera, ops) > cfg.max_hand_radius_m:
            return TOO_WIDE  # (a head on the shoulders)
        far_m = float(depth[crop].max()) + cfg.jump_m  # (the rims of its pieces too)
    else:
        base_m, tip, stub = 0.0, None, False
    z = depth[crop]
    area = float(np.sum(z**2) / (camera.fx * camera.fy))
    if area < cfg.min_blob_area_m2:
        return "too small"
    return crop, float(z.min()), far_m, base_m, tip, stub


def protrusion(obj, depth, edge, window, camera: CameraIntrinsics, cfg, ops: Morphology):
    """The part of ``obj`` (h, w) bool that sticks out farthest from the image border ``edge``
    (h, w) bool and from the object's parts wider than a hand (discs of more than
    ``max_hand_radius_m``): ``(crop (h, w) bool, base_m, tip (3,),
    sticks_out)``, or why there is none.

    How far a pixel sticks out is its distance (3D) beyond the nearest border pixel or wide
    disc; the tip sticks out farthest, and the candidate is the pixels within ``hand_length_m +
    forearm_keep_m`` of it that stick out no more than that less. Nothing sticks out
    ``min_protrusion_m``: a wall, a table or a body. ``base_m``: the extent (m) of the
    candidate's pixels within 2 cm of the border or a wide disc; ``sticks_out`` (m) how far the
    tip does (0 where the candidate is cut at both ends)."""
    rows, cols = np.nonzero(obj)
    points = _points(rows, cols, depth, window, camera)
    radius = _radius_map(obj, depth, camera, ops)[rows, cols]
    wide = radius > cfg.max_hand_radius_m
    border = edge[rows, cols]
    pick_wide = np.flatnonzero(wide)[_grid_pick(rows[wide], cols[wide], 300)]
    pick_border = np.flatnonzero(border)[_grid_pick(rows[border], cols[border], 150)]
    centres = points[np.concatenate([pick_wide, pick_border])]
    radii = np.concatenate([radius[pick_wide], np.zeros(len(pick_border))])
    length = cfg.hand_length_m + cfg.forearm_keep_m
    step = max(1, len(points) // 5000)  # the tip from a sample of the object
    out = distance_beyond(points[::step], centres, radii)
    tip = points[::step][int(np.argmax(out))]
    sticks_out = float(out.max())
    if sticks_out < cfg.min_protrusion_m:
        return TOO_WIDE if wide.any() else "too small"
    near_tip = np.sum((points - tip) ** 2, axis=1) <= length**2
    out = distance_beyond(points[near_tip], centres, radii)
    keep = np.flatnonzero(near_tip)[out >= sticks_out - length]
    crop = np.zeros_like(obj)
    crop[rows[keep], cols[keep]] = True
    kept = out >= sticks_out - length
    # the base: where the candidate meets the border or a wide part, or is cut off from the
    # rest of the object (at the length kept)
    cut = np.sum((points[keep] - tip) ** 2, axis=1) >= (length - 0.015) ** 2
    base = points[keep][(out[kept] < 0.02) | cut]
    base_m = float(np.linalg.norm(base.max(axis=0) - base.min(axis=0))) if len(base) else 0.0
    if base_m > cfg.max_base_m:
        if len(pick_wide) and len(pick_border):
            # based on a wide part and on the border, far apart: no free end, a limb between a
            # body and the image border (an arm hanging down), not a hand
            points_kept, n_wide = points[keep], len(pick_wide)
            on_wide = distance_beyond(points_kept, centres[:n_wide], radii[:n_wide]) < 0.02
            on_border = distance_beyond(points_kept, centres[n_wide:], radii[n_wide:]) < 0.02
            if on_wide.any() and on_border.any():
                return NO_FREE_END
        # cut at both ends (a hand partly outside the image, its arm leaving through another
        # border): the tip found is the middle of the arm; the hand is the end nearer the
        # camera (a hand is held towards it, the arm goes back)
        tip = points[int(np.argmin(np.where(radius > 0, points[:, 2], np.inf)))]
        near_tip = np.sum((points - tip) ** 2, axis=1) <= length**2
        crop = np.zeros_like(obj)
        crop[rows[near_tip], cols[near_tip]] = True
        sticks_out = 0.0
    return crop, base_m, tip, sticks_out


def _box_extent_m(stats: np.ndarray, camera: CameraIntrinsics) -> float:
    """An upper bound (m) of the 3D extent of the pixels of :func:`regions` rows ``stats``: the
    diagonal of the box that holds every point back-projected from their pixel boxes and depth
    ranges."""
    z = np.array([stats[:, NEAR].min(), stats[:, FAR].max()])
    x = (np.array([stats[:, U0].min(), stats[:, U1].max()]) - camera.cx) / camera.fx
    y = (np.array([stats[:, V0].min(), stats[:, V1].max()]) - camera.cy) / camera.fy
    xs, ys = np.outer(x, z), np.outer(y, z)  # (the extremes lie at the corners: x z is bilinear)
    return float(np.linalg.norm([np.ptp(xs), np.ptp(ys), z[1] - z[0]]))


def _grid_pick(rows: np.ndarray, cols: np.ndarray, at_most: int, stride: bool = False):
    """Indices of at most about ``at_most`` of the pixels ``rows, cols``, spread on a grid of
    every s-th pixel of every s-th row (and s, with ``stride``)."""
    if len(rows) <= at_most:
        return (np.arange(len(rows)), 1) if stride else np.arange(len(rows))
    s = int(np.ceil(np.sqrt(len(rows) / at_most)))
    pick = np.flatnonzero((rows % s == 0) & (cols % s == 0))
    return (pick, s) if stride else pick


def _radius_map(mask: np.ndarray, depth: np.ndarray, camera: CameraIntrinsics, ops: Morphology) -> np.ndarray:
    """Each pixel's inscribed radius (m) in ``mask`` (h, w) bool (holes filled first)."""
    edt = ops.distance_transform(ops.fill_holes(np.pad(mask, 1)))[1:-1, 1:-1]
    return np.where(mask, edt * depth / camera.fx, 0.0)


def _points(rows, cols, depth, window, camera: CameraIntrinsics) -> np.ndarray:
    """The 3D points (n, 3) of crop pixels ``rows, cols`` of ``depth`` at ``window``."""
    z = depth[rows, cols]
    v, u = rows + window[0].start, cols + window[1].start
    return np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z], axis=1)


def _image_border(crop_shape, window, shape, width: int = 3) -> np.ndarray:
    """(h, w) bool: the crop's pixels within ``width`` pixels of the image's border (the pieces
    are eroded: their outermost pixels are one in from it, or two beside a dropout)."""
    v = np.arange(window[0].start, window[0].start + crop_shape[0])
    u = np.arange(window[1].start, window[1].start + crop_shape[1])
    rows = (v < width) | (v >= shape[0] - width)
    cols = (u < width) | (u >= shape[1] - width)
    return rows[:, None] | cols[None, :]


def nearby_pieces(region: HandRegion, depth: np.ndarray, camera: CameraIntrinsics, centre_m, reach_m: float, cfg):
    """Pieces (H, W) bool of other objects in the hand's depth range whose centre lies within
    ``reach_m`` of the palm ``centre_m`` (3,): a fingertip cut off by a depth gap. Only
    finger-sized pieces: ``min_fingertip_area_m2`` to ``max_fingertip_area_m2`` in area and no
    more than a finger's length (10 cm) across (not a strip of the table the hand is over)."""
    stats, labels = region.stats, region.labels
    out = np.zeros(labels.shape, dtype=bool)
    top = region.far_m
    sized = (stats[:, AREA] >= cfg.min_fingertip_area_m2) & (stats[:, AREA] <= cfg.max_fingertip_area_m2)
    for k in np.flatnonzero(~region.own & sized):
        if k == 0 or stats[k, NEAR] > top:
            continue
        z = 0.5 * (stats[k, NEAR] + stats[k, FAR])
        u, v = 0.5 * (stats[k, U0] + stats[k, U1]), 0.5 * (stats[k, V0] + stats[k, V1])
        point = np.array([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z])
        across = np.hypot((stats[k, U1] - stats[k, U0]) / camera.fx, (stats[k, V1] - stats[k, V0]) / camera.fy)
        if np.hypot(across * z, stats[k, FAR] - stats[k, NEAR]) > _FINGER_M:
            continue
        if np.linalg.norm(point - centre_m) <= reach_m:
            window = _box(stats[k : k + 1], labels.shape, 0)
            out[window] |= (labels[window] == k) & (depth[window] <= top)
    return out


def _box(stats: np.ndarray, shape: tuple[int, int], margin: int):
    """The slice of the bounding box of rows of :func:`regions` stats, widened by ``margin``."""
    v0, v1 = int(stats[:, V0].min()) - margin, int(stats[:, V1].max()) + margin + 1
    u0, u1 = int(stats[:, U0].min()) - margin, int(stats[:, U1].max()) + margin + 1
    return np.s_[max(v0, 0) : min(v1, shape[0]), max(u0, 0) : min(u1, shape[1])]


def _inscribed_radius_m(mask: np.ndarray, depth: np.ndarray, camera: CameraIntrinsics, ops: Morphology) -> float:
    """Radius (m) of the widest disc in ``mask`` (holes, sensor dropouts, filled first)."""
    return float(np.max(_radius_map(mask, depth, camera, ops), initial=0.0))
