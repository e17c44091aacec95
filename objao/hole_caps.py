"""Caps over a mesh's holes, as occluders only.

The hierarchy and the exact method count front-facing occluders alone. A ray
that enters a hole of an otherwise closed surface (a scan's missing base)
meets the inside of that surface, whose faces turn their backs to it, so
those methods see open sky where ray tracing sees the inside: on the Stanford
bunny the vertices within five edges of its five holes (5 % of them) came out
too light by 0.015-0.08 and held a third of its whole error. A cap stands for that inside: a cone
of triangles from the hole's rim to an apex sunk into the surface, facing
out, so that whatever looks into the hole from outside meets it. A flat cap
over a jagged rim rises above the rim's own tangent planes in places and
darkened the rim by 0.13 (ray traced against the true mesh); sunk by the
rim's mean radius, the ray-traced AO of the capped bunny equals the true
mesh's (MAE 0.0035 on 4000 vertices either way). Deeper it began to poke out
of the body (1.5 radii: bias -0.0012).

A hole is capped only where it opens onto the inside of a surface: a ray from
its centre, inwards, must first meet the back of a face of the same part (an
open sheet, a bowl seen from inside, a tube open at both ends are not capped;
nor is an opening whose centre lies inside another part, as the mouths of
nested shells cut through the shells within them), and the cap must be small
against its part's area (at most ``MAX_CAP_SHARE``: a plane's border or a
bowl's rim is not a hole). The apex sinks by the rim's mean radius, or half
the way to that face when that is nearer. A cap closes no part: the inside
test sees the mesh as it is.

Caps are occluders only: no receiver is added, none is moved, and the user's
vertices keep their order. Their apexes follow the rim in every frame
(:meth:`HoleCaps.occluder_vertices`).
"""
import numpy as np

from ._numba import jit_parallel, jit_serial, prange
from .geometry import _weld_labels, bounding_diagonal, mesh_parts

__all__ = ["HoleCaps", "find_hole_caps", "solver_caps", "occluder_vertices", "occluder_faces",
           "boundary_loops", "MAX_CAP_SHARE", "CAP_DEPTH"]

# a cap's area against its part's: above this the opening is the part's
# border (a plane, a bowl's rim), not a hole in it
MAX_CAP_SHARE = 0.25
# the apex's depth below the rim's centre, in rim radii (see the module's
# docstring for the measurement behind it)
CAP_DEPTH = 1.0
# holes ray-tested at most (the largest first): each test is O(F)
MAX_TESTED = 256


@jit_serial
def _walk_loops(start, end, n_vertices):
    """Cycles of boundary half-edges (``start[k] -> end[k]``, welded vertex
    labels), each half-edge followed by the one leaving its end. A vertex
    that more than one boundary half-edge leaves (the rims of two holes
    touching there) makes its cycles ambiguous: they are left out. Returns
    each half-edge's loop (-1: none) and the half-edges in loop order."""
    count = len(start)
    leaving = np.full(n_vertices, -1, dtype=np.int64)
    for k in range(count):
        a = start[k]
        leaving[a] = k if leaving[a] == -1 else -2
    loop_of = np.full(count, -1, dtype=np.int64)
    order = np.empty(count, dtype=np.int64)
    n_order = 0
    n_loops = 0
    seen = np.zeros(count, dtype=np.bool_)
    for k0 in range(count):
        if seen[k0]:
            continue
        first = n_order
        k = k0
        ok = True
        while True:
            seen[k] = True
            order[n_order] = k
            n_order += 1
            nxt = leaving[end[k]]
            if nxt < 0:
                ok = False
                break
            if nxt == k0:
                break
            if seen[nxt]:
                ok = False
                break
            k = nxt
        if ok and n_order - first >= 3:
            for j in range(first, n_order):
                loop_of[order[j]] = n_loops
            n_loops += 1
        else:
            n_order = first
    return loop_of, order[:n_order]


@jit_serial
def _buckets(start, end, n_vertices):
    """The half-edges bucketed by their start: each vertex's slice
    ``first[v]:first[v + 1]`` of their ends and ids (32-bit, so that the
    buckets stay in cache)."""
    count = len(start)
    first = np.zeros(n_vertices + 1, dtype=np.int32)
    for k in range(count):
        first[start[k] + 1] += 1
    for v in range(n_vertices):
        first[v + 1] += first[v]
    fill = first[:-1].copy()
    target = np.empty(count, dtype=np.int32)
    edge = np.empty(count, dtype=np.int32)
    for k in range(count):
        j = fill[start[k]]
        target[j] = end[k]
        edge[j] = k
        fill[start[k]] += 1
    return first, target, edge


@jit_parallel
def _bucket_uses(first, target, edge):
    """For each half-edge a -> b, the half-edges a -> b and b -> a: each
    vertex's bucket scanned, and its neighbours' (one slot per half-edge)."""
    uses = np.zeros(len(target), dtype=np.int32)
    for a in prange(len(first) - 1):
        for j in range(first[a], first[a + 1]):
            b = target[j]
            u = 0
            for i in range(first[a], first[a + 1]):
                u += target[i] == b
            for i in range(first[b], first[b + 1]):
                u += target[i] == a
            uses[edge[j]] = u
    return uses


def _edge_uses(start, end, n_vertices):
    """How many half-edges join each half-edge's two ends, either way. O(F):
    on igea (806k half-edges) 31 ms on 2 threads, where a sort of the edges
    took 160 ms."""
    return _bucket_uses(*_buckets(start, end, n_vertices))


def _half_edges(faces):
    return (np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]]),
            np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]]))


def boundary_loops(vertices, faces):
    """The holes' rims: closed cycles of boundary edges (an edge of exactly
    one face, coincident vertices welded so that a seam is not a hole).

    Returns
    -------
    list of (k, 3) int64 arrays
        Each rim's half-edges ``(a, b)`` in the user's vertex numbering, as
        their faces run them, in order round the rim, and the face of each.
    """
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return []
    a, b = _half_edges(faces)
    raw = np.flatnonzero((_edge_uses(a, b, len(vertices)) == 1) & (a != b))
    if len(raw) == 0:
        return []  # no boundary edge even before welding (closed meshes: no weld)
    # welding only joins edges, so the boundary after it is among these, and
    # a seam's two sides are both on it: only its vertices are welded (a
    # boundary edge that welds onto an interior one, a non-manifold join,
    # stays a boundary edge)
    ends = np.unique(np.concatenate([a[raw], b[raw]]))
    label = np.full(len(vertices), -1, dtype=np.int64)
    label[ends] = _weld_labels(np.asarray(vertices, dtype=np.float64)[ends])
    wa, wb = label[a[raw]], label[b[raw]]
    keep = wa != wb
    raw, wa, wb = raw[keep], wa[keep], wb[keep]
    n = len(ends)
    border = raw[_edge_uses(wa, wb, n) == 1]
    wa, wb = label[a[border]], label[b[border]]
    face = border % len(faces)
    a, b = a[border], b[border]
    if len(a) == 0:
        return []
    loop_of, order = _walk_loops(wa, wb, n)
    loops = []
    if len(order):
        ids = loop_of[order]
        cuts = np.flatnonzero(np.diff(ids)) + 1
        for run in np.split(order, cuts):
            loops.append(np.column_stack([a[run], b[run], face[run]]))
    return loops


@jit_serial
def _first_hit(origin, direction, tri, t_min):
    """The nearest face hit by a ray beyond ``t_min`` (Moller-Trumbore):
    its distance (inf: none), the face (-1: none) and whether the ray meets
    its back."""
    best = np.inf
    face = -1
    back = False
    ox, oy, oz = origin[0], origin[1], origin[2]
    dx, dy, dz = direction[0], direction[1], direction[2]
    for f in range(tri.shape[0]):
        e1x = tri[f, 1, 0] - tri[f, 0, 0]
        e1y = tri[f, 1, 1] - tri[f, 0, 1]
        e1z = tri[f, 1, 2] - tri[f, 0, 2]
        e2x = tri[f, 2, 0] - tri[f, 0, 0]
        e2y = tri[f, 2, 1] - tri[f, 0, 1]
        e2z = tri[f, 2, 2] - tri[f, 0, 2]
        px = dy * e2z - dz * e2y
        py = dz * e2x - dx * e2z
        pz = dx * e2y - dy * e2x
        det = e1x * px + e1y * py + e1z * pz
        if det == 0.0:
            continue
        inv = 1.0 / det
        sx, sy, sz = ox - tri[f, 0, 0], oy - tri[f, 0, 1], oz - tri[f, 0, 2]
        u = (sx * px + sy * py + sz * pz) * inv
        if u < 0.0 or u > 1.0:
            continue
        qx = sy * e1z - sz * e1y
        qy = sz * e1x - sx * e1z
        qz = sx * e1y - sy * e1x
        v = (dx * qx + dy * qy + dz * qz) * inv
        if v < 0.0 or u + v > 1.0:
            continue
        t = (e2x * qx + e2y * qy + e2z * qz) * inv
        if t > t_min and t < best:
            best = t
            face = f
            # the face's normal is e1 x e2; the ray meets its back where they
            # point the same way (det = -d . (e1 x e2) < 0)
            back = det < 0.0
    return best, face, back


def _rim_frames(vertices, a, b, loop_id, n_loops):
    """Each rim's centre, mean radius and unit normal (that of its flat cap,
    facing as the surface faces), for positions ``vertices``."""
    pa = vertices[a]
    pb = vertices[b]
    count = np.bincount(loop_id, minlength=n_loops).astype(np.float64)
    centre = np.column_stack([np.bincount(loop_id, weights=pa[:, k], minlength=n_loops)
                              for k in range(3)]) / count[:, None]
    radius = np.bincount(loop_id, weights=np.linalg.norm(pa - centre[loop_id], axis=1),
                         minlength=n_loops) / count
    # the flat cap's triangles (b, a, centre) continue the surface's orientation
    c = centre[loop_id]
    cross = 0.5 * np.cross(pa - pb, c - pb)
    area = np.column_stack([np.bincount(loop_id, weights=cross[:, k], minlength=n_loops)
                            for k in range(3)])
    length = np.linalg.norm(area, axis=1)
    normal = np.divide(area, length[:, None], out=np.zeros_like(area),
                       where=length[:, None] > 0.0)
    return centre, radius, normal, length


class HoleCaps:
    """Caps over a mesh's holes (see the module's docstring): cone
    triangles from each rim to an apex, appended as occluders.

    Attributes
    ----------
    count : int
        Holes capped.
    faces : (M, 3) int64
        The caps' triangles, indexing the user's vertices followed by the
        ``count`` apexes.
    rim_faces : (M,) int64
        The mesh's face on the other side of each cap triangle's rim edge.
    """

    def __init__(self, n_vertices, rims, depth):
        self.n_vertices = int(n_vertices)
        self.count = len(rims)
        self._a = np.concatenate([r[:, 0] for r in rims])
        self._b = np.concatenate([r[:, 1] for r in rims])
        self._loop = np.repeat(np.arange(self.count), [len(r) for r in rims])
        self.rim_faces = np.concatenate([r[:, 2] for r in rims])
        self.depth = np.asarray(depth, dtype=np.float64)
        apex = self.n_vertices + self._loop
        self.faces = np.column_stack([self._b, self._a, apex]).astype(np.int64)

    def apexes(self, vertices):
        """The apexes for positions ``vertices`` (V, 3): each rim's centre,
        sunk along its normal by its depth in rim radii."""
        centre, radius, normal, _ = _rim_frames(np.asarray(vertices, dtype=np.float64),
                                                self._a, self._b, self._loop, self.count)
        return centre - (self.depth * radius)[:, None] * normal

    def occluder_vertices(self, vertices):
        """``vertices`` followed by the apexes."""
        vertices = np.asarray(vertices, dtype=np.float64)
        return np.concatenate([vertices, self.apexes(vertices)])

    def occluder_faces(self, faces):
        """``faces`` followed by the caps' triangles."""
        return np.concatenate([np.asarray(faces, dtype=np.int64), self.faces])

    def closed_mask(self, closed):
        """A closed-part mask of the mesh's faces (F,) extended to the caps:
        a cap closes no part, and is closed where the part it caps is."""
        closed = np.asarray(closed, dtype=bool)
        return np.concatenate([closed, closed[self.rim_faces]])


def find_hole_caps(vertices, faces, max_share=MAX_CAP_SHARE, depth=CAP_DEPTH):
    """The caps that a mesh's holes need (see the module's docstring), or
    None when it has none.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    max_share : float
        Largest cap area, as a share of its part's area.
    depth : float
        The apex's depth below the rim's centre, in rim radii.

    Returns
    -------
    HoleCaps or None
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    rims = boundary_loops(vertices, faces)
    if not rims:
        return None
    a = np.concatenate([r[:, 0] for r in rims])
    b = np.concatenate([r[:, 1] for r in rims])
    loop = np.repeat(np.arange(len(rims)), [len(r) for r in rims])
    centre, radius, normal, cap_area = _rim_frames(vertices, a, b, loop, len(rims))
    # each rim's part, and that part's area
    tri = vertices[faces]
    vector_area = 0.5 * np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face_part, _ = mesh_parts(vertices, faces, face_vector_area=vector_area)
    face_area = np.linalg.norm(vector_area, axis=1)
    part_area = np.bincount(face_part, weights=face_area)
    rim_part = face_part[np.array([r[0, 2] for r in rims], dtype=np.int64)]
    small = (cap_area > 0.0) & (radius > 0.0) & (cap_area <= max_share * part_area[rim_part])
    candidates = np.flatnonzero(small)
    candidates = candidates[np.argsort(-cap_area[candidates], kind="stable")][:MAX_TESTED]
    t_min = 1e-6 * bounding_diagonal(vertices)
    tri = np.ascontiguousarray(tri)
    kept, sink = [], []
    for k in sorted(candidates):
        t, face, back = _first_hit(centre[k], -normal[k], tri, t_min)
        # the back of the rim's own part: a ray from an opening that starts
        # inside another part (a shell's mouth cutting through the shell
        # within it) meets the back of that part's faces, where no cap belongs
        if face >= 0 and back and face_part[face] == rim_part[k]:
            kept.append(k)
            sink.append(min(depth, 0.5 * t / radius[k]))
    if not kept:
        return None
    return HoleCaps(len(vertices), [rims[k] for k in kept], sink)


def solver_caps(vertices, faces, enabled=True, max_distance=None, visibility="cells"):
    """The caps a solver of these settings uses, or None: none when they are
    off, with a distance limit (a cap stands for the inside seen through a
    hole at whatever distance it lies, so it would count what lies beyond)
    or with Bunnell's visibility (whose weights are the mesh's own vertices');
    else :func:`find_hole_caps`."""
    if not enabled or max_distance is not None or visibility == "bunnell":
        return None
    return find_hole_caps(vertices, faces)


def occluder_vertices(caps, vertices):
    """The occluders' vertices for positions ``vertices``: the same, and the
    apexes of ``caps`` (None: no caps) after them."""
    return vertices if caps is None else caps.occluder_vertices(vertices)


def occluder_faces(caps, faces):
    """The occluders' faces: ``faces``, and the caps' triangles after them."""
    return faces if caps is None else caps.occluder_faces(faces)
