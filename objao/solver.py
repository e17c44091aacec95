"""Per-receiver solvers: numba ``prange`` loops over receivers.

Each receiver's result is written into its own slot, so sums do not depend on
the number of threads or their schedule.

Two ways to combine occluders (``visibility``):

* ``VIS_SUM``: the single-pass sum of form factors, clamped. Every layer that a
  ray would cross counts, so stacked occluders darken too much.
* ``VIS_CELLS``: form factors are accumulated per cell of the receiver's
  hemisphere and each cell saturates at its own share (see
  :mod:`objao.kernels`), so occluders behind occluders add nothing.
"""
import math

import numpy as np

from ._numba import jit_parallel, jit_serial, prange
from .kernels import (deposit_direction, deposit_polygon, falloff_weight, orthonormal_basis,
                      point_form_factor, sh_projected_area, triangle_form_factor)

__all__ = ["exact_occlusion_sum", "hierarchy_occlusion", "VIS_SUM", "VIS_CELLS"]

VIS_SUM = 0
VIS_CELLS = 1


@jit_serial
def _saturated(cov, ncells):
    share = 1.0 / ncells
    total = 0.0
    for c in range(ncells):
        total += cov[c] if cov[c] < share else share
    return total


@jit_serial
def _exact_triangle(tri, f, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by, bz, local, poly,
                    max_distance, falloff_mode, weight, visibility, cov, rings, sectors):
    """Exact contribution of triangle f (added to cov in cell mode); returns it."""
    above = False
    for c in range(3):
        if ((tri[f, c, 0] - px) * nx + (tri[f, c, 1] - py) * ny
                + (tri[f, c, 2] - pz) * nz) > 0.0:
            above = True
    if not above:
        return 0.0
    for c in range(3):
        local[c, 0] = tri[f, c, 0] - px
        local[c, 1] = tri[f, c, 1] - py
        local[c, 2] = tri[f, c, 2] - pz
    factor, dist = triangle_form_factor(local, nx, ny, nz, poly)
    if factor <= 0.0:
        return 0.0
    value = factor * weight * falloff_weight(dist, max_distance, falloff_mode)
    if visibility == VIS_CELLS and value > 0.0:
        count = 3
        # the kernel left the clipped polygon in poly; recount its corners
        count = _clipped_count(local, nx, ny, nz)
        deposit_polygon(cov, value, poly, count, tx, ty, tz, bx, by, bz, rings, sectors)
    return value


@jit_serial
def _clipped_count(local, nx, ny, nz):
    above = 0
    for c in range(3):
        if local[c, 0] * nx + local[c, 1] * ny + local[c, 2] * nz > 0.0:
            above += 1
    # one corner above: a triangle; two above: a quadrilateral
    return 3 if above != 2 else 4


@jit_parallel
def _exact_kernel(tri, points, normals, max_distance, falloff_mode, visibility, rings,
                  sectors, tri_weight, out):
    n_faces = tri.shape[0]
    ncells = rings * sectors
    for r in prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        tx, ty, tz, bx, by, bz = orthonormal_basis(nx, ny, nz)
        local = np.empty((3, 3))
        poly = np.empty((4, 3))
        cov = np.zeros(ncells)
        total = 0.0
        for f in range(n_faces):
            total += _exact_triangle(tri, f, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by, bz,
                                     local, poly, max_distance, falloff_mode, tri_weight[f],
                                     visibility, cov, rings, sectors)
        out[r] = _saturated(cov, ncells) if visibility == VIS_CELLS else total


def exact_occlusion_sum(triangles, points, normals, max_distance=0.0, falloff_mode=0,
                        visibility=VIS_SUM, rings=4, sectors=12, tri_weight=None):
    """Occlusion from the exact clipped form factors of all triangles.

    Parameters
    ----------
    triangles : (F, 3, 3) float64
        Triangle corners in winding order.
    points, normals : (R, 3) float64
        Receiver positions and unit normals.
    max_distance : float
        Distance limit (used when ``falloff_mode`` is not 0).
    falloff_mode : int
        One of the ``FALLOFF_*`` codes of :mod:`objao.kernels`.
    visibility : int
        ``VIS_SUM`` (single pass) or ``VIS_CELLS`` (saturating hemisphere cells).
    rings, sectors : int
        Hemisphere cells for ``VIS_CELLS``.
    tri_weight : (F,) float64, optional
        Per-triangle factor on its contribution (for a second pass).

    Returns
    -------
    (R,) float64
        Occlusion; unclamped (may exceed 1) for ``VIS_SUM``.
    """
    out = np.zeros(len(points), dtype=np.float64)
    if len(points) == 0:
        return out
    tri = np.ascontiguousarray(triangles, dtype=np.float64)
    if tri_weight is None:
        tri_weight = np.ones(len(tri))
    _exact_kernel(tri, np.ascontiguousarray(points, dtype=np.float64),
                  np.ascontiguousarray(normals, dtype=np.float64), float(max_distance),
                  int(falloff_mode), int(visibility), int(rings), int(sectors),
                  np.ascontiguousarray(tri_weight, dtype=np.float64), out)
    return out


@jit_serial
def _blend(d2, threshold, zone):
    """Weight of the far-field (coarse) evaluation: 0 open, 1 coarse, smooth between."""
    lo = (1.0 - zone) * threshold
    if d2 <= lo:
        return 0.0
    if zone <= 0.0:
        return 1.0
    w = (d2 - lo) / (2.0 * zone * threshold)
    return 1.0 if w >= 1.0 else w


@jit_parallel
def _hierarchy_kernel(child_start, child_count, tri_start, tri_count, area, centre, radius, sh,
                      tri, tri_area, tri_normal, tri_centre, node_weight, tri_weight,
                      points, normals, opening_eps, zone, max_distance, falloff_mode,
                      visibility, rings, sectors, stack_size, out, visits):
    ncells = rings * sectors
    for r in prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        tx, ty, tz, bx, by, bz = orthonormal_basis(nx, ny, nz)
        local = np.empty((3, 3))
        poly = np.empty((4, 3))
        cov = np.zeros(ncells)
        stack = np.empty(stack_size, dtype=np.int64)
        stack_w = np.empty(stack_size)
        sp = 0
        stack[0] = 0
        stack_w[0] = 1.0
        sp = 1
        total = 0.0
        count = 0
        while sp > 0:
            sp -= 1
            node = stack[sp]
            w = stack_w[sp]
            count += 1
            vx = centre[node, 0] - px
            vy = centre[node, 1] - py
            vz = centre[node, 2] - pz
            d2 = vx * vx + vy * vy + vz * vz
            rad = radius[node]
            # wholly below the tangent plane, or beyond the distance limit: no effect
            if vx * nx + vy * ny + vz * nz < -rad:
                continue
            if falloff_mode != 0 and math.sqrt(d2) - rad >= max_distance:
                continue
            threshold = opening_eps * max(area[node], rad * rad)
            far = _blend(d2, threshold, zone) if d2 > rad * rad else 0.0
            if far > 0.0:
                d = math.sqrt(d2)
                ux, uy, uz = vx / d, vy / d, vz / d
                cos_r = ux * nx + uy * ny + uz * nz
                if cos_r > 0.0:
                    value = (sh_projected_area(sh, node, ux, uy, uz) * cos_r / (math.pi * d2)
                             * w * far * node_weight[node]
                             * falloff_weight(d, max_distance, falloff_mode))
                    total += value
                    if visibility == 1 and value > 0.0:
                        deposit_direction(cov, value, ux, uy, uz, rad / d, tx, ty, tz,
                                          bx, by, bz, rings, sectors)
            near = w * (1.0 - far)
            if near <= 0.0:
                continue
            if child_count[node] > 0:
                for c in range(child_start[node], child_start[node] + child_count[node]):
                    stack[sp] = c
                    stack_w[sp] = near
                    sp += 1
                continue
            # bottom cluster: each triangle by the point kernel when far enough, else exactly
            for i in range(tri_start[node], tri_start[node] + tri_count[node]):
                count += 1
                a = tri_area[i]
                if a <= 0.0:
                    continue
                wx = tri_centre[i, 0] - px
                wy = tri_centre[i, 1] - py
                wz = tri_centre[i, 2] - pz
                e2 = wx * wx + wy * wy + wz * wz
                # the triangle's own bound: its farthest corner from its centre
                t2 = 0.0
                for c in range(3):
                    qx = tri[i, c, 0] - tri_centre[i, 0]
                    qy = tri[i, c, 1] - tri_centre[i, 1]
                    qz = tri[i, c, 2] - tri_centre[i, 2]
                    t2 = max(t2, qx * qx + qy * qy + qz * qz)
                tfar = _blend(e2, opening_eps * max(a, t2), zone) if e2 > t2 else 0.0
                tw = near * tri_weight[i]
                if tfar > 0.0:
                    e = math.sqrt(e2)
                    value = (point_form_factor(wx, wy, wz, a, tri_normal[i, 0], tri_normal[i, 1],
                                               tri_normal[i, 2], nx, ny, nz)
                             * tw * tfar * falloff_weight(e, max_distance, falloff_mode))
                    total += value
                    if visibility == 1 and value > 0.0:
                        deposit_direction(cov, value, wx / e, wy / e, wz / e, math.sqrt(t2) / e,
                                          tx, ty, tz, bx, by, bz, rings, sectors)
                if tfar < 1.0:
                    total += _exact_triangle(tri, i, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by,
                                             bz, local, poly, max_distance, falloff_mode,
                                             tw * (1.0 - tfar), visibility, cov, rings, sectors)
        out[r] = _saturated(cov, ncells) if visibility == 1 else total
        visits[r] = count


def hierarchy_occlusion(hierarchy, data, points, normals, *, opening_eps=4.0, zone=0.1,
                        max_distance=0.0, falloff_mode=0, visibility=VIS_CELLS, rings=4,
                        sectors=12, node_weight=None, tri_weight=None):
    """Occlusion at each receiver by a walk of the hierarchy.

    A node is used whole when ``d^2 >= opening_eps * max(A, R^2)`` (``d``: receiver
    to node centre, ``A``: area, ``R``: bounding radius), else its children are
    visited; across ``(1 +- zone)`` times the threshold the two are blended so
    that AO changes continuously as geometry moves. Bottom clusters are opened
    into their triangles, each taken by the point kernel or exactly by the same
    rule.

    Returns
    -------
    occlusion : (R,) float64
    visits : (R,) int64
        Nodes and triangles visited per receiver.
    """
    h, d = hierarchy, data
    n = len(points)
    out = np.zeros(n)
    visits = np.zeros(n, dtype=np.int64)
    if n == 0:
        return out, visits
    if node_weight is None:
        node_weight = np.ones(h.node_count)
    if tri_weight is None:
        tri_weight = np.ones(len(h.tri_order))
    stack_size = int((h.level.max() + 2) * (h.child_count.max() + 1) + 1)
    _hierarchy_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.area, d.centre,
                      d.radius, d.sh, d.tri, d.tri_area, d.tri_normal, d.tri_centre,
                      np.ascontiguousarray(node_weight, dtype=np.float64),
                      np.ascontiguousarray(tri_weight, dtype=np.float64),
                      np.ascontiguousarray(points, dtype=np.float64),
                      np.ascontiguousarray(normals, dtype=np.float64), float(opening_eps),
                      float(zone), float(max_distance), int(falloff_mode), int(visibility),
                      int(rings), int(sectors), stack_size, out, visits)
    return out, visits
