"""Brute-force sums over every triangle: the references the walks converge to
(O(R F)), and the exact method of :func:`objao.ambient_occlusion`."""
import math

import numpy as np

from .._numba import jit_parallel, jit_serial, prange
from ..kernels import (GRID_SCRATCH, cell_layout, deposit_polygon, falloff_weight,
                       open_moment, split_scratch_size, triangle_form_factor,
                       triangle_solid_angle)
from .common import VIS_CELLS, VIS_SUM, _bent_arguments, _frame, _saturated, _tangent_array

__all__ = ["exact_occlusion_sum", "exact_winding_numbers"]


@jit_serial
def _exact_triangle(tri, f, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by, bz, local, poly,
                    max_distance, falloff_mode, weight, visibility, cov, row, layout,
                    grid, cells, weights, two_sided):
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
    factor, dist = triangle_form_factor(local, nx, ny, nz, poly, two_sided)
    if factor <= 0.0:
        return 0.0
    value = factor * weight * falloff_weight(dist, max_distance, falloff_mode)
    if visibility == VIS_CELLS and value > 0.0:
        # the kernel left the clipped polygon in poly; recount its corners
        count = _clipped_count(local, nx, ny, nz)
        deposit_polygon(cov, row, value, poly, count, tx, ty, tz, bx, by, bz, layout,
                        grid, cells, weights)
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
def _exact_kernel(tri, points, normals, tangents, max_distance, falloff_mode, visibility, layout,
                  tri_weight, two_sided, out, directions, bent):
    n_faces = tri.shape[0]
    ncells = layout.rings * layout.sectors
    capacity = layout.capacity
    n_split = split_scratch_size(layout.rings, layout.sectors)
    for r in prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        tx, ty, tz, bx, by, bz = _frame(normals, tangents, r)
        local = np.empty((3, 3))
        poly = np.empty((4, 3))
        cov = np.zeros((1, ncells))
        grid = np.empty(GRID_SCRATCH)
        cells = np.empty(n_split, dtype=np.int64)
        weights = np.empty(n_split)
        total = 0.0
        if visibility == VIS_CELLS:
            for f in range(n_faces):
                total += _exact_triangle(tri, f, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by,
                                         bz, local, poly, max_distance, falloff_mode,
                                         tri_weight[f], visibility, cov, 0, layout, grid,
                                         cells, weights, two_sided)
            out[r] = _saturated(cov, 0, capacity)
            if bent.shape[0] > 0:
                bent[r, 0], bent[r, 1], bent[r, 2] = open_moment(cov, 0, capacity, directions)
            continue
        # the plain sum: the front half of _exact_triangle, written out on
        # purpose. Calling it (or a shared helper) here costs the compiler's
        # inlining of the cheap rejection: measured 3.5-6x slower.
        for f in range(n_faces):
            above = False
            for c in range(3):
                if ((tri[f, c, 0] - px) * nx + (tri[f, c, 1] - py) * ny
                        + (tri[f, c, 2] - pz) * nz) > 0.0:
                    above = True
            if not above:
                continue
            for c in range(3):
                local[c, 0] = tri[f, c, 0] - px
                local[c, 1] = tri[f, c, 1] - py
                local[c, 2] = tri[f, c, 2] - pz
            factor, dist = triangle_form_factor(local, nx, ny, nz, poly, two_sided)
            if factor > 0.0:
                total += factor * tri_weight[f] * falloff_weight(dist, max_distance,
                                                                 falloff_mode)
        out[r] = total


def exact_occlusion_sum(triangles, points, normals, max_distance=0.0, falloff_mode=0,
                        visibility=VIS_SUM, rings=4, sectors=12, tri_weight=None,
                        two_sided=False, tangents=None, bent=None):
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
    two_sided : bool
        Triangles occlude from both sides (meant for ``VIS_CELLS``, where the
        back faces of a closed part fall in the cells its front faces fill).
    tangents : (R, 3) float64, optional
        Unit tangents that orient each receiver's cells (see
        :func:`objao.geometry.vertex_tangents`); default: a fixed frame from
        the normal alone, which does not rotate with the geometry.
    bent : (R, 3) float64 array, optional
        Filled, for ``VIS_CELLS``, with each receiver's open moment in its cell
        frame (see :func:`objao.kernels.open_moment`); :func:`bent_normals`
        turns it into unit world vectors. Nothing is computed when absent.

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
                  np.ascontiguousarray(normals, dtype=np.float64), _tangent_array(tangents),
                  float(max_distance),
                  int(falloff_mode), int(visibility), cell_layout(rings, sectors),
                  np.ascontiguousarray(tri_weight, dtype=np.float64), bool(two_sided), out,
                  *_bent_arguments(bent, len(points), visibility, rings, sectors))
    return out


@jit_parallel
def _exact_winding_kernel(tri, points, out):
    inv_4pi = 0.25 / math.pi
    for r in prange(points.shape[0]):
        local = np.empty((3, 3))
        total = 0.0
        for f in range(tri.shape[0]):
            for c in range(3):
                local[c, 0] = tri[f, c, 0] - points[r, 0]
                local[c, 1] = tri[f, c, 1] - points[r, 1]
                local[c, 2] = tri[f, c, 2] - points[r, 2]
            total += triangle_solid_angle(local)
        out[r] = total * inv_4pi


def exact_winding_numbers(triangles, points):
    """Generalised winding number at each point by the sum over the given triangles
    (pass the closed parts' triangles for the inside test)."""
    out = np.zeros(len(points))
    if len(points):
        _exact_winding_kernel(np.ascontiguousarray(triangles, dtype=np.float64),
                              np.ascontiguousarray(points, dtype=np.float64), out)
    return out


