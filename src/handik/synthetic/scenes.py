"""Real-like scenes: the rendered hand with what a camera sees around it, labelled per pixel.

A scene frame is the hand (or no hand) plus scene objects, ray cast together so that whatever
is nearest wins: the arm from the wrist out of the image, a torso and a head behind the hand, a
table edge, a wall or a ramp, an object held in the hand (a cylinder, a mug), specks and flying
pixels nearer than the hand, the hand partly outside the image. Each pixel is labelled
:data:`HAND` (the hand model's capsules), :data:`ARM` (the arm beyond the model's forearm
stub), :data:`OTHER` (everything else) or :data:`NONE` (nothing measured), so a segmentation
can be scored against the truth; the hand's pose is the ground truth of the tracker. (The
model's forearm stub counts as hand: the model explains it, so segmentation may keep it.)

The named scenes (:data:`SCENE_DESCRIPTIONS`, ``handik synth --list``) cover cameras from
320x240 to 1280x720 with their usual intrinsics and depth units of 0.1, 0.125 and 1 mm; the
``no-hand-*`` scenes hold no hand at all (walls, ramps, a torso, an empty room).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from handik.geometry.capsules import segment_distances
from handik.geometry.rotations import rotvec_to_matrix
from handik.hand.kinematics import capsules
from handik.hand.layout import FINGERS, N_POSE, PARAM_NAMES, POSTURE_NAMES
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import DepthFrame, SensorNoise, capsule_boxes, render_into
from handik.synthetic.scenarios import POSTURES, keyframe_sequence, posture, scenario

NONE, HAND, ARM, OTHER = 0, 1, 2, 3  # pixel labels

# cameras as their makers ship them: (width, height, fx = fy in pixels, depth unit in metres)
CAMERAS = {
    "sr305-320": (320, 240, 238.0, 0.000125),
    "sr305-640": (640, 480, 476.0, 0.000125),
    "d405-640": (640, 480, 433.0, 0.0001),
    "d435-848": (848, 480, 426.0, 0.001),
    "d435-1280": (1280, 720, 640.0, 0.001),
}


def camera(name: str) -> CameraIntrinsics:
    """The pinhole intrinsics of :data:`CAMERAS` ``name`` (principal point at the image centre)."""
    width, height, f, unit = CAMERAS[name]
    return CameraIntrinsics(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0, unit)


@dataclass(frozen=True)
class Plane:
    """A rectangle in the camera frame: ``centre`` (3,), unit ``normal`` (3,), unit in-plane
    axis ``u_axis`` (3,) (the other is ``normal x u_axis``) and half sizes along them (m)."""

    centre: tuple[float, float, float]
    normal: tuple[float, float, float]
    u_axis: tuple[float, float, float]
    half_u: float
    half_v: float


@dataclass(frozen=True)
class SceneObjects:
    """What a frame shows besides the hand: capsules (``starts, ends`` (n, 3), ``radii`` (n,),
    ``labels`` (n,)) and labelled planes, all in the camera frame (m)."""

    starts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    ends: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    labels: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))
    planes: tuple[tuple[Plane, int], ...] = ()

    def plus(self, other: SceneObjects) -> SceneObjects:
        """Both sets of objects."""
        return SceneObjects(
            np.vstack([self.starts, other.starts]), np.vstack([self.ends, other.ends]),
            np.concatenate([self.radii, other.radii]), np.concatenate([self.labels, other.labels]),
            self.planes + other.planes,
        )  # fmt: skip


def capsule_objects(*items: tuple, label: int = OTHER) -> SceneObjects:
    """Scene objects of capsules ``(start (3,), end (3,), radius)`` with one label."""
    if not items:
        return SceneObjects()
    starts = np.array([a for a, _, _ in items], dtype=np.float64)
    ends = np.array([b for _, b, _ in items], dtype=np.float64)
    return SceneObjects(starts, ends, np.array([r for _, _, r in items], dtype=np.float64),
                        np.full(len(items), label, dtype=np.uint8))  # fmt: skip


SKIN_RGB = (224.0, 172.0, 150.0)  # inside the YCrCb skin box of handik.preprocess.segment.skin_mask
OBJECT_RGB = (70.0, 110.0, 170.0)  # outside it


@dataclass
class SceneFrame:
    """A rendered scene: noisy ``depth_m`` (H, W) metres (0: none), ``labels`` (H, W) uint8 of
    what each measured pixel shows, and the hand's ``theta`` (26,) (None without a hand)."""

    depth_m: np.ndarray
    labels: np.ndarray
    theta: np.ndarray | None

    def hand_area_m2(self, camera: CameraIntrinsics) -> float:
        """Metric area of the measured hand pixels (m^2)."""
        z = self.depth_m[self.labels == HAND]
        return float(np.sum(z * z) / (camera.fx * camera.fy))

    def colour(self, seed: int = 0) -> np.ndarray:
        """A registered RGB image (H, W, 3) uint8 of the labels: the hand and the arm in a skin
        tone, everything else (objects, tables, the body and its face too) a blue-grey that no
        skin test keeps, each pixel with some noise (seeded), black where nothing was measured.
        A stand-in for a colour camera, for the skin test: a real face is skin-coloured."""
        rng = np.random.default_rng(seed)
        rgb = np.zeros((*self.labels.shape, 3))
        skin = (self.labels == HAND) | (self.labels == ARM)
        other = (self.labels != NONE) & ~skin
        rgb[skin] = SKIN_RGB
        rgb[other] = OBJECT_RGB
        rgb[skin | other] += rng.normal(scale=6.0, size=(int((skin | other).sum()), 3))
        return np.clip(rgb, 0, 255).astype(np.uint8)


def render_scene(
    cam: CameraIntrinsics,
    model: HandModel,
    theta: np.ndarray | None,
    objects: SceneObjects,
    rng: np.random.Generator,
    noise: SensorNoise | None = None,
    specks: int = 0,
    flying: float = 0.0,
) -> SceneFrame:
    """Ray-cast the hand at ``theta`` (or no hand) with ``objects``, apply the sensor ``noise``,
    then ``specks`` small clusters of pixels 10-30 cm from the camera and, with probability
    ``flying``, flying pixels between the two depths at each depth edge."""
    starts, ends, radii, labels = objects.starts, objects.ends, objects.radii, objects.labels
    if theta is not None:
        hs, he, hr = capsules(model, theta)
        hand_labels = np.full(len(model.segment_names), HAND, dtype=np.uint8)
        starts, ends = np.vstack([hs, starts]), np.vstack([he, ends])
        radii, labels = np.concatenate([hr, radii]), np.concatenate([hand_labels, labels])
    H, W = cam.height, cam.width
    depth = np.zeros((H, W))
    segment = np.full((H, W), -1, dtype=np.int16)
    normals = np.zeros((H, W, 3))
    if len(radii):
        starts, ends, radii = (np.ascontiguousarray(x, dtype=np.float64) for x in (starts, ends, radii))
        boxes = capsule_boxes(cam, starts, ends, radii)
        render_into(starts, ends, radii, boxes, cam.fx, cam.fy, cam.cx, cam.cy, depth, segment, normals)
    label = np.zeros((H, W), dtype=np.uint8)
    if len(radii):
        label[segment >= 0] = labels[segment[segment >= 0]]
    rays = cam.rays()
    for plane, plane_label in objects.planes:
        z = _plane_depth(plane, rays)
        nearer = (z > 0) & ((depth == 0) | (z < depth))
        depth[nearer], label[nearer] = z[nearer], plane_label
        n = np.asarray(plane.normal, dtype=np.float64)
        normals[nearer] = n if n @ np.asarray(plane.centre) < 0 else -n  # facing the camera at the origin
    noise = SensorNoise() if noise is None else noise
    noisy = noise.apply(DepthFrame(depth, segment, normals), cam, rng)
    label[noisy == 0] = NONE
    if flying > 0:
        _flying_pixels(noisy, label, flying, rng)
    for _ in range(specks):
        v, u = rng.integers(0, H), rng.integers(0, W)
        size = rng.integers(1, 3)
        patch = np.s_[max(v - size, 0) : v + size, max(u - size, 0) : u + size]
        noisy[patch] = rng.uniform(0.10, 0.30)
        label[patch] = OTHER
    if noise.quantise:
        noisy = cam.to_metres(cam.to_raw(noisy))
    return SceneFrame(noisy, label, None if theta is None else np.asarray(theta, dtype=np.float64))


def _plane_depth(plane: Plane, rays: np.ndarray) -> np.ndarray:
    """Depth (H, W) at which each pixel's ray meets the rectangle (0 where it misses)."""
    n = np.asarray(plane.normal, dtype=np.float64)
    c = np.asarray(plane.centre, dtype=np.float64)
    u = np.asarray(plane.u_axis, dtype=np.float64)
    v = np.cross(n, u)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (c @ n) / (rays @ n)  # rays have z = 1, so t is the depth
    hit = rays * t[..., None] - c
    inside = (np.abs(hit @ u) <= plane.half_u) & (np.abs(hit @ v) <= plane.half_v) & (t > 0) & np.isfinite(t)
    return np.where(inside, t, 0.0)


def _flying_pixels(depth: np.ndarray, label: np.ndarray, probability: float, rng: np.random.Generator) -> None:
    """Mixed pixels at depth edges: with ``probability`` a pixel beside a jump of more than 3 cm
    takes a depth between its own and its neighbour's (labelled OTHER)."""
    for axis in (0, 1):
        a = depth
        b = np.roll(depth, -1, axis=axis)
        edge = (a > 0) & (b > 0) & (np.abs(a - b) > 0.03) & (rng.random(depth.shape) < probability)
        if axis == 0:
            edge[-1, :] = False
        else:
            edge[:, -1] = False
        mix = rng.uniform(0.2, 0.8, depth.shape)
        depth[edge] = (mix * a + (1 - mix) * b)[edge]
        label[edge] = OTHER


# -- the scene objects of a frame -------------------------------------------------------------------


def arm(theta: np.ndarray, length_m: float = 0.5, radius_m: float = 0.026, to=None) -> SceneObjects:
    """The arm: a capsule from just behind the wrist along the forearm's direction (the hand
    frame's -x) for ``length_m``, then (``to``, a point (3,)) on to a shoulder."""
    R, wrist = rotvec_to_matrix(theta[3:6]), theta[0:3]
    elbow = wrist + R @ np.array([-length_m, 0.0, 0.0])
    items = [(wrist + R @ np.array([-0.06, 0.0, 0.0]), elbow, radius_m)]
    if to is not None:
        items.append((elbow, np.asarray(to, dtype=np.float64), radius_m + 0.012))
    return capsule_objects(*items, label=ARM)


def torso(
    centre_x: float, top_y: float, z: float, radius_m: float = 0.17, head: bool = True, head_radius_m: float = 0.085
) -> SceneObjects:
    """A torso (a vertical capsule from ``top_y`` down out of the image) at depth ``z``, with a
    head (a narrower ``head_radius_m``: a face whose sides the sensor lost, as real ones do)."""
    items = [((centre_x, top_y + radius_m, z), (centre_x, top_y + 1.2, z), radius_m)]
    if head:
        items.append(((centre_x, top_y - 0.13, z - 0.02), (centre_x, top_y - 0.05, z - 0.02), head_radius_m))
    return capsule_objects(*items)


def table(y: float, near_z: float, far_z: float = 1.4, half_width: float = 0.8) -> Plane:
    """A horizontal table top at height ``y`` (camera y, down) from ``near_z`` to ``far_z``."""
    return Plane(
        (0.0, y, 0.5 * (near_z + far_z)), (0.0, -1.0, 0.0), (1.0, 0.0, 0.0), half_width, 0.5 * (far_z - near_z)
    )


def held_cylinder(theta: np.ndarray, radius_m: float = 0.035, length_m: float = 0.14, mug: bool = False,
                  attached: bool = False):  # fmt: skip
    """A cylinder in the hand's grip (along its radial axis, in front of the palm), and for a
    mug a handle beside it: by default a short bar (9 mm radius) floating 11 mm off the mug's
    side, as the named scenes have it; ``attached``, a real mug's handle instead, a loop on the
    side away from the palm: a bar 5 cm long along the axis, 2.5 cm out, and two struts from
    inside the mug's wall to its ends (7 mm radius)."""
    R, wrist = rotvec_to_matrix(theta[3:6]), theta[0:3]
    centre = wrist + R @ np.array([0.075, -0.005, -(radius_m + 0.018)])
    axis = R @ np.array([0.0, 1.0, 0.0]) * (0.5 * length_m - radius_m)
    items = [(centre - axis, centre + axis, radius_m)]
    if mug and attached:
        out, along = R @ np.array([0.0, 0.0, -1.0]), R @ np.array([0.0, 1.0, 0.0]) * 0.025
        bar, wall = centre + out * (radius_m + 0.025), centre + out * (radius_m - 0.005)
        items += [(bar - along, bar + along, 0.007)]  # (the bar, then the struts)
        items += [(wall - along, bar - along, 0.007), (wall + along, bar + along, 0.007)]
    elif mug:
        side = R @ np.array([0.0, 0.0, -1.0]) * (radius_m + 0.02)
        items.append((centre - 0.5 * axis + side, centre + 0.5 * axis + side, 0.009))
    return capsule_objects(*items)


def held_sphere(theta: np.ndarray, radius_m: float = 0.04):
    """A ball in the hand's grip (in front of the palm)."""
    R, wrist = rotvec_to_matrix(theta[3:6]), theta[0:3]
    centre = wrist + R @ np.array([0.075, -0.005, -(radius_m + 0.018)])
    return capsule_objects((centre - [0.0, 5e-4, 0.0], centre + [0.0, 5e-4, 0.0], radius_m))  # (a capsule this short)


def shifted(objects: SceneObjects, by: np.ndarray) -> SceneObjects:
    """``objects``' capsules moved by ``by`` (3,) m (their planes as they are)."""
    return SceneObjects(objects.starts + by, objects.ends + by, objects.radii, objects.labels, objects.planes)


def penetration(model: HandModel, theta: np.ndarray, objects, parts: np.ndarray | None = None) -> np.ndarray:
    """How deep (m) the hand at ``theta`` (..., 26) reaches into objects' capsules (its forearm
    stub left out): ``objects`` is a :class:`SceneObjects` or ``(starts, ends, radii)`` with
    starts and ends (..., K, 3), one set per pose. Per pose (...,): the largest overlap of a
    hand capsule (of ``parts``, a bool mask over the model's segments, when given) and an
    object capsule, negative where they are apart."""
    if isinstance(objects, SceneObjects):
        objects = (objects.starts, objects.ends, objects.radii)
    o_starts, o_ends, o_radii = (np.asarray(x, dtype=np.float64) for x in objects)
    starts, ends, radii = capsules(model, theta)
    keep = np.array([not name.startswith("forearm") for name in model.segment_names])
    if parts is not None:
        keep &= parts
    starts, ends, radii = starts[..., keep, :], ends[..., keep, :], radii[keep]
    out = np.full(starts.shape[:-2], -np.inf)
    for a in range(len(o_radii)):
        gap = segment_distances(starts, ends, o_starts[..., a, None, :], o_ends[..., a, None, :])
        out = np.maximum(out, np.max(o_radii[a] + radii - gap, axis=-1))
    return out


def holding(model: HandModel, theta: np.ndarray, hold, clearance_m: float = 0.001):
    """The motion ``theta`` (n, 26) holding the object ``hold(t)`` (a callable: a pose (26,)
    -> :class:`SceneObjects` of capsules in front of its palm, placed by the pose ``t[:6]``
    alone) without passing through it, as a hand closes around what it grasps.

    In each frame the object is first moved along the palm's normal until the hand with its
    digits open is ``clearance_m`` clear of it: the fingers straight (their abductions as
    scripted) and the thumb straight and laid back to the palm's side (its CMC abduction at
    its lower limit, where the thumb's metacarpal leaves room for a cylinder across the palm).
    Then each digit goes from open towards its scripted posture (bisection on the fraction of
    the way) until it touches the object, not enters it; the thumb from its scripted abduction
    instead where that start is clear of the object in every frame and takes it further (it
    wraps a ball, and lies back beside a cylinder). A posture scripted to close further
    (a fist around a cylinder) stops on its surface: the fingers wrap the object, in front of
    it and seen, where a hand passing through it would have them hidden inside.

    Returns ``(theta (n, 26), objects)``: the closed motion and a callable ``(frame index,
    pose) -> SceneObjects`` of the object as moved in that frame.
    """
    theta = np.array(theta, dtype=np.float64)
    n = len(theta)
    held = [hold(t) for t in theta]
    o_starts, o_ends = np.stack([h.starts for h in held]), np.stack([h.ends for h in held])
    o_radii = held[0].radii
    normals = -np.stack([rotvec_to_matrix(t[3:6])[:, 2] for t in theta])  # the palm's side of the hand
    opened = theta.copy()
    moving = np.array(["flex" in name for name in POSTURE_NAMES])  # (every digit's flexions, ...)
    moving[POSTURE_NAMES.index("thumb_cmc_abd")] = True  # (... and the thumb's abduction)
    opened[:, N_POSE:][:, moving] = 0.0
    abduction = PARAM_NAMES.index("thumb_cmc_abd")
    opened[:, abduction] = model.lower[abduction]

    def pushed(push):  # the objects' capsules moved out along the palm's normal by push (n,) m
        moved = (push[:, None] * normals)[:, None, :]
        return o_starts + moved, o_ends + moved, o_radii

    push = np.zeros(n)
    for _ in range(20):  # (the overlap falls by about the move: a few rounds)
        deep = penetration(model, opened, pushed(push))
        if np.all(deep <= -0.5 * clearance_m):
            break
        push += np.maximum(deep + clearance_m, 0.0)
    placed = pushed(push)
    segment_digit = np.array([name.split("_")[0] for name in model.segment_names])

    def closed(digit, start):
        # the fraction of the way from ``start`` to the scripted posture where the digit touches
        # the object (bisection), per frame; -1 where it overlaps the object already at the start
        dofs = N_POSE + np.flatnonzero(moving & np.array([name.startswith(digit + "_") for name in POSTURE_NAMES]))
        parts, scripted, trial = segment_digit == digit, theta[:, dofs], theta.copy()
        low, high = np.zeros(n), np.ones(n)
        low[penetration(model, theta, placed, parts) <= 0.0] = 1.0
        for _ in range(14):
            mid = np.where(low < 1.0, 0.5 * (low + high), 1.0)
            trial[:, dofs] = start[:, dofs] + (scripted - start[:, dofs]) * mid[:, None]
            ok = penetration(model, trial, placed, parts) <= 0.0
            low, high = np.where(ok, mid, low), np.where(ok, high, mid)
        trial[:, dofs] = start[:, dofs]
        low[(low == 0.0) & (penetration(model, trial, placed, parts) > 0.0)] = -1.0
        return dofs, start[:, dofs] + (scripted - start[:, dofs]) * np.maximum(low, 0.0)[:, None], low

    out = theta.copy()
    for digit in FINGERS:
        dofs, posture, reached = closed(digit, opened)
        if digit == "thumb":
            # the thumb closes from its scripted abduction instead where that start is clear of
            # the object in every frame and gets it further on average (a ball, not a cylinder
            # across the palm): the same way in every frame, so that it does not jump
            own = opened.copy()
            own[:, abduction] = theta[:, abduction]
            _, own_posture, own_reached = closed(digit, own)
            if np.all(own_reached >= 0.0) and own_reached.mean() > reached.mean():
                posture = own_posture
        out[:, dofs] = posture
    theta = out

    def objects(i: int, t: np.ndarray) -> SceneObjects:
        return shifted(hold(t), normals[i] * push[i])

    return theta, objects


# -- the named scenes --------------------------------------------------------------------------------

SCENE_DESCRIPTIONS = {
    "scene-body": "a hand in front of the torso and head, the arm reaching back to the shoulder",
    "scene-arm-bottom": "the arm entering from the bottom border, natural postures from occluding views",
    "scene-arm-left": "the arm entering from the left border, natural postures from occluding views",
    "scene-arm-top": "the arm entering from the top border, natural postures from occluding views",
    "scene-arm-right": "the arm entering from the right border, natural postures from occluding views",
    "scene-specks": "specks and flying pixels nearer than the hand, the body behind it",
    "scene-table": "the hand above a table edge, grasping and opening",
    "scene-cylinder": "a cylinder held in a power grasp, seen from the front and the side",
    "scene-mug": "a mug held, seen from the pinky side, the body behind",
    "scene-partial": "the hand partly outside the image (its upper right corner)",
    "scene-curled": "curled hands seen from the side and from above, the arm behind",
    "scene-other-arm": "a hand raised in front of the head and torso, the other arm reaching towards the camera "
    "out of the image (nearer than the hand, and joined to the body)",
    "scene-jumps": "every 20th frame of the benchmark (large jumps between frames), the body behind",
    "scene-close": "the hand close to a short-range camera (28 cm), arm from below",
    "grasp-cylinder": "grasp family: reach, grasp a cylinder, turn the wrist edge on, to the back and the pinky "
    "side, release; the object rendered (it hides fingers)",
    "grasp-mug": "grasp family: the same with a mug (a handle beside it), another camera",
    "grasp-sphere": "grasp family: the same with a ball",
    "no-hand-wall": "a flat wall moving from 30 to 50 cm",
    "no-hand-ramp": "a floor-like ramp rising towards the camera",
    "no-hand-torso": "a person's torso and head at 60-90 cm, arms down",
    "no-hand-empty": "an empty room (a wall beyond the working volume) with specks",
}
SCENE_NAMES = tuple(SCENE_DESCRIPTIONS)


@dataclass(frozen=True)
class Scene:
    """A named scene: its camera, the hand's motion ``theta`` (n, 26) (None: no hand) and the
    objects, specks and flying pixels of each frame."""

    name: str
    description: str
    camera: CameraIntrinsics
    theta: np.ndarray | None
    frames: int
    objects: object  # callable (frame index, theta or None) -> SceneObjects
    specks: int = 0
    flying: float = 0.0

    def render(self, model: HandModel | None = None, seed: int = 0, noise: SensorNoise | None = None):
        """Yield a :class:`SceneFrame` per frame (the noise seeded by ``seed``)."""
        model = model or HandModel.default()
        rng = np.random.default_rng(seed)
        for i in range(self.frames):
            theta = None if self.theta is None else self.theta[i]
            yield render_scene(self.camera, model, theta, self.objects(i, theta), rng, noise, self.specks, self.flying)


def _placed(theta: np.ndarray, roll_deg: float = 0.0, offset=(0.0, 0.0, 0.0), scale_z: float = 1.0) -> np.ndarray:
    """``theta`` (n, 26) turned about the camera's optical axis by ``roll_deg`` around the image
    centre's line of sight, then moved by ``offset`` (m)."""
    out = np.array(theta, dtype=np.float64)
    R = rotvec_to_matrix(np.array([0.0, 0.0, np.deg2rad(roll_deg)]))
    for i in range(len(out)):
        out[i, 0:3] = R @ out[i, 0:3] + offset
        out[i, 0:3] *= [1.0, 1.0, scale_z]
        out[i, 3:6] = _compose(R, out[i, 3:6])
    return out


def _compose(R: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    from handik.geometry.rotations import matrix_to_rotvec

    return matrix_to_rotvec(R @ rotvec_to_matrix(rotvec))


def _grasp_motion(model: HandModel, view: str, seed: int) -> np.ndarray:
    """Reaching and closing around an object, then opening, seen from ``view``."""
    P = POSTURES
    cup = posture((45, 30, 25, 15), (0, 45, 55, 30), (0, 48, 58, 30), (0, 50, 60, 32), (0, 52, 62, 35))
    keys = [(P["relaxed"], view, 0, 6), (cup, view, 25, 12), (P["fist"], view, 20, 8), (cup, view, 20, 10),
            (P["flat"], view, 25, 6), (cup, view, 25, 12)]  # fmt: skip
    return keyframe_sequence(model, keys, seed)


def _grasp_turn(model: HandModel, seed: int) -> np.ndarray:
    """Reaching and closing around an object, the wrist turning it through the views (thumb side
    to the camera, the back, the pinky side), back to the front, and letting go."""
    P = POSTURES
    cup = posture((45, 30, 25, 15), (0, 45, 55, 30), (0, 48, 58, 30), (0, 50, 60, 32), (0, 52, 62, 35))
    keys = [(P["relaxed"], "front", 0, 6), (cup, "front", 20, 8), (cup, "radial", 20, 8), (cup, "top", 25, 8),
            (cup, "ulnar", 25, 8), (cup, "front", 20, 6), (P["relaxed"], "front", 20, 6)]  # fmt: skip
    return keyframe_sequence(model, keys, seed)


def _scenes(model: HandModel, names=None) -> dict[str, Scene]:
    """The named scenes (of ``names``, a set, where given: the held objects' grasps are
    closed only for the scenes asked for)."""

    def motion(name: str, seed: int = 0) -> np.ndarray:
        return scenario(name, model, seed=seed).theta

    sr305, sr640, d405, d848, d1280 = (camera(n) for n in CAMERAS)
    out = {}

    def add(name, cam, theta, objects, specks=0, flying=0.0, frames=None):
        n = frames if frames is not None else len(theta)
        out[name] = Scene(name, SCENE_DESCRIPTIONS[name], cam, theta, n, objects, specks, flying)

    def body(shoulder, torso_at):
        return lambda i, t: arm(t, 0.3, to=shoulder).plus(torso(*torso_at))

    def arm_only(length_m):
        return lambda i, t: arm(t, length_m)

    def on_table(i, t):
        return arm(t, 0.7).plus(SceneObjects(planes=((table(t[1] + 0.11, t[2] - 0.15), OTHER),)))

    def held(name, cam, theta, hold, around):
        # the hand closes on the object, not through it (:func:`holding`)
        if names is not None and name not in names:
            return
        theta, objects = holding(model, theta, hold)
        add(name, cam, theta, lambda i, t: around(i, t).plus(objects(i, t)))

    def mug_scene(i, t):
        return arm(t, 0.35, to=(0.15, 0.25, 0.9)).plus(torso(0.05, 0.02, 0.92))

    def planes(*items):
        return lambda i, t: SceneObjects(planes=tuple((p, OTHER) for p in items))

    add("scene-body", sr305, _placed(motion("spread"), offset=(-0.05, -0.02, 0.0)),
        body((0.12, 0.12, 0.78), (0.02, -0.02, 0.8)))  # fmt: skip
    natural = motion("natural")[::2]
    for border, roll in (("bottom", 0.0), ("left", -90.0), ("top", 180.0), ("right", 90.0)):
        add(f"scene-arm-{border}", sr640, _placed(natural, roll_deg=roll), arm_only(0.6), flying=0.3)
    add("scene-specks", d405, _placed(motion("single-finger")), body((0.1, 0.2, 0.85), (0.0, 0.0, 0.85)),
        specks=25, flying=0.5)  # fmt: skip
    # (turned so that the forearm comes in level from the side, above the table, not through it)
    add("scene-table", d848, _placed(_grasp_motion(model, "ulnar", 1), roll_deg=90.0), on_table)
    held("scene-cylinder", sr305, _grasp_motion(model, "front", 2), held_cylinder, arm_only(0.4))
    held("scene-mug", d1280, _grasp_motion(model, "ulnar", 3), lambda t: held_cylinder(t, 0.04, 0.1, mug=True),
         mug_scene)  # fmt: skip
    add("scene-partial", sr305, _placed(motion("fast"), offset=(0.17, -0.14, 0.0)), arm_only(0.5))
    add("scene-curled", sr640, _placed(motion("occlusion"), offset=(0.0, 0.02, 0.05)), arm_only(0.5), flying=0.3)

    def other_arm(i, t):
        # the other arm from the right shoulder to the lower right, out of the image, its near
        # end 10-20 cm nearer the camera than the hand (the body's nearest surface)
        reach = capsule_objects(((0.17, 0.1, 0.8), (0.3, 0.3, 0.26 + 0.004 * (i % 25)), 0.04), label=OTHER)
        return arm(t, 0.3, to=(-0.17, 0.1, 0.82)).plus(torso(0.0, -0.02, 0.84, head_radius_m=0.06)).plus(reach)

    add("scene-other-arm", sr640, _placed(motion("spread"), offset=(-0.1, -0.04, 0.0)), other_arm)
    add("scene-jumps", sr305, motion("benchmark")[::20], body((0.1, 0.15, 0.8), (0.0, 0.0, 0.82)))
    add("scene-close", d405, _placed(motion("thumb-touch"), scale_z=0.62), arm_only(0.5))
    # the grasp family (issue 16): the object turns with the hand, hiding its fingers
    held("grasp-cylinder", sr305, _grasp_turn(model, 4), held_cylinder, arm_only(0.4))
    held("grasp-mug", d405, _grasp_turn(model, 5), lambda t: held_cylinder(t, 0.04, 0.1, mug=True), arm_only(0.4))
    held("grasp-sphere", d848, _grasp_turn(model, 6), held_sphere, arm_only(0.4))
    # scenes without a hand: nothing there must be reported as one
    walls = [Plane((0.0, 0.0, 0.3 + 0.2 * i / 59), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), 2.0, 2.0) for i in range(60)]
    add("no-hand-wall", sr305, None, lambda i, t: planes(walls[i])(i, t), frames=60)
    add("no-hand-ramp", sr640, None, planes(Plane((0.0, 0.0, 0.6), (0.0, -0.7071, -0.7071), (1.0, 0.0, 0.0), 2.0, 1.0)),
        frames=30)  # fmt: skip

    def person(i, t):
        # the arms hang from the shoulders (at the torso's sides, a little in front of its axis)
        x, z = 0.02 * np.sin(i / 5), 0.6 + 0.3 * i / 39
        arms_down = capsule_objects(
            ((x - 0.2, 0.1, z - 0.03), (x - 0.23, 0.65, z - 0.03), 0.045),
            ((x + 0.2, 0.1, z - 0.03), (x + 0.23, 0.65, z - 0.03), 0.045),
            ((x - 0.1, 0.13, z - 0.07), (x - 0.19, 0.11, z - 0.04), 0.06),  # the shoulders
            ((x + 0.1, 0.13, z - 0.07), (x + 0.19, 0.11, z - 0.04), 0.06),
        )
        return torso(x, -0.05, z).plus(arms_down)

    add("no-hand-torso", d848, None, person, frames=40)
    add("no-hand-empty", sr305, None, planes(Plane((0.0, 0.0, 2.5), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), 4.0, 4.0)),
        specks=10, frames=30)  # fmt: skip
    return out


def scene(name: str, model: HandModel | None = None) -> Scene:
    """The named scene (see :data:`SCENE_DESCRIPTIONS`) for ``model`` (default hand)."""
    model = model or HandModel.default()
    if name not in SCENE_NAMES:
        raise ValueError(f"unknown scene {name!r}; choose one of {', '.join(SCENE_NAMES)}")
    return _scenes(model, {name})[name]


def scenes(model: HandModel | None = None) -> Iterator[Scene]:
    """Every named scene, in :data:`SCENE_DESCRIPTIONS` order."""
    yield from _scenes(model or HandModel.default()).values()
