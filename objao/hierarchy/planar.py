"""Flat convex faces of a mesh, found once per topology: polygon nodes.

CAD tessellation cuts a flat face (the side of a box, a plate) into many
triangles. Seen from close by, a hierarchy opens such a face into hundreds of
nodes and triangles, although the exact form factor of a flat convex polygon
clipped to a receiver's hemisphere is one clipped polygon: Lambert's sum over
its few corners. A *planar region* is a connected set of faces of one part,
each sharing an edge with another, all in one plane with one orientation,
whose union is a convex polygon of at most ``MAX_CORNERS`` corners (its area
equals its convex hull's). The build gives each region a subtree of its own;
its root is a *polygon node*, which the walk takes exactly as the polygon
(fan triangles from its first corner) wherever it would open it, so that it
never descends into the region. The corners are mesh vertices, so that the
polygon follows the mesh through every frame; :func:`objao.hierarchy.refit`
checks every frame that the region is still flat and still fills its
polygon, and a region that does not is walked as any other subtree.
"""
import math

import numpy as np

__all__ = ["planar_regions", "polygon_fans", "MIN_REGION_FACES", "MAX_CORNERS"]

# a region of fewer faces gains nothing from being taken as one polygon: its
# fan has nearly as many triangles
MIN_REGION_FACES = 8
# the most corners a polygon node has (its fan: MAX_CORNERS - 2 triangles)
MAX_CORNERS = 8
# in the build's unit frame (the mesh's diagonal is 1): faces whose unit
# normals differ by less than this (1 - cos) and whose corners lie within
# PLANE_TOLERANCE of each other's planes are coplanar
_NORMAL_TOLERANCE = 1e-12
PLANE_TOLERANCE = 1e-9
# the union fills its hull: the areas agree to this share
AREA_TOLERANCE = 1e-9


def _plane_candidates(unit, faces, normal, good, min_faces):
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


def _coplanar_pairs(unit, faces, normal, face_part, candidate):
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


def _hull_2d(q):
    """Counter-clockwise convex hull of 2D points (indices), without points
    on its edges or within rounding of them."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(q).vertices  # counter-clockwise in 2D
    except (QhullError, ValueError):
        return np.zeros(0, dtype=np.int64)
    # Qhull may keep a point within rounding of an edge: drop corners that do
    # not turn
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


def planar_regions(unit, faces, face_part, *, min_faces=MIN_REGION_FACES,
                   max_corners=MAX_CORNERS):
    """Flat convex regions of a mesh.

    Parameters
    ----------
    unit : (V, 3) float
        Vertices in a frame of unit diagonal.
    faces : (F, 3) int
    face_part : (F,) int
        Each face's part; a region lies in one part.
    min_faces, max_corners : int
        The fewest faces of a region, the most corners of its polygon.

    Returns
    -------
    face_region : (F,) int64
        Each face's region, -1 for none.
    corners : (P, max_corners) int64
        Each region's polygon corners (vertex indices, counter-clockwise about
        the faces' normal), padded with -1.
    """
    faces = np.asarray(faces, dtype=np.int64)
    n = len(faces)
    face_region = np.full(n, -1, dtype=np.int64)
    empty = np.zeros((0, max_corners), dtype=np.int64)
    if n < min_faces:
        return face_region, empty
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    tri = unit[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(cross, axis=1)
    good = length > 1e-14
    normal = np.where(good[:, None], cross / np.where(good, length, 1.0)[:, None], 0.0)
    candidate = _plane_candidates(unit, faces, normal, good, min_faces)
    if not candidate.any():
        return face_region, empty
    f, g = _coplanar_pairs(unit, faces, normal, face_part, candidate)
    graph = coo_matrix((np.ones(len(f)), (f, g)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    size = np.bincount(label, minlength=n)
    by_label = np.argsort(label, kind="stable")
    first = np.concatenate([[0], np.cumsum(size)[:-1]])
    regions = []
    for comp in np.flatnonzero(size >= min_faces):
        # (only good candidate faces are paired: a component of several is good)
        members = by_label[first[comp]:first[comp] + size[comp]]
        m = normal[members[0]]
        verts = np.unique(faces[members])
        pts = unit[verts]
        height = pts @ m
        if height.max() - height.min() > PLANE_TOLERANCE:
            continue
        # a basis (e1, e2) of the plane with e1 x e2 = m
        a = np.array([1.0, 0.0, 0.0]) if abs(m[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = a - (a @ m) * m
        e1 /= math.sqrt(e1 @ e1)
        e2 = np.array([m[1] * e1[2] - m[2] * e1[1], m[2] * e1[0] - m[0] * e1[2],
                       m[0] * e1[1] - m[1] * e1[0]])
        q = np.column_stack([pts @ e1, pts @ e2])
        hull = _hull_2d(q)
        if len(hull) < 3 or len(hull) > max_corners:
            continue
        h = q[hull]
        hull_area = 0.5 * np.sum(h[:, 0] * np.roll(h[:, 1], -1) - np.roll(h[:, 0], -1) * h[:, 1])
        area = 0.5 * length[members].sum()
        if hull_area <= 0.0 or abs(hull_area - area) > AREA_TOLERANCE * hull_area:
            continue
        face_region[members] = len(regions)
        row = np.full(max_corners, -1, dtype=np.int64)
        row[:len(hull)] = verts[hull]
        regions.append(row)
    return face_region, (np.array(regions, dtype=np.int64) if regions else empty)


def polygon_fans(polygon_node, polygon_corners, node_count):
    """The fan triangles of polygon nodes, from the tree's topology alone:
    their corners' vertex indices ``(T, 3)`` (each polygon's fan from its
    first corner), the polygon each belongs to ``(T,)``, and per node the
    first fan triangle and their count ``(N,)`` (0 for a node that is no
    polygon)."""
    corners = np.asarray(polygon_corners, dtype=np.int64)
    counts = np.maximum((corners >= 0).sum(axis=1) - 2, 0)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    owner = np.repeat(np.arange(len(counts)), counts)
    k = np.arange(int(counts.sum())) - start[owner] + 1
    vertices = corners[owner[:, None], np.column_stack([np.zeros_like(k), k, k + 1])]
    first = np.zeros(node_count, dtype=np.int64)
    fans = np.zeros(node_count, dtype=np.int64)
    first[polygon_node] = start
    fans[polygon_node] = counts
    return vertices.reshape(-1, 3), owner, first, fans
