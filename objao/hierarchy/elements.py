"""Occluder elements: the mesh's faces, thin ones cut into compact pieces.

The near field evaluates an element exactly out to about ``sqrt(opening_eps)``
times its bounding radius ``R``. Where a surface is tessellated into slivers
(CAD export: fans from one corner across a whole face, strips of two long
triangles along a wall), each sliver is exact for every receiver along its
whole length, and a receiver in a field of slivers of length ``L`` and width
``h`` evaluates about ``12 L / h`` of them exactly, however small they are: a
similar subdivision (halving edges) keeps that ratio. Cutting the slivers
*across*, into pieces about as long as they are wide, brings it down to what a
mesh of well-shaped triangles costs.

A face is cut in two steps:

* its altitude onto the longest edge splits it into two right triangles;
* a right triangle whose long leg is more than ``aspect`` times its short leg
  is cut by lines parallel to the short leg into ``k`` slabs of equal length
  (the first a small triangle at the sharp corner, the others quadrilaterals
  of two triangles each), no slab shorter than ``min_length``.

The slabs are as wide as the face is there, so those near a sharp corner
stay thin (like the face, only shorter); the others are compact. (Slabs whose
length grows with the width, geometrically from the corner, would make those
compact too, at the price of more pieces; not done.)

Optionally (``max_edge``) faces are first halved along their longest edge
until no edge is longer (a similar subdivision: it bounds the size of fat
triangles, not their shape).

Every element is a face index and the barycentric coordinates of its three
corners in that face (the identity for a face left whole); corners keep the
face's winding. A corner shared by two pieces has the same coordinates in
both and is computed bit for bit the same from either, and the pieces tile
their face: areas, form factors and solid angles add up over a face's pieces
as over the face (to rounding; tested). Only the occluder side is cut:
receivers stay the caller's vertices.
"""
import numpy as np

__all__ = ["occluder_elements", "element_corners", "element_centres", "vertex_spacing"]

# longest-edge halving halves an element's longest edge at least every two
# rounds: 2 * 60 rounds reach any ratio a float64 can hold
_MAX_ROUNDS = 120
# most slabs a right triangle is cut into
MAX_SLABS = 64


def vertex_spacing(vertices, faces, face_area=None):
    """The edge length of a uniform mesh with the same area and vertex count:
    ``sqrt(area / V)`` over the referenced vertices (0 for no area)."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if face_area is None:
        tri = vertices[faces]
        face_area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        face_area *= 0.5
    area = np.asarray(face_area)
    used = np.count_nonzero(np.bincount(faces.ravel(), minlength=len(vertices)))
    return float(np.sqrt(area.sum() / max(used, 1)))


def element_corners(vertices, faces, element_face, bary):
    """Corner positions (E, 3, 3) of elements, as the refit computes them."""
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)[element_face]]
    b = np.asarray(bary)
    return (b[:, :, 0, None] * corners[:, None, 0] + b[:, :, 1, None] * corners[:, None, 1]
            + b[:, :, 2, None] * corners[:, None, 2])


def element_centres(vertices, faces, element_face, bary):
    """Centroids (E, 3) of elements (the faces' own where nothing is cut)."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if len(element_face) == len(faces):  # nothing cut: the identity
        return vertices[faces].mean(axis=1)
    w = np.asarray(bary).mean(axis=1)          # the centroid's barycentric coordinates
    corners = vertices[faces[element_face]]
    return np.einsum("ej,ejk->ek", w, corners)


def _halve_long(corners, face, bary, max_edge):
    """Longest-edge halving of elements with an edge over ``max_edge``."""
    limit2 = float(max_edge) ** 2
    done_face, done_bary = [], []
    for _ in range(_MAX_ROUNDS):
        pos = np.einsum("ecj,ejk->eck", bary, corners[face])
        edge = pos[:, [1, 2, 0]] - pos
        len2 = np.einsum("eck,eck->ec", edge, edge)
        k = np.argmax(len2, axis=1)
        long = len2[np.arange(len(k)), k] > limit2
        done_face.append(face[~long])
        done_bary.append(bary[~long])
        if not long.any():
            break
        face, bary, k = face[long], bary[long], k[long]
        r = np.arange(len(face))
        a, b, c = bary[r, k], bary[r, (k + 1) % 3], bary[r, (k + 2) % 3]
        mid = 0.5 * (a + b)
        face = np.concatenate([face, face])
        bary = np.concatenate([np.stack([a, mid, c], axis=1), np.stack([mid, b, c], axis=1)])
    return np.concatenate(done_face), np.concatenate(done_bary)


def _slabs(x, p, y, k, flip):
    """Pieces of right triangles (x, p, y) (right angle at p, long leg x-p),
    ``k`` slabs each, as barycentric corner triples; ``flip`` reverses the
    winding (where (x, p, y) runs against the face's)."""
    out, owner = [], []
    for kk in np.unique(k):
        sel = np.flatnonzero(k == kk)
        s = np.arange(kk + 1) / kk
        leg = x[sel, None] + s[None, :, None] * (p[sel] - x[sel])[:, None]      # on x-p
        hyp = x[sel, None] + s[None, :, None] * (y[sel] - x[sel])[:, None]      # on x-y
        # the ends exactly, so that corners shared with the other half and the
        # face's own corners are the same numbers (x + (p - x) need not be p)
        leg[:, -1] = p[sel]
        hyp[:, -1] = y[sel]
        pieces = [np.stack([x[sel], leg[:, 1], hyp[:, 1]], axis=1)[:, None]]
        if kk > 1:
            q0, q1 = leg[:, 1:-1], leg[:, 2:]
            q3, q2 = hyp[:, 1:-1], hyp[:, 2:]
            pieces.append(np.stack([q0, q1, q2], axis=2))
            pieces.append(np.stack([q0, q2, q3], axis=2))
        tri = np.concatenate(pieces, axis=1)                    # (n, 2k - 1, 3, 3)
        tri = np.where(flip[sel, None, None, None], tri[:, :, ::-1], tri)
        out.append(tri.reshape(-1, 3, 3))
        owner.append(np.repeat(sel, 2 * kk - 1))
    return np.concatenate(out), np.concatenate(owner)


def _cut_thin(corners, face, bary, aspect, min_length):
    """Cut elements across their length into pieces of bounded aspect."""
    pos = np.einsum("ecj,ejk->eck", bary, corners[face])
    edge = pos[:, [1, 2, 0]] - pos
    len2 = np.einsum("eck,eck->ec", edge, edge)
    k = np.argmax(len2, axis=1)
    r = np.arange(len(face))
    a, b, c = pos[r, k], pos[r, (k + 1) % 3], pos[r, (k + 2) % 3]
    ab = b - a
    L2 = len2[r, k]
    t = np.where(L2 > 0, np.einsum("ek,ek->e", c - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    L = np.sqrt(L2)
    h = np.linalg.norm(c - (a + t[:, None] * ab), axis=1)
    # the two right triangles: (a, p, c) with legs t L and h, (p, b, c) with
    # (1 - t) L and h
    u = np.stack([t * L, (1 - t) * L], axis=1)
    lo = np.minimum(u, h[:, None])
    hi = np.maximum(u, h[:, None])
    with np.errstate(divide="ignore", invalid="ignore"):
        want = np.ceil(hi / np.maximum(aspect * lo, min_length))
    want = np.where(np.isfinite(want), want, 1).clip(1, MAX_SLABS).astype(np.int64)
    cut = (want > 1).any(axis=1) & (h > 0) & (L > 0)
    keep_face, keep_bary = [face[~cut]], [bary[~cut]]
    if cut.any():
        sel = np.flatnonzero(cut)
        ba, bb, bc = bary[sel, k[sel]], bary[sel, (k[sel] + 1) % 3], bary[sel, (k[sel] + 2) % 3]
        bp = (1 - t[sel, None]) * ba + t[sel, None] * bb
        parts = []
        for side, (first, last) in enumerate(((ba, bc), (bb, bc))):
            # right triangle (first, p, last) with the right angle at p; the
            # face's winding runs a -> p -> c and c -> p -> b
            legs = u[sel, side]
            nonzero = legs > 0
            long_leg = legs >= h[sel]
            x = np.where(long_leg[:, None], first, last)
            y = np.where(long_leg[:, None], last, first)
            # (x, p, y) runs with the face's winding when x precedes p in it:
            # x = a on the first side, x = c on the second
            flip = long_leg if side == 1 else ~long_leg
            idx = np.flatnonzero(nonzero)
            pieces, owner = _slabs(x[idx], bp[idx], y[idx], want[sel[idx], side], flip[idx])
            parts.append((face[sel[idx[owner]]], pieces))
        keep_face += [p[0] for p in parts]
        keep_bary += [p[1] for p in parts]
    return np.concatenate(keep_face), np.concatenate(keep_bary)


def occluder_elements(vertices, faces, aspect=4.0, min_length=0.0, max_edge=np.inf,
                      max_elements=None):
    """Faces with thin ones cut into compact pieces.

    Parameters
    ----------
    vertices : (V, 3) float
        Positions the shapes are measured at (the rest pose).
    faces : (F, 3) int
    aspect : float
        Right triangles (halves of a face at its altitude) with a long leg more
        than this many times the short one are cut across (inf: never).
    min_length : float
        No slab is cut shorter than this.
    max_edge : float
        Faces are first halved until no edge is longer (inf: never).
    max_elements : int, optional
        Give up (return None) when the cut would make more elements.

    Returns
    -------
    element_face : (E,) int64
        The face of each element, ascending (a face's pieces are adjacent).
    bary : (E, 3, 3) float64
        ``bary[e, c]`` the barycentric coordinates, in face ``element_face[e]``,
        of element ``e``'s corner ``c``; corners keep the face's winding.
    None when ``max_elements`` would be exceeded.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    n = len(faces)
    face = np.arange(n, dtype=np.int64)
    bary = np.broadcast_to(np.eye(3), (n, 3, 3))
    if n == 0 or not (np.isfinite(aspect) or np.isfinite(max_edge)):
        return face, bary.copy()
    corners = vertices[faces]
    if np.isfinite(max_edge) and max_edge > 0:
        face, bary = _halve_long(corners, face, bary, max_edge)
        if max_elements is not None and len(face) > max_elements:
            return None
    if np.isfinite(aspect) and aspect > 0:
        face, bary = _cut_thin(corners, face, bary, float(aspect), float(min_length))
        if max_elements is not None and len(face) > max_elements:
            return None
    if len(face) == n:
        return np.arange(n, dtype=np.int64), np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    order = np.argsort(face, kind="stable")
    return face[order], np.ascontiguousarray(bary[order])
