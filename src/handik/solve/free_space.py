"""The free-space term: model surface in front of what the camera measured pushed back behind it.

The silhouette term (:mod:`handik.solve.silhouette`) acts where the model projects outside the
pixels the camera saw near the hand. Inside them a finger can still lie in front of the
measured surface (lifted off the palm it lies on, bent towards the camera): the camera saw
through it, so it cannot be there, yet the data term does not object where other points hold
it. The free-space term of Tagliasacchi et al. (2015) adds that evidence: each model sample
(:func:`handik.solve.silhouette.model_samples`) whose pixel has a measured depth ``d`` and
whose front surface (its depth less its capsule's radius ``r``) lies more than ``margin``
in front of ``d`` is pulled along its viewing ray to where its front surface meets the
measurement (depth ``d + r``). The pull is a point-to-point correspondence in the same normal
equations as the silhouette's, with weight ``weight / n`` for each of the ``n`` samples.

A sample behind the measured surface is hidden, not wrong, and is left alone; so is one whose
pixel the camera did not measure near the hand (that is the silhouette term's case).

Units: metres, pixels; the camera frame of :mod:`handik.hand.kinematics`.
"""

from __future__ import annotations

import numpy as np
from numba.extending import overload

from handik.solve.silhouette import sample_point


def free_space_targets(frames, sample_joints, sample_local, sample_radii, inside, depth, grid, weight, margin,
                       targets, weights):  # fmt: skip
    """The term's correspondences at the joint ``frames`` (J, 4, 4) (camera from joint): for
    sample ``i`` (``sample_joints`` (n,), ``sample_local`` (n, 3), ``sample_radii`` (n,) m)
    whose projection's grid cell is ``inside`` (h, w) the map with a measured ``depth`` (h, w)
    m and whose front lies more than ``margin`` (m) in front of it, ``targets[i]`` (3,) is the
    sample moved along its ray to depth ``depth + radius`` and ``weights[i] = weight / n``; the
    other samples' targets and weights are left as they are (the silhouette term's). ``grid``
    is ``(v0, u0, step, fx, fy, cx, cy)`` of :meth:`SilhouetteMap.arrays`. Returns the number
    of samples in free space. Plain Python that numba compiles (see below)."""
    n = sample_joints.shape[0]
    v0, u0, step, fx, fy, cx, cy = grid[0], grid[1], grid[2], grid[3], grid[4], grid[5], grid[6]
    h, w = inside.shape
    if depth.shape[0] != h or depth.shape[1] != w or step <= 0.0:
        return 0
    found = 0
    for i in range(n):
        px, py, pz = sample_point(frames, sample_joints, sample_local, i)
        if pz <= 1e-6:
            continue
        u = fx * px / pz + cx
        v = fy * py / pz + cy
        a = int(np.floor((v - v0) / step + 0.5))
        b = int(np.floor((u - u0) / step + 0.5))
        if a < 0 or a >= h or b < 0 or b >= w or not inside[a, b]:
            continue
        d = depth[a, b]
        if d <= 0.0 or pz - sample_radii[i] >= d - margin:
            continue
        scale = (d + sample_radii[i]) / pz
        targets[i, 0], targets[i, 1], targets[i, 2] = px * scale, py * scale, pz * scale
        weights[i] = weight / n
        found += 1
    return found


@overload(free_space_targets, jit_options={"cache": True})
def _free_space_targets_compiled(frames, sample_joints, sample_local, sample_radii, inside, depth, grid, weight,
                                 margin, targets, weights):  # fmt: skip
    return free_space_targets
