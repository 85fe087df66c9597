"""Closest points on a union of capsules, and uniform samples of its surface.

A capsule is the set of points within ``radius`` of the segment ``[start, end]``. For a query
``q`` the signed distance to capsule ``c`` is ``|q - x_c| - r_c`` with ``x_c`` the closest point
on its axis. The union's signed distance is the minimum over capsules; the reported surface
point, normal and segment id are those of the minimising capsule. Outside the union this is
the exact closest point of the union's surface; inside, the point is projected onto the surface
of the capsule it lies deepest in.

On the axis itself (``|q - x_c| < AXIS_EPS``) the normal is undefined; the kernels then pick a
fixed unit vector perpendicular to the axis, so results stay finite and deterministic.
"""

from __future__ import annotations

import numba
import numpy as np

AXIS_EPS = 1e-12  # metres: below this a query counts as lying on a capsule's axis


@numba.njit(cache=True, inline="always")
def _perpendicular(dx, dy, dz):
    """A unit vector perpendicular to (dx, dy, dz) (or x if that is zero)."""
    # cross with the coordinate axis least aligned with d
    ax = abs(dx)
    ay = abs(dy)
    az = abs(dz)
    if ax <= ay and ax <= az:
        px, py, pz = 0.0, -dz, dy
    elif ay <= az:
        px, py, pz = dz, 0.0, -dx
    else:
        px, py, pz = -dy, dx, 0.0
    n = np.sqrt(px * px + py * py + pz * pz)
    if n == 0.0:
        return 1.0, 0.0, 0.0
    return px / n, py / n, pz / n


@numba.njit(cache=True)
def closest_point_one(q, starts, ends, radii, out_point, out_normal, qn, min_cos):
    """Closest capsule surface point to one query; returns ``(segment id, signed distance)``.

    Parameters
    ----------
    q : (3,) query; ``starts, ends`` : (S, 3); ``radii`` : (S,);
    out_point, out_normal : (3,) outputs.
    qn : (3,) unit normal of the query's own surface (read only if ``min_cos > -1``).
    min_cos : float
        Normal compatibility: only capsules whose normal at the candidate point makes
        ``dot(normal, qn) >= min_cos`` are considered; if none is, the plain closest is taken.
        ``-1`` or less disables the test.
    """
    check = min_cos > -1.0
    best = np.inf
    best_s = -1
    bx = by = bz = 0.0  # closest axis point of the best capsule
    best_c = np.inf  # the same for the best compatible capsule
    best_cs = -1
    cbx = cby = cbz = 0.0
    for s in range(starts.shape[0]):
        ax = starts[s, 0]
        ay = starts[s, 1]
        az = starts[s, 2]
        dx = ends[s, 0] - ax
        dy = ends[s, 1] - ay
        dz = ends[s, 2] - az
        L2 = dx * dx + dy * dy + dz * dz
        t = 0.0
        if L2 > 0.0:
            t = ((q[0] - ax) * dx + (q[1] - ay) * dy + (q[2] - az) * dz) / L2
            t = min(max(t, 0.0), 1.0)
        cx = ax + t * dx
        cy = ay + t * dy
        cz = az + t * dz
        ex = q[0] - cx
        ey = q[1] - cy
        ez = q[2] - cz
        n = np.sqrt(ex * ex + ey * ey + ez * ez)
        dist = n - radii[s]
        if dist < best:
            best = dist
            best_s = s
            bx, by, bz = cx, cy, cz
        if check and dist < best_c and n >= AXIS_EPS and (ex * qn[0] + ey * qn[1] + ez * qn[2]) >= min_cos * n:
            best_c = dist
            best_cs = s
            cbx, cby, cbz = cx, cy, cz
    if best_cs >= 0:
        best, best_s, bx, by, bz = best_c, best_cs, cbx, cby, cbz
    out_point[0], out_point[1], out_point[2], out_normal[0], out_normal[1], out_normal[2] = surface_point(
        q[0], q[1], q[2], bx, by, bz, best_s, starts, ends, radii
    )
    return best_s, best


@numba.njit(cache=True, inline="always")
def surface_point(qx, qy, qz, bx, by, bz, s, starts, ends, radii):
    """Surface point and outward normal ``(px, py, pz, nx, ny, nz)`` of capsule ``s`` for a
    query ``(qx, qy, qz)`` whose closest axis point is ``(bx, by, bz)`` (scalars, so the
    callers' loops stay free of per-point array views)."""
    ex = qx - bx
    ey = qy - by
    ez = qz - bz
    n = np.sqrt(ex * ex + ey * ey + ez * ez)
    if n < AXIS_EPS:
        nx, ny, nz = _perpendicular(ends[s, 0] - starts[s, 0], ends[s, 1] - starts[s, 1], ends[s, 2] - starts[s, 2])
    else:
        nx, ny, nz = ex / n, ey / n, ez / n
    r = radii[s]
    return bx + r * nx, by + r * ny, bz + r * nz, nx, ny, nz


@numba.njit(cache=True, parallel=True)
def closest_points_into(queries, starts, ends, radii, segment_ids, points, distances, normals, query_normals, min_cos):
    """:func:`closest_point_one` for every query (k, 3) into preallocated outputs, in parallel.

    ``query_normals`` is (k, 3), read only when ``min_cos > -1`` (pass any (k, 3) otherwise).
    """
    for i in numba.prange(queries.shape[0]):
        s, d = closest_point_one(queries[i], starts, ends, radii, points[i], normals[i], query_normals[i], min_cos)
        segment_ids[i] = s
        distances[i] = d


@numba.njit(cache=True)
def closest_points_blocked(targets, starts, ends, radii, seg, surface, dist, normals, query_normals, min_cos, n_blocks):
    """Closest points of the union of capsules, into ``seg, surface, dist, normals``.

    Without the normal test this is :func:`closest_point_one`'s arithmetic reordered to loop
    over the points inside the loop over capsules, which the compiler vectorises. With
    ``n_blocks > 1`` the targets are split into that many blocks on numba's threads.
    """
    k = targets.shape[0]
    if min_cos > -1.0:
        for i in range(k):
            s, d = closest_point_one(targets[i], starts, ends, radii, surface[i], normals[i], query_normals[i], min_cos)
            seg[i] = s
            dist[i] = d
    elif n_blocks <= 1:
        _closest_points_block(targets, starts, ends, radii, seg, surface, dist, normals, 0, k)
    else:
        _closest_points_parallel(targets, starts, ends, radii, seg, surface, dist, normals, n_blocks)


@numba.njit(cache=True, parallel=True)
def _closest_points_parallel(targets, starts, ends, radii, seg, surface, dist, normals, n_blocks):
    k = targets.shape[0]
    size = (k + n_blocks - 1) // n_blocks
    for b in numba.prange(n_blocks):
        lo, hi = b * size, min(k, (b + 1) * size)
        _closest_points_block(targets, starts, ends, radii, seg, surface, dist, normals, lo, hi)


@numba.njit(cache=True)
def _closest_points_block(targets, starts, ends, radii, seg, surface, dist, normals, lo, hi):
    n = hi - lo
    if n <= 0:
        return
    qx = np.ascontiguousarray(targets[lo:hi, 0])
    qy = np.ascontiguousarray(targets[lo:hi, 1])
    qz = np.ascontiguousarray(targets[lo:hi, 2])
    best = np.full(n, np.inf)
    best_s = np.zeros(n, dtype=np.int64)
    bx = np.zeros(n)
    by = np.zeros(n)
    bz = np.zeros(n)
    for s in range(starts.shape[0]):
        ax = starts[s, 0]
        ay = starts[s, 1]
        az = starts[s, 2]
        dx = ends[s, 0] - ax
        dy = ends[s, 1] - ay
        dz = ends[s, 2] - az
        L2 = dx * dx + dy * dy + dz * dz
        r = radii[s]
        for i in range(n):
            t = 0.0
            if L2 > 0.0:
                t = ((qx[i] - ax) * dx + (qy[i] - ay) * dy + (qz[i] - az) * dz) / L2
                t = min(max(t, 0.0), 1.0)
            cx = ax + t * dx
            cy = ay + t * dy
            cz = az + t * dz
            ex = qx[i] - cx
            ey = qy[i] - cy
            ez = qz[i] - cz
            d = np.sqrt(ex * ex + ey * ey + ez * ez) - r
            better = d < best[i]
            best[i] = d if better else best[i]
            best_s[i] = s if better else best_s[i]
            bx[i] = cx if better else bx[i]
            by[i] = cy if better else by[i]
            bz[i] = cz if better else bz[i]
    for i in range(n):
        j = lo + i
        surface[j, 0], surface[j, 1], surface[j, 2], normals[j, 0], normals[j, 1], normals[j, 2] = surface_point(
            qx[i], qy[i], qz[i], bx[i], by[i], bz[i], best_s[i], starts, ends, radii
        )
        seg[j] = best_s[i]
        dist[j] = best[i]


@numba.njit(cache=True, parallel=True)
def signed_distances_into(queries, starts, ends, radii, distances):
    """Signed distance of each query (k, 3) to the union of capsules, into ``distances`` (k,)."""
    for i in numba.prange(queries.shape[0]):
        best = np.inf
        for s in range(starts.shape[0]):
            dx = ends[s, 0] - starts[s, 0]
            dy = ends[s, 1] - starts[s, 1]
            dz = ends[s, 2] - starts[s, 2]
            ex = queries[i, 0] - starts[s, 0]
            ey = queries[i, 1] - starts[s, 1]
            ez = queries[i, 2] - starts[s, 2]
            L2 = dx * dx + dy * dy + dz * dz
            t = 0.0
            if L2 > 0.0:
                t = min(max((ex * dx + ey * dy + ez * dz) / L2, 0.0), 1.0)
            ex -= t * dx
            ey -= t * dy
            ez -= t * dz
            d = np.sqrt(ex * ex + ey * ey + ez * ez) - radii[s]
            if d < best:
                best = d
        distances[i] = best


def signed_distances(queries: np.ndarray, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Signed distances (m) of ``queries`` (k, 3) to the union of capsules, shape (k,)."""
    starts, ends, radii = _check_capsules(starts, ends, radii)
    queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    out = np.empty(queries.shape[0])
    signed_distances_into(queries, starts, ends, radii, out)
    return out


def _check_capsules(starts, ends, radii):
    starts = np.ascontiguousarray(starts, dtype=np.float64)
    ends = np.ascontiguousarray(ends, dtype=np.float64)
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    if starts.ndim != 2 or starts.shape[1] != 3 or ends.shape != starts.shape:
        raise ValueError(f"starts and ends must have shape (S, 3), got {starts.shape} and {ends.shape}")
    if radii.shape != (starts.shape[0],) or starts.shape[0] == 0:
        raise ValueError(f"radii must have shape ({starts.shape[0]},) with S > 0, got {radii.shape}")
    return starts, ends, radii


def closest_points(queries: np.ndarray, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray):
    """Closest points on the union of capsules (numba kernel).

    Parameters
    ----------
    queries : ndarray, shape (k, 3)
    starts, ends : ndarray, shape (S, 3)
        Capsule axis endpoints (same frame as the queries).
    radii : ndarray, shape (S,)

    Returns
    -------
    segment_ids : ndarray of int64, shape (k,)
    points : ndarray, shape (k, 3)
        Surface points.
    distances : ndarray, shape (k,)
        Signed distances (negative inside the union).
    normals : ndarray, shape (k, 3)
        Outward unit normals at the surface points.
    """
    starts, ends, radii = _check_capsules(starts, ends, radii)
    queries = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    k = queries.shape[0]
    segment_ids = np.empty(k, dtype=np.int64)
    points = np.empty((k, 3))
    distances = np.empty(k)
    normals = np.empty((k, 3))
    closest_points_into(queries, starts, ends, radii, segment_ids, points, distances, normals, normals, -2.0)
    return segment_ids, points, distances, normals


def closest_points_reference(queries, starts, ends, radii, query_normals=None, min_cos: float = -2.0):
    """Plain NumPy :func:`closest_points` (same arguments and results), the specification of the
    kernels; with ``query_normals`` (k, 3) and ``min_cos > -1`` the normal test of
    :func:`closest_point_one` (the closest compatible capsule where there is one)."""
    starts, ends, radii = _check_capsules(starts, ends, radii)
    q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    d = ends - starts  # (S, 3)
    L2 = np.einsum("sa,sa->s", d, d)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.einsum("ksa,sa->ks", q[:, None, :] - starts[None], d) / L2
    t = np.where(L2 > 0, np.clip(t, 0.0, 1.0), 0.0)
    axis_points = starts[None] + t[..., None] * d[None]  # (k, S, 3)
    offsets = q[:, None, :] - axis_points
    length = np.sqrt(np.einsum("ksa,ksa->ks", offsets, offsets))
    dist = length - radii[None]
    seg = np.argmin(dist, axis=1)
    if query_normals is not None and min_cos > -1.0:
        qn = np.asarray(query_normals, dtype=np.float64).reshape(-1, 3)
        ok = (length >= AXIS_EPS) & (np.einsum("ksa,ka->ks", offsets, qn) >= min_cos * length)
        compatible = np.argmin(np.where(ok, dist, np.inf), axis=1)
        seg = np.where(ok.any(axis=1), compatible, seg)
    rows = np.arange(q.shape[0])
    c = axis_points[rows, seg]
    e = q - c
    n = np.linalg.norm(e, axis=1)
    normals = np.empty_like(e)
    ok = n >= AXIS_EPS
    normals[ok] = e[ok] / n[ok, None]
    normals[~ok] = _perpendicular_reference(d[seg[~ok]])
    points = c + radii[seg, None] * normals
    return seg.astype(np.int64), points, dist[rows, seg], normals


def _perpendicular_reference(d: np.ndarray) -> np.ndarray:
    """:func:`_perpendicular` of vectors ``d`` (..., 3), vectorised: the cross product with the
    coordinate axis least aligned with each, normalised (x where that is zero)."""
    d = np.asarray(d, dtype=np.float64)
    a = np.abs(d)
    first = (a[..., 0] <= a[..., 1]) & (a[..., 0] <= a[..., 2])
    second = ~first & (a[..., 1] <= a[..., 2])
    zero = np.zeros(d.shape[:-1])
    p = np.where(
        first[..., None],
        np.stack([zero, -d[..., 2], d[..., 1]], axis=-1),
        np.where(second[..., None], np.stack([d[..., 2], zero, -d[..., 0]], axis=-1),
                 np.stack([-d[..., 1], d[..., 0], zero], axis=-1)),
    )  # fmt: skip
    n = np.linalg.norm(p, axis=-1, keepdims=True)
    return np.where(n == 0, [1.0, 0.0, 0.0], p / np.where(n == 0, 1.0, n))


def capsule_areas(starts: np.ndarray, ends: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Surface area of each capsule (cylinder side + one sphere), shape (S,)."""
    L = np.linalg.norm(np.asarray(ends) - np.asarray(starts), axis=-1)
    r = np.asarray(radii)
    return 2.0 * np.pi * r * L + 4.0 * np.pi * r * r


def sample_capsule_surface(starts, ends, radii, n: int, rng: np.random.Generator, union: bool = True):
    """Uniform random points on the surface of each capsule, optionally of their union only.

    Capsules are chosen in proportion to their area; on a capsule, a point is on the cylinder
    side with probability ``side area / total area`` and otherwise on the sphere made of the two
    end caps (each hemisphere put at its end). With ``union=True`` points inside another capsule
    are discarded and replaced, so every sample lies on the boundary of the union.

    Parameters
    ----------
    starts, ends : ndarray, shape (S, 3)
    radii : ndarray, shape (S,)
    n : int
        Number of samples.
    rng : numpy.random.Generator
    union : bool

    Returns
    -------
    points : ndarray, shape (n, 3)
    segment_ids : ndarray of int64, shape (n,)
    normals : ndarray, shape (n, 3)
    """
    starts, ends, radii = _check_capsules(starts, ends, radii)
    areas = capsule_areas(starts, ends, radii)
    out_p, out_s, out_n = [], [], []
    have = 0
    while have < n:
        m = max(2 * (n - have), 64)
        seg = rng.choice(len(radii), size=m, p=areas / areas.sum())
        a, b, r = starts[seg], ends[seg], radii[seg]
        axis = b - a
        L = np.linalg.norm(axis, axis=1)
        u = np.where(L[:, None] > 0, axis / np.maximum(L, 1e-300)[:, None], [1.0, 0.0, 0.0])
        # an orthonormal frame (u, v, w) per sample
        v = _perpendicular_reference(u)
        w = np.cross(u, v)
        side = rng.random(m) < (2 * np.pi * r * L) / (2 * np.pi * r * L + 4 * np.pi * r * r)
        phi = rng.uniform(0, 2 * np.pi, m)
        t = rng.random(m)
        # sphere direction for cap samples
        g = rng.normal(size=(m, 3))
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        along_u = np.einsum("ma,ma->m", g, u)  # caps: the half of the sphere facing out of each end
        radial = np.cos(phi)[:, None] * v + np.sin(phi)[:, None] * w
        normal = np.where(side[:, None], radial, g)
        centre = np.where(
            side[:, None],
            a + t[:, None] * axis,
            np.where((along_u >= 0)[:, None], b, a),
        )
        p = centre + r[:, None] * normal
        if union:
            _, _, dist, _ = closest_points(p, starts, ends, radii)
            keep = dist >= -1e-12  # on its own surface and inside no other capsule
        else:
            keep = np.ones(m, dtype=bool)
        out_p.append(p[keep])
        out_s.append(seg[keep])
        out_n.append(normal[keep])
        have += int(keep.sum())
    return (
        np.concatenate(out_p)[:n],
        np.concatenate(out_s)[:n].astype(np.int64),
        np.concatenate(out_n)[:n],
    )


def segment_distances(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Distances between segments ``[p0, p1]`` and ``[q0, q1]`` (each (..., 3)), shape (...).

    The clamped closest-parameter method of Ericson, *Real-Time Collision Detection* (2005),
    section 5.1.9, vectorised; degenerate (zero-length) segments are handled.
    """
    d1 = np.asarray(p1, float) - p0
    d2 = np.asarray(q1, float) - q0
    r = np.asarray(p0, float) - q0
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    denom = a * e - b * b
    tiny = 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-18 * np.maximum(a * e, tiny), np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        s = np.where(a > tiny, s, 0.0)
        # a point-like second segment: s is the projection of q0 onto the first
        s = np.where((e <= tiny) & (a > tiny), np.clip(-c / np.where(a > tiny, a, 1.0), 0.0, 1.0), s)
        t = np.where(e > tiny, (b * s + f) / np.where(e > tiny, e, 1.0), 0.0)
        # t outside [0, 1]: clamp it and recompute s for the clamped t
        t_clamped = np.clip(t, 0.0, 1.0)
        s = np.where(
            (t != t_clamped) & (a > tiny),
            np.clip((t_clamped * b - c) / np.where(a > tiny, a, 1.0), 0.0, 1.0),
            s,
        )
    t = t_clamped
    diff = (np.asarray(p0, float) + s[..., None] * d1) - (np.asarray(q0, float) + t[..., None] * d2)
    return np.linalg.norm(diff, axis=-1)
