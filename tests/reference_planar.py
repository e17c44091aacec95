"""A slow, plain reference for objao.hierarchy.planar's region polygons: one
Python loop over the components of coplanar faces, scipy's Qhull for the
hull (the build's own loop until 2026-12-18), checked against the numba
kernel in tests/test_planar.py."""
import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull, QhullError

from objao.hierarchy.planar import (AREA_TOLERANCE, MAX_CORNERS, MIN_REGION_FACES,
                                    PLANE_TOLERANCE, _NORMAL_TOLERANCE)


def plane_candidates(unit, faces, normal, good, min_faces):
    """Faces whose plane (normal and offset, rounded to 1e-6) at least
    ``min_faces`` faces share: the others lie in no region. Rounding may part
    one plane's faces into two keys, which loses a region, never makes one."""
    offset = np.einsum("ij,ij->i", unit[faces[:, 0]], normal)
    key = np.round(np.column_stack([normal, offset])[good] * 1e6).astype(np.int64)
    # one integer per plane (a collision only adds candidates)
    mixed = (key[:, 0] * 1000003 + key[:, 1]) * 998244353 + key[:, 2] * 1000033 + key[:, 3]
    _, inverse, count = np.unique(mixed, return_inverse=True, return_counts=True)
    out = np.zeros(len(faces), dtype=bool)
    out[np.flatnonzero(good)[count[inverse] >= min_faces]] = True
    return out


def coplanar_pairs(unit, faces, normal, face_part, candidate):
    """Pairs of candidate faces that share an edge (used by exactly two faces,
    in opposite directions), lie in one plane and face the same way."""
    n = len(faces)
    keep = np.repeat(candidate, 3)
    a = faces.ravel()[keep]
    b = faces[:, [1, 2, 0]].ravel()[keep]
    owner = np.repeat(np.arange(n), 3)[keep]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    key = lo * (int(a.max(initial=0)) + 1) + hi
    order = np.argsort(key)
    key, owner, forward = key[order], owner[order], (a < b)[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    count = np.diff(np.r_[start, len(key)])
    two = start[count == 2]
    f, g = owner[two], owner[two + 1]
    ok = (forward[two] != forward[two + 1]) & (face_part[f] == face_part[g]) & (f != g)
    f, g = f[ok], g[ok]
    ok = np.einsum("ij,ij->i", normal[f], normal[g]) > 1.0 - _NORMAL_TOLERANCE
    f, g = f[ok], g[ok]
    # every corner of g on f's plane
    off = np.abs(np.einsum("ikj,ij->ik", unit[faces[g]] - unit[faces[f, 0]][:, None, :],
                           normal[f]))
    ok = off.max(axis=1) <= PLANE_TOLERANCE
    return f[ok], g[ok]


def hull_2d(q):
    """Counter-clockwise hull of 2D points without corners that do not turn
    by more than rounding."""
    try:
        hull = ConvexHull(q).vertices
    except (QhullError, ValueError):
        return np.zeros(0, dtype=np.int64)
    tol = 1e-12 * float(np.ptp(q, axis=0).max()) ** 2
    while len(hull) >= 3:
        k = len(hull)
        a, b, c = q[hull[np.arange(-1, k - 1)]], q[hull], q[hull[np.arange(1, k + 1) % k]]
        turn = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        flat = turn <= tol
        if not flat.any():
            break
        hull = hull[~flat] if (~flat).sum() >= 3 else hull[:0]
    return hull.astype(np.int64)


def planar_regions_reference(unit, faces, face_part, min_faces=MIN_REGION_FACES,
                             max_corners=MAX_CORNERS):
    faces = np.asarray(faces, dtype=np.int64)
    n = len(faces)
    face_region = np.full(n, -1, dtype=np.int64)
    regions = []
    tri = unit[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(cross, axis=1)
    good = length > 1e-14
    normal = np.where(good[:, None], cross / np.where(good, length, 1.0)[:, None], 0.0)
    candidate = plane_candidates(unit, faces, normal, good, min_faces)
    f, g = coplanar_pairs(unit, faces, normal, face_part, candidate)
    _, label = connected_components(coo_matrix((np.ones(len(f)), (f, g)), shape=(n, n)),
                                    directed=False)
    for comp in range(label.max() + 1):
        members = np.flatnonzero(label == comp)
        if len(members) < min_faces:
            continue
        m = normal[members[0]]
        verts = np.unique(faces[members])
        pts = unit[verts]
        height = pts @ m
        if height.max() - height.min() > PLANE_TOLERANCE:
            continue
        a = np.array([1.0, 0.0, 0.0]) if abs(m[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = a - (a @ m) * m
        e1 /= math.sqrt(e1 @ e1)
        e2 = np.cross(m, e1)
        q = np.column_stack([pts @ e1, pts @ e2])
        hull = hull_2d(q)
        if len(hull) < 3 or len(hull) > max_corners:
            continue
        h = q[hull]
        hull_area = 0.5 * np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1])
        area = 0.5 * length[members].sum()
        if hull_area <= 0.0 or abs(hull_area - area) > AREA_TOLERANCE * hull_area:
            continue
        face_region[members] = len(regions)
        regions.append(verts[hull])
    return face_region, regions
