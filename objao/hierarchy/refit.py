"""Per-frame node geometry of the occluder tree (numba, O(N) every frame).

Refit (:func:`refit`): element corners (faces, or pieces of faces through
their barycentric coordinates), areas, normals and centres from the frame's
vertices; per node, bottom up: area, area-weighted centre, bounding
radius, summed area-weighted normal, and 9 spherical-harmonic coefficients of
the projected area ``P(w) = sum_i A_i max(0, -n_i . w)``, the directional area
the node presents to a receiver looking along ``w``. The tree's shape never
changes between frames.
"""
import math

import numpy as np

from .._numba import jit_serial
from ..kernels import SH_COEFFICIENTS, add_clamped_cosine_sh, flat_share

__all__ = ["NodeData", "refit"]


class NodeData:
    """Per-frame geometry of a hierarchy (from :func:`refit`)."""

    def __init__(self, tri, tri_area, tri_normal, tri_centre, area, centre, radius,
                 normal_sum, sh, flat_normal, sh_residual, closed_area, closed_normal_sum,
                 tri_radius2):
        self.tri = tri                # (E, 3, 3) element corners, in tree order
        self.tri_area = tri_area      # (F,)
        self.tri_normal = tri_normal  # (F, 3) unit (0 for degenerate)
        self.tri_centre = tri_centre  # (F, 3)
        self.area = area              # (N,)
        self.centre = centre          # (N, 3) area-weighted
        self.radius = radius          # (N,) bound of all corners around centre
        self.normal_sum = normal_sum  # (N, 3) sum of A_i n_i
        self.sh = sh                  # (N, 9) projected-area SH coefficients
        # (N, 3) the flat part of normal_sum, taken exactly, and (N, 9) the SH
        # of the projected area less that part's (objao.kernels.node_projected_area)
        self.flat_normal = flat_normal
        self.sh_residual = sh_residual
        self.closed_area = closed_area              # (N,) area of closed parts' triangles
        self.closed_normal_sum = closed_normal_sum  # (N, 3) their sum of A_i n_i
        self.tri_radius2 = tri_radius2  # (F,) squared distance of the farthest corner from the centre
        # (N, 6) each node's axis-aligned box of its elements' corners, as
        # centre and half extents (for tests of a box against a plane or a
        # point); filled by refit with the rest
        self.box = np.empty((len(area), 6))
        # polygon nodes' fan triangles and per node their first and count
        # (0: no polygon, or none this frame); filled by refit
        self.fan_corners = np.zeros((0, 3, 3))
        self.fan_start = np.zeros(len(area), dtype=np.int64)
        self.fan_count = np.zeros(len(area), dtype=np.int64)


@jit_serial
def _refit_kernel(vertices, faces, tri_order, tri_bary, child_start, child_count, tri_start,
                  tri_count, tri_closed, tri, tri_area, tri_normal, tri_centre, area, centre,
                  radius, normal_sum, sh, flat_normal, sh_residual, closed_area,
                  closed_normal_sum, tri_radius2):
    n_tri = tri_order.shape[0]
    basis = np.empty(SH_COEFFICIENTS)
    for i in range(n_tri):
        t = tri_order[i]
        if tri_bary.shape[0] == 0:  # every element is its whole face
            for c in range(3):
                for k in range(3):
                    tri[i, c, k] = vertices[faces[t, c], k]
        else:  # a piece of a face: its corners through their barycentric coordinates
            for c in range(3):
                b0, b1, b2 = tri_bary[i, c, 0], tri_bary[i, c, 1], tri_bary[i, c, 2]
                for k in range(3):
                    tri[i, c, k] = (b0 * vertices[faces[t, 0], k]
                                    + b1 * vertices[faces[t, 1], k]
                                    + b2 * vertices[faces[t, 2], k])
        ex = tri[i, 1, 0] - tri[i, 0, 0]
        ey = tri[i, 1, 1] - tri[i, 0, 1]
        ez = tri[i, 1, 2] - tri[i, 0, 2]
        fx = tri[i, 2, 0] - tri[i, 0, 0]
        fy = tri[i, 2, 1] - tri[i, 0, 1]
        fz = tri[i, 2, 2] - tri[i, 0, 2]
        gx = ey * fz - ez * fy
        gy = ez * fx - ex * fz
        gz = ex * fy - ey * fx
        gl = math.sqrt(gx * gx + gy * gy + gz * gz)
        tri_area[i] = 0.5 * gl
        if gl > 0.0:
            tri_normal[i, 0] = gx / gl
            tri_normal[i, 1] = gy / gl
            tri_normal[i, 2] = gz / gl
        else:
            tri_normal[i, 0] = 0.0
            tri_normal[i, 1] = 0.0
            tri_normal[i, 2] = 0.0
        for k in range(3):
            tri_centre[i, k] = (tri[i, 0, k] + tri[i, 1, k] + tri[i, 2, k]) / 3.0
        # the solver's bound of the triangle, once per frame rather than once
        # per receiver that looks at it
        r2 = 0.0
        for c in range(3):
            qx = tri[i, c, 0] - tri_centre[i, 0]
            qy = tri[i, c, 1] - tri_centre[i, 1]
            qz = tri[i, c, 2] - tri_centre[i, 2]
            r2 = max(r2, qx * qx + qy * qy + qz * qz)
        tri_radius2[i] = r2

    n_nodes = child_start.shape[0]
    # children follow parents in breadth-first order: walk backwards
    for node in range(n_nodes - 1, -1, -1):
        a = 0.0
        cx = 0.0
        cy = 0.0
        cz = 0.0
        mx = 0.0
        my = 0.0
        mz = 0.0
        # unweighted mean as a fallback centre for zero-area nodes
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for j in range(9):
            sh[node, j] = 0.0
        ca = 0.0
        qx = 0.0
        qy = 0.0
        qz = 0.0
        if child_count[node] == 0:
            s = tri_start[node]
            e = s + tri_count[node]
            for i in range(s, e):
                w = tri_area[i]
                a += w
                cx += w * tri_centre[i, 0]
                cy += w * tri_centre[i, 1]
                cz += w * tri_centre[i, 2]
                ux += tri_centre[i, 0]
                uy += tri_centre[i, 1]
                uz += tri_centre[i, 2]
                mx += w * tri_normal[i, 0]
                my += w * tri_normal[i, 1]
                mz += w * tri_normal[i, 2]
                wc = w * tri_closed[i]
                ca += wc
                qx += wc * tri_normal[i, 0]
                qy += wc * tri_normal[i, 1]
                qz += wc * tri_normal[i, 2]
                if w > 0.0:
                    add_clamped_cosine_sh(sh, node, tri_normal[i, 0], tri_normal[i, 1],
                                          tri_normal[i, 2], w, basis)
            count = e - s
        else:
            s = child_start[node]
            e = s + child_count[node]
            for c in range(s, e):
                w = area[c]
                a += w
                cx += w * centre[c, 0]
                cy += w * centre[c, 1]
                cz += w * centre[c, 2]
                ux += centre[c, 0]
                uy += centre[c, 1]
                uz += centre[c, 2]
                mx += normal_sum[c, 0]
                my += normal_sum[c, 1]
                mz += normal_sum[c, 2]
                ca += closed_area[c]
                qx += closed_normal_sum[c, 0]
                qy += closed_normal_sum[c, 1]
                qz += closed_normal_sum[c, 2]
                for j in range(9):
                    sh[node, j] += sh[c, j]
            count = e - s
        area[node] = a
        if a > 0.0:
            centre[node, 0] = cx / a
            centre[node, 1] = cy / a
            centre[node, 2] = cz / a
        else:
            centre[node, 0] = ux / max(count, 1)
            centre[node, 1] = uy / max(count, 1)
            centre[node, 2] = uz / max(count, 1)
        normal_sum[node, 0] = mx
        normal_sum[node, 1] = my
        normal_sum[node, 2] = mz
        # the flat part and the residual (sh itself, not the residual, which is
        # not additive, is what parents sum)
        length = math.sqrt(mx * mx + my * my + mz * mz)
        share = flat_share(length, a)
        for k in range(3):
            flat_normal[node, k] = share * normal_sum[node, k]
        for j in range(SH_COEFFICIENTS):
            sh_residual[node, j] = sh[node, j]
        if share > 0.0:
            add_clamped_cosine_sh(sh_residual, node, mx / length, my / length, mz / length,
                                  -share * length, basis)
        closed_area[node] = ca
        closed_normal_sum[node, 0] = qx
        closed_normal_sum[node, 1] = qy
        closed_normal_sum[node, 2] = qz
        r = 0.0
        if child_count[node] == 0:
            for i in range(tri_start[node], tri_start[node] + tri_count[node]):
                for c in range(3):
                    dx = tri[i, c, 0] - centre[node, 0]
                    dy = tri[i, c, 1] - centre[node, 1]
                    dz = tri[i, c, 2] - centre[node, 2]
                    r = max(r, math.sqrt(dx * dx + dy * dy + dz * dz))
        else:
            for c in range(child_start[node], child_start[node] + child_count[node]):
                dx = centre[c, 0] - centre[node, 0]
                dy = centre[c, 1] - centre[node, 1]
                dz = centre[c, 2] - centre[node, 2]
                r = max(r, math.sqrt(dx * dx + dy * dy + dz * dz) + radius[c])
        radius[node] = r


@jit_serial
def _box_kernel(child_start, child_count, tri_start, tri_count, corners, box):
    """Per node, the axis-aligned box of the element corners below it, as
    centre and half extents (``box``, ``(N, 6)``). Children follow their
    parents (breadth-first), so one pass from the last node up fills it: first
    as min and max, then turned into centre and half extents."""
    n = child_start.shape[0]
    lo = np.empty((n, 3))
    hi = np.empty((n, 3))
    for node in range(n - 1, -1, -1):
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        if child_count[node] == 0:
            for i in range(tri_start[node], tri_start[node] + tri_count[node]):
                for c in range(3):
                    for k in range(3):
                        lo[node, k] = min(lo[node, k], corners[i, c, k])
                        hi[node, k] = max(hi[node, k], corners[i, c, k])
        else:
            for c in range(child_start[node], child_start[node] + child_count[node]):
                for k in range(3):
                    lo[node, k] = min(lo[node, k], lo[c, k])
                    hi[node, k] = max(hi[node, k], hi[c, k])
    for node in range(n):
        for k in range(3):
            box[node, k] = 0.5 * (lo[node, k] + hi[node, k])
            box[node, 3 + k] = 0.5 * (hi[node, k] - lo[node, k])


def refit(hierarchy, vertices, out=None):
    """Node geometry for one frame's vertex positions, bottom up, O(N).

    Parameters
    ----------
    hierarchy : Hierarchy
    vertices : (V, 3) float
        This frame's positions (same topology as the build).
    out : NodeData, optional
        Arrays to overwrite (avoids allocation per frame).

    Returns
    -------
    NodeData
    """
    h = hierarchy
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    n_tri, n_nodes = len(h.tri_order), h.node_count
    if out is None:
        out = NodeData(np.empty((n_tri, 3, 3)), np.empty(n_tri), np.empty((n_tri, 3)),
                       np.empty((n_tri, 3)), np.empty(n_nodes), np.empty((n_nodes, 3)),
                       np.empty(n_nodes), np.empty((n_nodes, 3)), np.empty((n_nodes, 9)),
                       np.empty((n_nodes, 3)), np.empty((n_nodes, 9)), np.empty(n_nodes),
                       np.empty((n_nodes, 3)), np.empty(n_tri))
    _refit_kernel(vertices, h.faces, h.tri_order, h.tri_bary, h.child_start, h.child_count,
                  h.tri_start, h.tri_count, h.tri_closed, out.tri, out.tri_area, out.tri_normal,
                  out.tri_centre, out.area, out.centre, out.radius, out.normal_sum, out.sh,
                  out.flat_normal, out.sh_residual, out.closed_area, out.closed_normal_sum,
                  out.tri_radius2)
    _box_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, out.tri, out.box)
    _refit_polygons(h, vertices, out)
    return out


# a polygon node stays one polygon while its region is flat and fills the
# polygon to this share (rigid motion and scaling keep both to rounding)
POLYGON_TOLERANCE = 1e-9


def _refit_polygons(h, vertices, out):
    """The fan triangles of each polygon node at these positions
    (``out.fan_corners``), and per node their first and count (``out.fan_start``,
    ``out.fan_count``: 0 for a node that is no polygon, or whose region is no
    longer flat or no longer fills its polygon)."""
    out.fan_corners = np.ascontiguousarray(vertices[h.fan_vertices])
    out.fan_start = h.fan_start
    if not len(h.polygon_node):
        out.fan_count = h.fan_count
        return
    fans = out.fan_corners
    cross = np.cross(fans[:, 1] - fans[:, 0], fans[:, 2] - fans[:, 0])
    vector_area = np.zeros((len(h.polygon_node), 3))
    np.add.at(vector_area, h.fan_polygon, 0.5 * cross)
    node = h.polygon_node
    area = out.area[node]
    normal_sum = out.normal_sum[node]
    polygon_area = np.linalg.norm(vector_area, axis=1)
    tol = POLYGON_TOLERANCE * area
    valid = ((np.abs(polygon_area - area) <= tol)
             & (np.linalg.norm(normal_sum, axis=1) >= area - tol)
             & (np.einsum("ij,ij->i", vector_area, normal_sum) > 0.0) & (area > 0.0))
    out.fan_count = h.fan_count.copy()
    out.fan_count[node[~valid]] = 0
