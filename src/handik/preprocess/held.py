"""An object held in the hand, found by the shape of its surface, and the hand without it.

A held ball, bottle or mug touches the hand: depth alone does not split them (no depth jump
where the fingers lie on it, where it rests in the palm), and the hand's object is then the
hand, the object and the arm. Where the object hides the palm, what is left of the hand is
fingers on the object and a wrist below it, and the candidate logic, looking for the widest
place, takes the object for the palm.

The object's visible surface is a primitive, a sphere or a cylinder, that the hand is not
(fingers are thinner than ``min_radius_m``, a palm is flat, the back of a fist is ridged by
its fingers). :func:`held_object` fits one to a candidate's points by RANSAC with normals
(two points and their normals give a sphere or a cylinder), refines the best by least
squares, and accepts it only if it explains a large, smooth and curved patch
(:class:`HeldConfig`). Everything inside the primitive's solid (a capsule: the fitted
cylinder between the extremes of its inliers along the axis, with rounded ends, so also the
end of a capsule-shaped object; for a flat end, the end's disc lies inside too) is the object.

The hand is then the rest of the candidate near the object (the hand grips it): an arm going
on beyond it is the part more than ``grip_reach_m`` from the object on the arm's side (the
side of the candidate's far pixels); fingers beyond the object, on the other side, stay where
they meet the hand or the object that hides the rest of them (not a mug's handle beside it). A
cylinder the hand goes on from beyond its end, along its axis, is no held object but the
forearm (a cylinder too; a power grasp holds an object across the hand), and so is one that
goes on where the candidate was cut from the rest of its object or by the image border
(:func:`handik.preprocess.candidates.choose_hand` looks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage as ndi

from handik.preprocess.morphology import dilate
from handik.sensor.camera import CameraIntrinsics


@dataclass(frozen=True)
class HeldConfig:
    """Settings of :func:`fit_held`, :func:`seen_through` and :func:`grip` (metres; angles as
    cosines).

    The primitive: ``min_radius_m``, ``max_radius_m``, the radii of spheres and cylinders held
    in one hand (a finger is thinner; a ball larger than a football is not gripped).
    ``fit_m``: a point on its surface lies within this of it (sensor noise, the object's own
    roundness), ``normal_cos``: its measured normal within this cosine of the surface's (37
    degrees: normals from neighbouring pixels are noisy). ``hypotheses``: RANSAC pairs;
    ``sample``: at most this many of the candidate's pixels fitted; ``tries``: at most this
    many primitives, each explaining other points than the ones before, handed on in turn.

    What makes it an object: ``min_area_m2``, at least this much of its surface seen (a
    smaller object hides little of the hand); ``min_spread_cos``, its normals turn (the 80th
    percentile of their angles from their mean at least 25 degrees: a palm or a wall is also
    explained by a large sphere, with normals that hardly turn); ``min_sphere_aspect``, a
    sphere's normals turn both ways (the lesser of their two spreads at least this share of
    the greater: a sphere laid along a band of a forearm turns one way);
    ``max_seen_inside``, at most this share of the points in or on the solid lie more than
    ``inside_m`` inside it (a camera sees no point inside a solid); ``min_smooth``, at least
    this share of the points within ``smooth_band_m`` of the surface lie on it (an object's
    surface ends abruptly where fingers lie on it; the back of a fist, nearly a sphere, is
    ridged by its fingers, and a palm that bends near a cylinder leaves it slowly);
    ``max_seen_through``, at most this share of the rays through the middle of the solid (all
    but its outer ``rim`` of the radius, which a sensor loses at grazing angles) see nothing
    or something behind it (a sphere fitted to part of a hand reaches beyond the hand).

    The hand around it: what lies within the solid or ``inside_m`` outside it is the object;
    ``grip_reach_m``, on the arm's side the hand ends this far from the object (the wrist is
    about 5-6 cm from a gripped object's surface, the palm touching it, and then about
    ``forearm_keep_m`` of the forearm, as the model has a stub); ``max_beyond_ends``, a
    cylinder with more than this share of the hand near it beyond its ends along its axis is
    the forearm, the hand going on from it.

    A limb or the hand itself, no object (:func:`limb_or_hand`): ``max_hand_offset``, the hand
    grips a cylinder from its side, so the centre of the hand near it (area-weighted) lies
    along its axis within this share of its half-length (and radius) from its middle; toward
    or beyond an end the cylinder (longer than it is wide) is the forearm the hand goes on from
    (a forearm's cylinder reaches into the palm, so the fingers are not all beyond its end).
    ``max_level_piece_m2``: a piece of the hand the object cuts off larger than this (about
    two finger segments) must lie over it (a finger on it: in its silhouette's core more than
    ``over_m`` in front of its surface, a finger's thickness) or meet it with a step (where it
    meets the object in the image, more than ``over_m`` off its surface: the object hides
    where the piece joins the hand); a piece level with it where they meet, the hand's surface
    going on from it, means the primitive was part of the hand (the palm with the fingers
    above it, the thumb and the wrist beside). And :func:`grip` keeps the hand only where most
    of it lies within ``grip_reach_m`` of the object (a limb's round end has the arm within
    reach and the hand beyond, at the arm's other end).

    A piece of the hand apart from its largest in the image (:func:`_joined`) meets the object
    within ``meet_px`` pixels (the eroded rims and the far sides of depth jumps lie between
    them), and not floating more than ``over_m`` in front of it all round: what is seen of a
    finger ends where something hides the rest of it. Or it meets a piece already kept, within
    ``meet_px`` in the image and ``meet_m`` in depth: a finger lies on the hand at most its
    thickness (about 2 cm) in front of it, a mug's handle stands 3-5 cm off the fingers that
    lie on the mug (docs/recovery.md).
    """

    min_radius_m: float = 0.025
    max_radius_m: float = 0.12
    fit_m: float = 0.003
    normal_cos: float = 0.8
    min_area_m2: float = 12e-4
    min_spread_cos: float = 0.906
    inside_m: float = 0.006
    grip_reach_m: float = 0.085
    max_beyond_ends: float = 0.5
    hypotheses: int = 48
    sample: int = 300
    tries: int = 3
    max_seen_inside: float = 0.1
    min_smooth: float = 0.6
    smooth_band_m: float = 0.01
    min_sphere_aspect: float = 0.35
    rim: float = 0.2
    max_seen_through: float = 0.15
    max_hand_offset: float = 0.5
    max_level_piece_m2: float = 5e-4
    over_m: float = 0.01
    meet_px: int = 8
    meet_m: float = 0.03


@dataclass(frozen=True)
class Primitive:
    """A held object's shape: ``kind`` "sphere" (``centre`` (3,), ``radius`` m) or "cylinder"
    (its axis from ``start`` to ``end`` (3,), the extremes of the surface seen along it, with
    rounded ends; ``centre`` its middle, ``axis`` (3,) unit), camera frame (m)."""

    kind: str
    centre: np.ndarray
    radius: float
    axis: np.ndarray | None = None
    start: np.ndarray | None = None
    end: np.ndarray | None = None

    def distance(self, points: np.ndarray) -> np.ndarray:
        """How far (m) each of ``points`` (n, 3) lies outside the solid (negative inside)."""
        return np.sqrt(np.sum(self._offsets(points) ** 2, axis=1)) - self.radius

    def flat_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distances (n,) of ``points`` (n, 3) to the solid with flat ends (positive
        outside, m): a sphere as :meth:`distance`, a cylinder cut square at ``start`` and
        ``end``, exactly (a rectangle in each point's plane through the axis). Where fingers
        lie on a held cylinder's end (a thumb on a bottle's top) this is the solid they lie
        on; the rounded ends of :meth:`distance` would reach a radius beyond it."""
        if self.kind == "sphere" or self.start is None:
            return self.distance(points)
        length = float(np.linalg.norm(self.end - self.start))
        q = points - self.start
        along = q @ self.axis
        across = np.sqrt(np.maximum(np.sum(q * q, axis=1) - along**2, 0.0)) - self.radius
        beyond = np.maximum(-along, along - length)  # (how far past the nearer end, negative between them)
        outside = np.sqrt(np.maximum(across, 0.0) ** 2 + np.maximum(beyond, 0.0) ** 2)
        return np.where((across > 0) | (beyond > 0), outside, np.maximum(across, beyond))

    def capsule(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(start (3,), end (3,), radius)``: the solid as a capsule the hand is kept out of
        (the IK's collision term): a sphere's centre twice; a cylinder's axis shortened by up to
        its radius at each end (not past its middle), so that the rounded ends stay within the
        flat ones where the cylinder is longer than it is wide (a short wide one, such as a mug
        seen only in part, is then a ball at its middle: it has been seen too little to say
        where it ends)."""
        if self.kind == "sphere" or self.start is None:
            return self.centre.copy(), self.centre.copy(), float(self.radius)
        half = 0.5 * float(np.linalg.norm(self.end - self.start))
        inset = min(self.radius, half)
        return self.start + self.axis * inset, self.end - self.axis * inset, float(self.radius)

    def surface(self, points: np.ndarray):
        """Signed distances (n,) of ``points`` (n, 3) to the surface (positive outside) and the
        outward unit normals (n, 3) there (an unbounded cylinder without ``start``)."""
        q = self._offsets(points)
        length = np.linalg.norm(q, axis=1)
        return length - self.radius, q / np.maximum(length, 1e-12)[:, None]

    def _offsets(self, points: np.ndarray) -> np.ndarray:
        """(n, 3): each of ``points`` (n, 3) less its nearest point on the axis (or the centre)."""
        if self.kind == "sphere":
            nearest = self.centre[None]
        elif self.start is None:
            nearest = self.centre + np.outer((points - self.centre) @ self.axis, self.axis)
        else:
            ab = self.end - self.start
            t = np.clip((points - self.start) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
            nearest = self.start + np.outer(t, ab)
        return points - nearest


@dataclass(frozen=True)
class HeldObject:
    """The hand around a held object: the ``hand`` (h, w) bool (without the object, and
    without the arm beyond it), the object's pixels ``object`` (h, w) bool, its ``primitive``
    and the hand's ``palm_px`` (v, u), its pixel nearest the object's centre (the palm grips
    the object); crop pixels."""

    hand: np.ndarray
    object: np.ndarray
    primitive: Primitive
    palm_px: tuple[int, int]


def crop_points(mask, depth, origin, camera: CameraIntrinsics):
    """The pixels ``rows, cols`` (n,) of ``mask`` (h, w) bool, a crop at ``origin`` (v, u) of
    the image, and their points (n, 3) (camera frame, m) from ``depth`` (h, w) m."""
    rows, cols = np.nonzero(mask)
    z = depth[rows, cols]
    u, v = cols + origin[1], rows + origin[0]
    return rows, cols, np.stack([(u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z], axis=1)


def fit_held(crop, depth, origin, camera: CameraIntrinsics, cfg: HeldConfig, image, seed: int = 0) -> list[Primitive]:
    """The primitives that could be an object held in the candidate ``crop`` (h, w) bool,
    best first (at most ``tries``, each explaining mostly other points than the ones before:
    the forearm is a cylinder too, and :func:`grip` tells it from a held object). ``depth``
    (h, w) m is the crop of the ``image``'s depths (H, W) m at ``origin`` (v, u); the fit is
    seeded by ``seed``."""
    rows, cols, points = crop_points(crop, depth, origin, camera)
    if len(rows) < 40:
        return []
    rng = np.random.default_rng(seed)
    pick = (
        np.arange(len(rows)) if len(rows) <= cfg.sample else np.sort(rng.choice(len(rows), cfg.sample, replace=False))
    )
    normals, ok = pixel_normals(crop, depth, rows[pick], cols[pick], points[pick], origin, camera)
    sample, p, normals = points[pick], points[pick[ok]], normals[ok]
    if len(p) < 20:
        return []
    # (the sample is uniform over the candidate's pixels: each stands for len(rows) / len(pick);
    # the area on a surface from all of it, normals or not: they are missing at its rims)
    scale = len(rows) / len(pick) / (camera.fx * camera.fy)
    # the best hypotheses as solids (a cylinder with the extent its points give it, rounded
    # ends: a capsule-shaped object is explained whole), best first by the points on them
    hypotheses = _ransac(p, normals, cfg, rng)
    spheres = [(centre, radius) for kind, centre, _, radius in hypotheses if kind == "sphere"]
    solids = [
        _solid(kind, centre, axis, radius, p, normals, cfg)
        for kind, centre, axis, radius in hypotheses[: 3 * cfg.tries]
    ]
    solids = [(int(x[1].sum()), i, *x) for i, x in enumerate(solids) if x is not None]
    solids.sort(key=lambda x: (-x[0], x[1]))
    found, taken = [], np.zeros(len(p), dtype=bool)
    for _, _, primitive, on in solids:
        if on.sum() < 20 or (on & taken).sum() > 0.5 * on.sum():
            continue  # (mostly what an earlier one found explained)
        # refined by least squares on its inliers, where that explains more of them
        refit = _refit(primitive, p[on], normals[on], p, normals, cfg)
        if refit is not None and refit[1].sum() >= on.sum():
            primitive, on = refit
        primitive, on = _elongated(primitive, on, spheres, p, normals, cfg)
        seen = np.abs(primitive.distance(sample)) <= cfg.fit_m
        if on.sum() < 20 or float(np.sum(sample[seen, 2] ** 2)) * scale < cfg.min_area_m2:
            continue
        mean = normals[on].mean(axis=0)
        mean /= max(float(np.linalg.norm(mean)), 1e-12)
        if np.quantile(normals[on] @ mean, 0.2) > cfg.min_spread_cos:
            continue  # (hardly curved: a palm, a wall)
        if primitive.kind == "sphere":
            # and a sphere's turn both ways (a sphere laid along a band of a forearm, a
            # cylinder, has its normals turn one way only)
            spread = np.linalg.eigvalsh(np.cov(normals[on].T))
            if spread[1] < cfg.min_sphere_aspect * spread[2]:
                continue
        # a camera sees no point inside a solid object: a sphere laid over the back of a fist
        # has its knuckles' valleys and the gaps between the fingers inside it
        gap = primitive.distance(p)
        if np.sum(gap < -cfg.inside_m) > cfg.max_seen_inside * np.sum(gap <= cfg.inside_m):
            continue
        # and its surface is smooth: of the points near it most lie on it (the back of a fist,
        # nearly a sphere, is ridged by its fingers; a palm leaves a cylinder slowly)
        if on.sum() < cfg.min_smooth * np.sum(np.abs(gap) <= cfg.smooth_band_m):
            continue
        if seen_through(primitive, image, camera, cfg) > cfg.max_seen_through:
            continue  # (no solid object: the camera sees what lies behind it)
        found.append(primitive)
        taken |= on
        if len(found) == cfg.tries:
            break
    return found


def _elongated(primitive: Primitive, on, spheres, p, normals, cfg: HeldConfig):
    """``(primitive, on)``: a sphere drawn out into a capsule where that explains more of the
    points ``p`` (m, 3) (normals ``normals``) than it did (``on`` (m,) bool): the segment to
    the centre of another of the ``spheres`` ``(centre, radius)`` of about its radius within
    one and a half radii of it (the other end of a capsule-shaped object: pairs of points
    rarely land on its short middle, which a cylinder needs), the radius refitted."""
    if primitive.kind != "sphere":
        return primitive, on
    r, c = primitive.radius, primitive.centre
    best, best_on = primitive, on
    if not spheres:
        return primitive, on
    centres, radii = np.array([x[0] for x in spheres]), np.array([x[1] for x in spheres])
    lengths = np.linalg.norm(centres - c, axis=1)
    other = (np.abs(radii - r) <= 0.15 * r) & (lengths > 2 * cfg.fit_m) & (lengths <= 1.5 * r)
    for k in np.flatnonzero(other)[:8]:
        centre, radius, length = centres[k], radii[k], lengths[k]
        axis = (centre - c) / length
        capsule = Primitive("cylinder", 0.5 * (c + centre), 0.5 * (r + radius), axis, c, centre)
        more = _on(capsule, p, normals, cfg)
        if more.sum() > best_on.sum():
            best, best_on = capsule, more
    if best is not primitive:
        refit = _refit(best, p[best_on], normals[best_on], p, normals, cfg)
        if refit is not None and refit[1].sum() > best_on.sum():
            best, best_on = refit
    return best, best_on


def _solid(kind, centre, axis, radius, p, normals, cfg: HeldConfig):
    """``(primitive, on (m,) bool)``: the solid of a sphere, or of a cylinder between the
    extremes along its axis of the points ``p`` (m, 3) on it (with ``normals`` (m, 3)), and
    the points on its surface; None (a cylinder with too few points on it)."""
    if kind == "sphere":
        primitive = Primitive(kind, centre, radius)
        return primitive, _on(primitive, p, normals, cfg)
    band = _on(Primitive(kind, centre, radius, axis), p, normals, cfg)  # (the infinite cylinder)
    if band.sum() < 3:
        return None
    t = (p[band] - centre) @ axis
    start, end = centre + axis * t.min(), centre + axis * t.max()
    primitive = Primitive(kind, 0.5 * (start + end), radius, axis, start, end)
    return primitive, _on(primitive, p, normals, cfg)


def _refit(primitive, on_p, on_n, p, normals, cfg: HeldConfig):
    """The primitive refitted by least squares to its points ``on_p`` (k, 3) (normals
    ``on_n``), as :func:`_solid` on all ``p``; None where that fails or leaves the radii."""
    if primitive.kind == "sphere":
        refit = _refit_sphere(on_p)
        if refit is None or not cfg.min_radius_m <= refit[1] <= cfg.max_radius_m:
            return None
        return _solid("sphere", refit[0], None, refit[1], p, normals, cfg)
    t = (on_p - primitive.start) @ primitive.axis
    band = (t >= 0) & (t <= float(np.linalg.norm(primitive.end - primitive.start)))  # (not the rounded ends)
    refit = _refit_cylinder(on_p[band], on_n[band], primitive.axis)
    if refit is None or not cfg.min_radius_m <= refit[2] <= cfg.max_radius_m:
        return None
    return _solid("cylinder", *refit, p, normals, cfg)


def seen_through(primitive: Primitive, depth, camera: CameraIntrinsics, cfg: HeldConfig) -> float:
    """The share (0..1) of the pixels whose rays pass through the middle of the primitive's
    solid (nearer its axis or centre than ``1 - rim`` of its radius: not the grazing rim a
    sensor loses) where the image ``depth`` (H, W) m saw through it: nothing measured, or a
    surface more than ``inside_m`` behind its front. A solid object hides what lies behind it;
    a sphere or cylinder fitted to part of a hand (the back of a fist) reaches beyond the hand,
    where the camera sees the scene behind it. On a grid of about ``sample`` pixels."""
    H, W = depth.shape
    r = primitive.radius
    ends = [primitive.centre] if primitive.kind == "sphere" else [primitive.start, primitive.end]
    z = np.array([max(float(e[2]) - r, 1e-3) for e in ends])
    u = np.array([camera.cx + camera.fx * e[0] / e[2] for e in ends])
    v = np.array([camera.cy + camera.fy * e[1] / e[2] for e in ends])
    reach = camera.fx * r / z.min()
    u0, u1 = int(max(u.min() - reach, 0)), int(min(u.max() + reach + 1, W))
    v0, v1 = int(max(v.min() - reach, 0)), int(min(v.max() + reach + 1, H))
    if u1 <= u0 or v1 <= v0:
        return 1.0
    step = max(1, int(np.sqrt((u1 - u0) * (v1 - v0) / cfg.sample)))
    vv, uu = np.mgrid[v0:v1:step, u0:u1:step]
    rays = np.stack([(uu.ravel() - camera.cx) / camera.fx, (vv.ravel() - camera.cy) / camera.fy,
                     np.ones(uu.size)], axis=1)  # fmt: skip
    front = _front_depth(primitive, rays, (1.0 - cfg.rim) * r)
    through = np.isfinite(front)
    if not through.any():
        return 1.0
    measured = depth[vv.ravel()[through], uu.ravel()[through]]
    behind = (measured <= 0) | (measured > front[through] + cfg.inside_m)
    return float(behind.mean())


def _front_depth(primitive: Primitive, rays, core: float) -> np.ndarray:
    """Depth (n,) at which each ray (n, 3) from the camera meets the primitive's surface where
    it passes within ``core`` of its centre, or of its axis between the segment's ends (inf
    elsewhere; a cylinder's rounded ends are not looked at: a real one's may be flat)."""
    unit = rays / np.linalg.norm(rays, axis=1)[:, None]
    r = primitive.radius
    if primitive.kind == "sphere":
        c = primitive.centre
        tc = unit @ c
        d2 = float(c @ c) - tc * tc
        t = tc - np.sqrt(np.maximum(r * r - d2, 0.0))
        return np.where(d2 <= core * core, t * unit[:, 2], np.inf)
    a, w = primitive.start, primitive.axis
    length = float(np.linalg.norm(primitive.end - a))
    # the closest approach of the ray t u and the axis line a + s w
    uw = unit @ w
    denom = np.maximum(1.0 - uw * uw, 1e-9)
    au, aw = unit @ a, float(a @ w)
    t_near = (au - uw * aw) / denom
    s_near = (uw * au - aw) / denom
    gap = np.linalg.norm(unit * t_near[:, None] - (a + np.outer(s_near, w)), axis=1)
    # the entry into the cylinder of radius r: |t u_perp - a_perp| = r
    up = unit - np.outer(uw, w)
    ap = a - aw * w
    A = np.maximum(np.sum(up * up, axis=1), 1e-12)
    B = up @ ap
    C = float(ap @ ap) - r * r
    t = (B - np.sqrt(np.maximum(B * B - A * C, 0.0))) / A
    inside = (gap <= core) & (s_near >= 0) & (s_near <= length)
    return np.where(inside, t * unit[:, 2], np.inf)


def grip(mask, extra, depth, origin, camera: CameraIntrinsics, primitive: Primitive, cfg: HeldConfig, label,
         goes_on=None, measured=None):  # fmt: skip
    """The hand around the held ``primitive``: a :class:`HeldObject`, or None (a cylinder
    along the limb: the forearm itself; nothing left).

    ``mask`` (h, w) bool is the candidate the object was found in, ``extra`` (h, w) bool
    pixels of other pieces beside it (the wrist behind an object that hides the palm, split
    from it by a depth jump): of those only what lies within ``grip_reach_m`` of the object
    is hand. ``depth`` (h, w) m, the crop at ``origin`` (v, u); ``label`` labels a mask's
    8-connected components (:attr:`~handik.preprocess.morphology.Morphology.label`);
    ``goes_on`` (h, w) bool, optional: where the candidate goes on (the image border, the rest
    of its object: where its arm leaves); ``measured``, optional: ``(rows, cols, points, gap)``
    of :func:`crop_points` of ``mask | extra`` and the primitive's distances to them, where the
    caller has them."""
    if measured is None:
        rows, cols, points = crop_points(mask | extra, depth, origin, camera)
        measured = rows, cols, points, primitive.distance(points)
    rows, cols, points, gap = measured
    added = extra[rows, cols] & ~mask[rows, cols]
    inside = gap <= cfg.inside_m
    rest = np.flatnonzero(~inside & (~added | (gap <= cfg.grip_reach_m)))
    if len(rest) == 0 or not inside.any():
        return None
    # the hand: near the object; an arm goes on beyond it, away from it
    far = gap[rest] > cfg.grip_reach_m
    centre = primitive.centre
    # a cylinder the rest of the hand goes on from along its axis, beyond its end, is the
    # forearm (a power grasp holds an object across the hand: the hand lies beside it)
    if primitive.kind == "cylinder":
        t = (points[rest[~far]] - primitive.start) @ primitive.axis
        length = float(np.linalg.norm(primitive.end - primitive.start))
        beyond = (t < -primitive.radius) | (t > length + primitive.radius)
        if len(t) and beyond.mean() > cfg.max_beyond_ends:
            return None
    if limb_or_hand(primitive, mask, rows, cols, points, ~added, gap, camera, cfg, label):
        return None
    if far.any():
        # beyond the grip's reach: the arm is the largest piece there that goes on where the
        # candidate does (``goes_on``; without it, the largest); fingers beyond the object stay
        beyond = np.zeros_like(mask)
        beyond[rows[rest[far]], cols[rest[far]]] = True
        pieces, n = label(beyond)
        piece = pieces[rows[rest], cols[rest]]
        size = np.bincount(piece[far], minlength=n + 1)
        size[0] = 0
        if goes_on is not None:  # (the arm is a piece that goes on where the candidate does)
            going = np.zeros(n + 1, dtype=bool)
            going[piece[far & goes_on[rows[rest], cols[rest]]]] = True
            size = np.where(going, size, 0)  # (none: the candidate was cut before the arm)
        if size.any():
            rest = rest[piece != int(np.argmax(size))]
    rest = rest[_joined(rest, rows, cols, points, inside, mask.shape, goes_on, cfg, label)]
    if len(rest) == 0:
        return None
    # the hand grips the object: most of what is kept lies within the grip's reach of it (a
    # limb's round end has the arm within reach and the hand far beyond, at the arm's other end)
    area = points[rest, 2] ** 2
    if float(area[gap[rest] > cfg.grip_reach_m].sum()) > float(area[gap[rest] <= cfg.grip_reach_m].sum()):
        return None
    hand, obj = np.zeros_like(mask), np.zeros_like(mask)
    hand[rows[rest], cols[rest]] = True
    obj[rows[inside], cols[inside]] = True
    nearest = rest[int(np.argmin(np.linalg.norm(points[rest] - centre, axis=1)))]
    return HeldObject(hand, obj, primitive, (int(rows[nearest]), int(cols[nearest])))


def _joined(rest, rows, cols, points, inside, shape, goes_on, cfg: HeldConfig, label) -> np.ndarray:
    """(len(rest),) bool: which of the hand's pixels ``rest`` (indices into ``rows, cols``
    (n,), ``points`` (n, 3) m) are joined to the hand: its largest piece in the image, and
    every other piece that meets a joined one or ends where something hides the rest of it.

    What is seen of a finger is joined to the hand in the image, or ends where something hides
    the rest of it: the object in front of it (a fingertip beyond the object, the finger
    behind it), the object's rim where it curls behind, the image border (``goes_on``, (h, w)
    bool, optional). A piece that does not meet the hand or the object's pixels (``inside``
    (n,) bool) in the image, or meets the object only floating more than ``over_m`` in front
    of it all round, is something else near the object (a mug's handle, a thing lying on it).
    "Meets" is within ``meet_px`` pixels, and for two pieces of the hand within ``meet_m`` in
    depth too (a handle turned towards the camera meets a finger on the mug in the image)."""
    hand = np.zeros(shape, dtype=bool)
    hand[rows[rest], cols[rest]] = True
    pieces, n = label(hand)
    if n < 2:
        return np.ones(len(rest), dtype=bool)
    piece = pieces[rows[rest], cols[rest]]
    size = np.bincount(piece, weights=points[rest, 2] ** 2, minlength=n + 1)
    size[0] = 0.0
    z_hand = np.full(shape, np.inf)
    z_hand[rows[rest], cols[rest]] = points[rest, 2]
    z_object = np.full(shape, np.nan)
    z_object[rows[inside], cols[inside]] = points[inside, 2]
    reach = cfg.meet_px
    joined = np.zeros(n + 1, dtype=bool)
    joined[int(np.argmax(size))] = True
    rings, ranges = {}, {}

    def depth_range(k):
        """The nearest and farthest of piece ``k``'s depths within reach of each pixel of its
        box (inf and -inf where none), computed once."""
        if k not in ranges:
            box, _ = rings[k]
            ranges[k] = _depth_range(pieces[box] == k, z_hand[box], reach)
        return ranges[k]

    for k, box in enumerate(ndi.find_objects(pieces), start=1):
        box = tuple(slice(max(b.start - reach, 0), b.stop + reach) for b in box)  # (the piece and its ring)
        own = pieces[box] == k
        ring = dilate(own, reach) & ~own
        rings[k] = box, ring
        if joined[k] or (goes_on is not None and (ring & goes_on[box]).any()):
            joined[k] = True  # (the largest; or it goes on out of the view)
            continue
        at = ring & np.isfinite(z_object[box])
        if at.any():
            # the nearest of the piece's depths within reach of each of those object pixels:
            # the object hides the rest of it, or it meets the object's surface
            near = depth_range(k)[0][at]
            joined[k] = bool(np.any(near >= z_object[box][at] - cfg.over_m))
    # and what meets a joined piece (a dropout or a finger's eroded rim between them, or a
    # finger lying on it: at most a finger's thickness in front) within meet_m in depth too;
    # a mug's handle stands off the fingers on the mug by its span
    grown = True
    while grown:
        grown = False
        at = joined[pieces]
        for k in np.flatnonzero(~joined[1:]) + 1:
            box, ring = rings[k]
            meet = ring & at[box]
            if not meet.any():
                continue
            # (a joined pixel there within meet_m of the range of the piece's depths near it)
            nearest, farthest = (x[meet] for x in depth_range(k))
            there = z_hand[box][meet]
            if np.any((there >= nearest - cfg.meet_m) & (there <= farthest + cfg.meet_m)):
                joined[k] = grown = True
    return joined[piece]


def _depth_range(own: np.ndarray, z: np.ndarray, reach: int) -> tuple[np.ndarray, np.ndarray]:
    """``(nearest, farthest)`` (h, w) m: the least and the greatest depth ``z`` (h, w) m of the
    piece ``own`` (h, w) bool within ``reach`` pixels (both directions) of each pixel; inf and
    -inf where the piece is not within reach."""
    size = 2 * reach + 1
    nearest = ndi.minimum_filter(np.where(own, z, np.inf), size=size, mode="constant", cval=np.inf)
    farthest = ndi.maximum_filter(np.where(own, z, -np.inf), size=size, mode="constant", cval=-np.inf)
    return nearest, farthest


def limb_or_hand(primitive: Primitive, mask, rows, cols, points, own, gap, camera: CameraIntrinsics, cfg: HeldConfig,
                 label) -> bool:  # fmt: skip
    """Whether the ``primitive`` is a limb or part of the hand, no held object (see
    :class:`HeldConfig`): the forearm's cylinder with the hand at its end, or a patch of the
    hand whose removal leaves a piece of the hand level with it.

    ``mask`` (h, w) bool is the candidate, ``rows, cols`` (n,) the pixels and ``points`` (n, 3)
    (camera frame, m) of it and the pieces beside it, ``own`` (n,) bool which are the
    candidate's, ``gap`` (n,) m their distances outside the solid; ``label`` labels a mask's
    8-connected components."""
    area = points[:, 2] ** 2 / (camera.fx * camera.fy)  # (m^2 each pixel shows, facing the camera)
    r = primitive.radius
    outside = gap > cfg.inside_m
    near = outside & (gap <= cfg.grip_reach_m)
    half = 0.0 if primitive.kind == "sphere" else 0.5 * float(np.linalg.norm(primitive.end - primitive.start))
    if half > r and near.any():
        # the hand grips a cylinder from its side: the centre of the hand near it lies near
        # its middle along the axis, not toward an end (the forearm, longer than it is wide,
        # the hand going on from it)
        t = (points[near] - primitive.centre) @ primitive.axis
        if abs(float(t @ area[near]) / float(area[near].sum())) > cfg.max_hand_offset * (half + r):
            return True
    # the pieces of the candidate that the object cuts off (from the largest piece of the part
    # of the candidate they were joined in): each lies over the object or meets it with a step
    # (the object hides where it joins the hand), not level with it
    rest = own & outside
    pieces = np.zeros(mask.shape, dtype=bool)
    pieces[rows[rest], cols[rest]] = True
    labels, n = label(pieces)
    if n < 2:
        return False
    piece = labels[rows[rest], cols[rest]]
    size = np.bincount(piece, weights=area[rest], minlength=n + 1)
    size[0] = 0.0
    parts, _ = label(mask)
    part = np.zeros(n + 1, dtype=np.int64)
    part[piece] = parts[rows[rest], cols[rest]]
    largest = np.zeros(part.max() + 1)
    np.maximum.at(largest, part, size)
    large = np.flatnonzero((size > cfg.max_level_piece_m2) & (size < largest[part]))
    if len(large) == 0:
        return False
    p = points[rest]
    front = _front_depth(primitive, p / p[:, 2:3], (1.0 - cfg.rim) * r)
    over = np.isfinite(front) & (p[:, 2] < front - cfg.over_m)
    # where a piece meets the object (within a few pixels of it in the image), a step off its
    # surface: the object hides where the piece joins (or the piece lies on it); the hand's own
    # surface going on from the primitive leaves it slowly, level with it
    inside = np.zeros(mask.shape, dtype=bool)
    inside[rows[~outside], cols[~outside]] = True
    junction = dilate(inside, 3)[rows[rest], cols[rest]]
    step = junction & (gap[rest] > cfg.over_m)
    w = area[rest]
    held_off = np.bincount(piece, weights=w * over, minlength=n + 1) >= 0.5 * size
    meets = np.bincount(piece, weights=w * junction, minlength=n + 1)
    held_off |= np.bincount(piece, weights=w * step, minlength=n + 1) >= 0.5 * meets
    return bool(np.any(~held_off[large]))


def _on(primitive: Primitive, p, normals, cfg: HeldConfig) -> np.ndarray:
    """(n,) bool: the points ``p`` (n, 3) on the primitive's surface, their normals agreeing."""
    distance, outward = primitive.surface(p)
    return (np.abs(distance) <= cfg.fit_m) & (np.einsum("ij,ij->i", outward, normals) >= cfg.normal_cos)


def pixel_normals(mask, depth, rows, cols, points, origin, camera: CameraIntrinsics, step: int = 2, jump_m=0.01):
    """Unit normals (n, 3) facing the camera at crop pixels ``rows, cols`` of ``mask`` (h, w)
    bool, from the points ``step`` pixels left, right, up and down (central differences;
    ``depth`` (h, w) m, the crop at ``origin`` (v, u) of the image), and where they are
    trusted (n,) bool: all four neighbours in ``mask`` and within ``jump_m`` of the pixel."""
    h, w = mask.shape
    z = depth[rows, cols]
    ok = np.ones(len(rows), dtype=bool)
    ends = []
    for dv, du in ((0, -step), (0, step), (-step, 0), (step, 0)):
        r, c = np.clip(rows + dv, 0, h - 1), np.clip(cols + du, 0, w - 1)
        zn = depth[r, c]
        ok &= mask[r, c] & (np.abs(zn - z) < jump_m) & (r == rows + dv) & (c == cols + du)
        u, v = c + origin[1], r + origin[0]
        ends.append(np.stack([(u - camera.cx) / camera.fx * zn, (v - camera.cy) / camera.fy * zn, zn], axis=1))
    normal = np.cross(ends[1] - ends[0], ends[3] - ends[2])
    norm = np.linalg.norm(normal, axis=1)
    ok &= norm > 0
    normal = normal / np.where(norm > 0, norm, 1.0)[:, None]
    flip = np.einsum("ij,ij->i", normal, points) > 0  # (facing the camera at the origin)
    normal[flip] *= -1
    return normal, ok


def _ransac(p, n, cfg: HeldConfig, rng):
    """Spheres and cylinders through pairs of ``p`` (m, 3) with normals ``n`` (m, 3) with
    radii in range, ``(kind, centre, axis or None, radius)``, the ones most points lie on first."""
    m = len(p)
    k = cfg.hypotheses
    first = rng.integers(0, m, size=k)
    # the second point 1.5 to 8 cm from the first (on the same object, and far enough for
    # the normals to turn)
    d = np.linalg.norm(p[first][:, None] - p[None], axis=2)
    near = (d >= 0.015) & (d <= 0.08)
    second = np.argmax(np.where(near, rng.random((k, m)), -1.0), axis=1)
    valid = near[np.arange(k), second]
    first, second = first[valid], second[valid]
    if len(first) == 0:
        return []
    hypotheses = _spheres(p[first], n[first], p[second], n[second]) + _cylinders(
        p[first], n[first], p[second], n[second]
    )
    out = []
    for kind, centres, axes, radii in hypotheses:
        fine = (radii >= cfg.min_radius_m) & (radii <= cfg.max_radius_m)
        if not fine.any():
            continue
        centres, radii = centres[fine], radii[fine]
        axes = axes[fine] if axes is not None else None
        q = p[None] - centres[:, None]  # (h, m, 3)
        if axes is not None:
            q = q - np.einsum("hm,hc->hmc", np.einsum("hmc,hc->hm", q, axes), axes)
        length = np.linalg.norm(q, axis=2)
        facing = np.einsum("hmc,mc->hm", q, n) >= cfg.normal_cos * length
        count = np.sum((np.abs(length - radii[:, None]) <= cfg.fit_m) & facing, axis=1)
        out += [
            (int(c), kind, centres[i], None if axes is None else axes[i], float(radii[i])) for i, c in enumerate(count)
        ]
    out.sort(key=lambda h: -h[0])
    return [h[1:] for h in out]


def _spheres(p1, n1, p2, n2):
    """Spheres through point pairs with their normals: the centre where the two normal lines
    (inwards) pass nearest each other, the radius the mean distance along them; a list of one
    ``(kind, centres (h, 3), None, radii (h,))`` (inconsistent pairs dropped)."""
    # p1 - t1 n1 ~ p2 - t2 n2: least squares in (t1, t2)
    b = p1 - p2
    a11, a12, a22 = np.sum(n1 * n1, 1), -np.sum(n1 * n2, 1), np.sum(n2 * n2, 1)
    r1, r2 = np.sum(n1 * b, 1), -np.sum(n2 * b, 1)
    det = a11 * a22 - a12 * a12
    fine = det > 1e-3
    det = np.where(fine, det, 1.0)
    t1 = (r1 * a22 - a12 * r2) / det
    t2 = (a11 * r2 - a12 * r1) / det
    fine &= np.abs(t1 - t2) <= 0.2 * np.maximum(np.abs(t1), np.abs(t2))
    radii = 0.5 * (t1 + t2)
    centres = 0.5 * ((p1 - t1[:, None] * n1) + (p2 - t2[:, None] * n2))
    return [("sphere", centres[fine], None, radii[fine])]


def _cylinders(p1, n1, p2, n2):
    """Cylinders through point pairs with their normals: the axis across both normals, the
    centre where the normal lines meet seen along it; as :func:`_spheres`."""
    axes = np.cross(n1, n2)
    norm = np.linalg.norm(axes, axis=1)
    fine = norm > 0.17  # (normals at least 10 degrees apart)
    axes = axes / np.where(fine, norm, 1.0)[:, None]

    def across(x):
        return x - np.sum(x * axes, 1)[:, None] * axes

    m1, m2 = across(n1), across(n2)
    m1 /= np.maximum(np.linalg.norm(m1, axis=1), 1e-12)[:, None]
    m2 /= np.maximum(np.linalg.norm(m2, axis=1), 1e-12)[:, None]
    b = across(p1 - p2)
    a12 = -np.sum(m1 * m2, 1)
    r1, r2 = np.sum(m1 * b, 1), -np.sum(m2 * b, 1)
    det = 1.0 - a12 * a12
    fine &= det > 1e-3
    det = np.where(fine, det, 1.0)
    t1 = (r1 - a12 * r2) / det
    t2 = (r2 - a12 * r1) / det
    fine &= np.abs(t1 - t2) <= 0.2 * np.maximum(np.abs(t1), np.abs(t2))
    radii = 0.5 * (t1 + t2)
    centres = p1 - t1[:, None] * m1
    return [("cylinder", centres[fine], axes[fine], radii[fine])]


def _refit_sphere(points):
    """The least-squares sphere through ``points`` (n, 3): ``(centre, radius)`` or None."""
    if len(points) < 10:
        return None
    A = np.column_stack([points, np.ones(len(points))])
    sol, *_ = np.linalg.lstsq(A, -np.sum(points**2, axis=1), rcond=None)
    c = -0.5 * sol[:3]
    r2 = float(c @ c - sol[3])
    return (c, r2**0.5) if r2 > 0 else None


def _refit_cylinder(points, normals, axis):
    """The least-squares cylinder through ``points`` (n, 3): its axis the direction the
    ``normals`` (n, 3) are most nearly perpendicular to (``axis`` (3,) where they do not
    decide), the circle fitted across it: ``(centre on the axis, axis, radius)`` or None."""
    if len(points) < 10:
        return None
    values, vectors = np.linalg.eigh(normals.T @ normals)
    fitted = vectors[:, 0]
    if values[0] < 0.5 * values[1]:  # (a clear direction the normals avoid)
        axis = fitted * (1.0 if fitted @ axis >= 0 else -1.0)
    origin = points.mean(axis=0)
    circle = circle_across(points - origin, axis)
    if circle is None:
        return None
    basis, c, r = circle
    return origin + basis @ c, axis, r


def circle_across(q: np.ndarray, axis: np.ndarray):
    """The least-squares circle through ``q`` (n, 3) projected across the unit ``axis`` (3,):
    ``(basis (3, 2) of the plane across it, centre (2,) in that basis, radius)``, or None where
    the fit is degenerate (an algebraic fit: ``|x|^2 + a.x + b = 0``, linear in ``a, b``)."""
    e1 = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    basis = np.stack([e1, np.cross(axis, e1)], axis=1)
    flat = q @ basis
    A = np.column_stack([flat, np.ones(len(flat))])
    sol, *_ = np.linalg.lstsq(A, -np.sum(flat**2, axis=1), rcond=None)
    c = -0.5 * sol[:2]
    r2 = float(c @ c - sol[2])
    return None if r2 <= 0 else (basis, c, r2**0.5)
