"""From a mesh's vertices to receivers, and from covers to AO: the two ends
that every method and the scenes share.

:func:`prepare_receivers` gives each vertex's receiver point (pushed out along
its normal by the offset, clamped so that it never crosses a surface just
above it), its normal and its tangent (which orients the hemisphere cells).
:func:`combine_cells` turns an occlusion (a sum of form factors, or the cells'
saturated cover) and an optional winding number into AO. The surface above a
receiver is found by whatever the caller has at hand: the refitted tree
(:func:`tree_hits`), Embree rays, or the other objects of a scene.
"""
from collections import namedtuple

import numpy as np

from ..geometry import (bounding_diagonal, clamp_offsets, offset_floor, offset_search_start,
                        used_vertices, vertex_tangents)
from .segments import surface_above
from .winding import inside_factor

__all__ = ["RECEIVER_OFFSET", "WINDING_EPS", "ReceiverGeometry", "default_offset",
           "prepare_receivers", "point_receivers", "normal_tangents", "tree_hits",
           "combine_cells"]

# receivers are pushed out by this fraction of the bounding-box diagonal along
# their normal, as the shared references were made; it keeps a receiver at a
# concave crease from seeing its own neighbouring faces edge-on
RECEIVER_OFFSET = 1e-4
# the inside test's opening rule: its ramp (0.25 to 0.75) tolerates the few
# percent that node dipoles at this criterion (d > 1.4 R) leave in the winding
# number
WINDING_EPS = 2.0

ReceiverGeometry = namedtuple("ReceiverGeometry", "points normals tangents offsets")
ReceiverGeometry.__doc__ = """Receiver points ``(V, 3)``, unit normals, unit
tangents and the offsets (``(V,)``) that moved the vertices to the points."""


def default_offset(vertices, offset=None):
    """``offset``, or the default: ``RECEIVER_OFFSET`` of the bounding-box diagonal."""
    return RECEIVER_OFFSET * bounding_diagonal(vertices) if offset is None else float(offset)


def tree_hits(hierarchy, data, order=None, escape_reach=None):
    """The surface-above search on a refitted tree, as ``prepare_receivers`` asks for it
    (``order``: the points' packet order, :func:`objao.solver.segments.surface_above`).

    ``escape_reach`` (:func:`objao.solver.winding.escape_reach`): the same walk
    casts the inside test's escape rays too, and ``hits.escaped`` holds their
    flags after the search has run (None before, or where no search runs: a
    zero offset), for :func:`objao.solver.winding.winding_numbers`. One walk
    instead of two: the escape rays start on the offset search's segments."""
    def hits(points, normals, start, reach):
        if escape_reach is None:
            return surface_above(hierarchy, data, points, normals, start, reach, order=order)
        distances, hits.escaped = surface_above(hierarchy, data, points, normals, start, reach,
                                                order=order, escape_reach=escape_reach)
        return distances
    hits.escaped = None
    return hits


def prepare_receivers(vertices, faces, normals, offset, hits, corners=None):
    """Receivers at a mesh's vertices.

    Parameters
    ----------
    vertices : (V, 3) float64
    faces : (F, 3) int64
    normals : (V, 3) float64
        Unit normals.
    offset : float
        How far each receiver is pushed out along its normal (see
        :func:`default_offset`); 0 leaves them on the surface.
    hits : callable or None
        ``hits(points, normals, start, reach)`` -> the distance to the nearest
        surface straight above each point, looked for between ``start`` and
        ``reach`` (``inf`` where none): the offset is then at most half of it,
        so that two plates closer than the offset still see each other. None:
        no clamp.
    corners : (K, 3) float64, optional
        The occluders' vertices, for the float32 floor of the search (default:
        the vertices that the faces use).

    Returns
    -------
    ReceiverGeometry
    """
    if corners is None:
        corners = vertices[used_vertices(faces, len(vertices))]
    return point_receivers(vertices, normals, offset, hits, corners,
                           vertex_tangents(vertices, faces, normals))


def point_receivers(points, normals, offset, hits, corners, tangents=None):
    """Receivers at surface points (texels of an AO map, say): as
    :func:`prepare_receivers`, with the tangents given, or (None) a frame from
    each normal alone, which is the same for equal normals (so that two texels
    of one point on either side of a UV seam orient their cells alike)."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    offsets = np.full(len(points), float(offset))
    if hits is not None and offset > 0 and len(points):
        floor = offset_floor(points, corners)
        start = offset_search_start(offset, floor)
        offsets = clamp_offsets(offsets, hits(points, normals, start, 2.0 * offsets), floor)
    if tangents is None:
        tangents = normal_tangents(normals)
    return ReceiverGeometry(points + offsets[:, None] * normals, normals, tangents, offsets)


def normal_tangents(normals):
    """A unit tangent per normal from the normal alone (Duff et al.'s frame),
    as the walks use when no tangents are given."""
    n = np.asarray(normals, dtype=np.float64)
    sign = np.where(n[:, 2] >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n[:, 2])
    b = n[:, 0] * n[:, 1] * a
    return np.column_stack([1.0 + sign * n[:, 0] * n[:, 0] * a, sign * b, -sign * n[:, 0]])


def combine_cells(occlusion, winding=None):
    """AO from an occlusion (the plain sum, or the cells' saturated cover) and,
    for cells, the winding number of the closed parts at each receiver (the
    inside test): ``(1 - occlusion) * inside_factor(winding)``, in [0, 1],
    float32."""
    ao = np.clip(1.0 - np.asarray(occlusion, dtype=np.float64), 0.0, 1.0)
    if winding is not None:
        ao *= inside_factor(winding)
    return np.clip(ao, 0.0, 1.0).astype(np.float32)
