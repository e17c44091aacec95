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

from .._numba import jit_serial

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


@jit_serial
def _face_planes(unit, faces):
    """Each face's doubled area (the length of its corners' cross product),
    unit normal (0 where degenerate) and whether it is not degenerate."""
    n = len(faces)
    length = np.empty(n)
    normal = np.zeros((n, 3))
    good = np.zeros(n, dtype=np.bool_)
    for f in range(n):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        e1x, e1y, e1z = unit[b, 0] - unit[a, 0], unit[b, 1] - unit[a, 1], unit[b, 2] - unit[a, 2]
        e2x, e2y, e2z = unit[c, 0] - unit[a, 0], unit[c, 1] - unit[a, 1], unit[c, 2] - unit[a, 2]
        gx = e1y * e2z - e1z * e2y
        gy = e1z * e2x - e1x * e2z
        gz = e1x * e2y - e1y * e2x
        g = math.sqrt(gx * gx + gy * gy + gz * gz)
        length[f] = g
        if g > 1e-14:
            good[f] = True
            normal[f, 0] = gx / g
            normal[f, 1] = gy / g
            normal[f, 2] = gz / g
    return length, normal, good


@jit_serial
def _plane_candidates(unit, faces, normal, good, min_faces):
    """Faces whose plane (normal and offset, rounded to 1e-6) at least
    ``min_faces`` faces share: the others lie in no region. Rounding may part
    one plane's faces into two keys, which loses a region, never makes one.
    The planes are counted in a hash table (open addressing on the four
    rounded integers): np.unique's sort of them took 27-42 ms on igea's 268k
    faces, which have no region."""
    n = len(faces)
    capacity = 16
    while capacity < 2 * n:
        capacity *= 2
    # one 64-bit fingerprint per plane, as the sort counted them (a collision
    # only adds candidates); the small table stays in cache
    table = np.zeros(capacity, dtype=np.int64)
    count = np.zeros(capacity, dtype=np.int32)
    slot = np.full(n, -1, dtype=np.int64)
    for f in range(n):
        if not good[f]:
            continue
        o = faces[f, 0]
        offset = unit[o, 0] * normal[f, 0] + unit[o, 1] * normal[f, 1] + unit[o, 2] * normal[f, 2]
        k0 = np.int64(np.rint(normal[f, 0] * 1e6))
        k1 = np.int64(np.rint(normal[f, 1] * 1e6))
        k2 = np.int64(np.rint(normal[f, 2] * 1e6))
        k3 = np.int64(np.rint(offset * 1e6))
        key = (k0 * 1000003 + k1) * 998244353 + k2 * 1000033 + k3
        # splitmix64's finaliser spreads the key over the table's bits
        z = np.uint64(key) + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
        h = np.int64(z & np.uint64(capacity - 1))
        while count[h] > 0 and table[h] != key:
            h = (h + 1) & (capacity - 1)
        table[h] = key
        count[h] += 1
        slot[f] = h
    out = np.zeros(n, dtype=np.bool_)
    for f in range(n):
        out[f] = slot[f] >= 0 and count[slot[f]] >= min_faces
    return out


@jit_serial
def _coplanar_pairs(unit, faces, normal, face_part, candidate):
    """Pairs ``(f, g)``, ``f < g``, of candidate faces that share an edge
    (used by exactly these two candidates, in opposite directions), lie in one
    plane (g's corners on f's plane) and face the same way. Each vertex's
    candidate faces are listed by a counting sort, and an edge's users are
    found among its first vertex's faces (a numpy sort of all half-edges took
    10-18 ms on the CAD scenes)."""
    n_vertices = len(unit)
    start = np.zeros(n_vertices + 1, dtype=np.int64)
    for f in range(len(faces)):
        if candidate[f]:
            for c in range(3):
                start[faces[f, c] + 1] += 1
    for v in range(n_vertices):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    listed = np.empty(start[n_vertices], dtype=np.int64)
    for f in range(len(faces)):
        if candidate[f]:
            for c in range(3):
                v = faces[f, c]
                listed[fill[v]] = f
                fill[v] += 1
    first = np.empty(3 * len(faces), dtype=np.int64)
    second = np.empty(3 * len(faces), dtype=np.int64)
    found = 0
    for f in range(len(faces)):
        if not candidate[f]:
            continue
        for c in range(3):
            a, b = faces[f, c], faces[f, (c + 1) % 3]
            users = 1
            partner = -1
            opposite = False
            for k in range(start[a], start[a + 1]):
                g = listed[k]
                if g == f:
                    continue
                for e in range(3):
                    if faces[g, e] == a and faces[g, (e + 1) % 3] == b:
                        users += 1
                    elif faces[g, e] == b and faces[g, (e + 1) % 3] == a:
                        users += 1
                        partner = g
                        opposite = True
            if users != 2 or not opposite or partner < f or face_part[partner] != face_part[f]:
                continue
            g = partner
            if (normal[f, 0] * normal[g, 0] + normal[f, 1] * normal[g, 1]
                    + normal[f, 2] * normal[g, 2]) <= 1.0 - _NORMAL_TOLERANCE:
                continue
            o = faces[f, 0]
            flat = True
            for e in range(3):
                w = faces[g, e]
                off = ((unit[w, 0] - unit[o, 0]) * normal[f, 0]
                       + (unit[w, 1] - unit[o, 1]) * normal[f, 1]
                       + (unit[w, 2] - unit[o, 2]) * normal[f, 2])
                flat = flat and abs(off) <= PLANE_TOLERANCE
            if flat:
                first[found] = f
                second[found] = g
                found += 1
    return first[:found], second[:found]


@jit_serial(inline=True)
def _chain_push(chain, top, floor, p, qx, qy, tol):
    """Push point p on a monotone chain of ``top`` points, first popping those
    (down to ``floor`` points) where the chain does not turn left by more
    than ``tol``; returns the new length."""
    while top >= floor:
        o, a = chain[top - 2], chain[top - 1]
        if (qx[a] - qx[o]) * (qy[p] - qy[o]) - (qy[a] - qy[o]) * (qx[p] - qx[o]) > tol:
            break
        top -= 1
    chain[top] = p
    return top + 1


@jit_serial
def _region_polygons(unit, faces, normal, length, by_label, first, size, components,
                     max_corners, face_region, corners):
    """The polygon of each component of coplanar faces (``components``: labels
    of at least the fewest faces; a label's faces are
    ``by_label[first[c]:first[c] + size[c]]``) where it is a region: flat to
    PLANE_TOLERANCE, a convex hull of 3 to ``max_corners`` corners (a monotone
    chain that drops corners which turn by no more than rounding) whose area
    is the faces' to AREA_TOLERANCE. Writes ``face_region`` and the rows of
    ``corners`` (counter-clockwise about the faces' normal, from the corner of
    least (e1, e2)); returns the number of regions. One Python loop per
    component with scipy's Qhull took 60-130 ms on the CAD scenes."""
    stamp = np.full(len(unit), -1, dtype=np.int64)
    verts = np.empty(len(unit), dtype=np.int64)
    qx = np.empty(len(unit))
    qy = np.empty(len(unit))
    chain = np.empty(2 * len(unit) + 2, dtype=np.int64)
    n_regions = 0
    for comp in components:
        begin = first[comp]
        count = size[comp]
        m0 = normal[by_label[begin], 0]
        m1 = normal[by_label[begin], 1]
        m2 = normal[by_label[begin], 2]
        nv = 0
        area = 0.0
        for k in range(begin, begin + count):
            face = by_label[k]
            area += 0.5 * length[face]
            for c in range(3):
                v = faces[face, c]
                if stamp[v] != comp:
                    stamp[v] = comp
                    verts[nv] = v
                    nv += 1
        lo = np.inf
        hi = -np.inf
        for j in range(nv):
            h = unit[verts[j], 0] * m0 + unit[verts[j], 1] * m1 + unit[verts[j], 2] * m2
            lo = min(lo, h)
            hi = max(hi, h)
        if hi - lo > PLANE_TOLERANCE:
            continue
        # a basis (e1, e2) of the plane with e1 x e2 = m
        ax, ay = (1.0, 0.0) if abs(m0) < 0.9 else (0.0, 1.0)
        dot = ax * m0 + ay * m1
        e10, e11, e12 = ax - dot * m0, ay - dot * m1, -dot * m2
        norm = math.sqrt(e10 * e10 + e11 * e11 + e12 * e12)
        e10, e11, e12 = e10 / norm, e11 / norm, e12 / norm
        e20 = m1 * e12 - m2 * e11
        e21 = m2 * e10 - m0 * e12
        e22 = m0 * e11 - m1 * e10
        for j in range(nv):
            x, y, z = unit[verts[j], 0], unit[verts[j], 1], unit[verts[j], 2]
            qx[j] = x * e10 + y * e11 + z * e12
            qy[j] = x * e20 + y * e21 + z * e22
        # lexicographic order (x, then y): two stable sorts
        by_y = np.argsort(qy[:nv], kind="mergesort")
        order = by_y[np.argsort(qx[:nv][by_y], kind="mergesort")]
        span = max(qx[order[nv - 1]] - qx[order[0]], np.max(qy[:nv]) - np.min(qy[:nv]))
        tol = 1e-12 * span * span
        # Andrew's monotone chain: the lower hull left to right, then the
        # upper back, which keeps the lower's points (the last point closes it)
        top = 0
        for j in range(nv):
            top = _chain_push(chain, top, 2, order[j], qx, qy, tol)
        lower = top + 1
        for j in range(nv - 2, -1, -1):
            top = _chain_push(chain, top, lower, order[j], qx, qy, tol)
        n_hull = top - 1
        if n_hull < 3 or n_hull > max_corners:
            continue
        hull_area = 0.0
        for j in range(n_hull):
            a, b = chain[j], chain[(j + 1) % n_hull]
            hull_area += qx[a] * qy[b] - qx[b] * qy[a]
        hull_area *= 0.5
        if not hull_area > 0.0 or abs(hull_area - area) > AREA_TOLERANCE * hull_area:
            continue
        for k in range(begin, begin + count):
            face_region[by_label[k]] = n_regions
        for j in range(n_hull):
            corners[n_regions, j] = verts[chain[j]]
        n_regions += 1
    return n_regions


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

    unit = np.ascontiguousarray(unit, dtype=np.float64)
    length, normal, good = _face_planes(unit, faces)
    candidate = _plane_candidates(unit, faces, normal, good, int(min_faces))
    if not candidate.any():
        return face_region, empty
    f, g = _coplanar_pairs(unit, faces, normal, face_part, candidate)
    graph = coo_matrix((np.ones(len(f)), (f, g)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    size = np.bincount(label, minlength=n)
    by_label = np.argsort(label, kind="stable")
    first = np.concatenate([[0], np.cumsum(size)[:-1]])
    corners = np.full((int(np.count_nonzero(size >= min_faces)), max_corners), -1,
                      dtype=np.int64)
    found = _region_polygons(unit, faces, normal, length,
                             by_label, first, size, np.flatnonzero(size >= min_faces),
                             max_corners, face_region, corners)
    return face_region, corners[:found]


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
