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
from .kernels import (_MAX_SPLIT, cell_capacity, cell_directions, open_moment,
                      deposit_direction, deposit_polygon, disc_cell,
                      disc_form_factor, falloff_weight, orthonormal_basis, sh_projected_area,
                      triangle_form_factor, triangle_solid_angle)

__all__ = ["exact_occlusion_sum", "hierarchy_occlusion", "winding_numbers", "bent_normals",
           "surface_above",
           "VIS_SUM",
           "VIS_CELLS"]

VIS_SUM = 0
VIS_CELLS = 1

# parts of the walk that a cost measurement (``objao bench --cost-floor``) can
# switch off, to see what each costs; the solver always runs with none skipped
SKIP_NODES = 1             # far-field node evaluations (and their deposits)
SKIP_EXACT_TRIANGLES = 2   # exact clipped triangles near the receiver
SKIP_POINT_TRIANGLES = 4   # triangles of opened clusters taken by the point kernel
SKIP_DEPOSITS = 8          # far-field cell deposits (the cover then goes nowhere)


@jit_serial
def _frame(normals, tangents, r):
    """The receiver's tangent frame: its given tangent and normal x tangent."""
    nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
    if tangents.shape[0] == 0:
        return orthonormal_basis(nx, ny, nz)
    tx, ty, tz = tangents[r, 0], tangents[r, 1], tangents[r, 2]
    return tx, ty, tz, ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx


@jit_serial
def _saturated(cov, capacity):
    total = 0.0
    for c in range(capacity.shape[0]):
        total += cov[c] if cov[c] < capacity[c] else capacity[c]
    return total


@jit_serial
def _exact_triangle(tri, f, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by, bz, local, poly,
                    max_distance, falloff_mode, weight, visibility, cov, rings, sectors,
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
        deposit_polygon(cov, value, poly, count, tx, ty, tz, bx, by, bz, rings, sectors,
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
def _exact_kernel(tri, points, normals, tangents, max_distance, falloff_mode, visibility, rings,
                  sectors, capacity, tri_weight, two_sided, out, directions, bent):
    n_faces = tri.shape[0]
    ncells = rings * sectors
    n_split = 2 * _MAX_SPLIT * _MAX_SPLIT * 2
    for r in prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        tx, ty, tz, bx, by, bz = _frame(normals, tangents, r)
        local = np.empty((3, 3))
        poly = np.empty((4, 3))
        cov = np.zeros(ncells)
        grid = np.empty((_MAX_SPLIT + 1, _MAX_SPLIT + 1, 2))
        cells = np.empty(n_split, dtype=np.int64)
        weights = np.empty(n_split)
        total = 0.0
        if visibility == VIS_CELLS:
            for f in range(n_faces):
                total += _exact_triangle(tri, f, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by,
                                         bz, local, poly, max_distance, falloff_mode,
                                         tri_weight[f], visibility, cov, rings, sectors, grid,
                                         cells, weights, two_sided)
            out[r] = _saturated(cov, capacity)
            if bent.shape[0] > 0:
                bent[r, 0], bent[r, 1], bent[r, 2] = open_moment(cov, capacity, directions)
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


def _tangent_array(tangents):
    if tangents is None:
        return np.zeros((0, 3))
    return np.ascontiguousarray(tangents, dtype=np.float64)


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
                  int(falloff_mode), int(visibility), int(rings), int(sectors),
                  cell_capacity(rings, sectors),
                  np.ascontiguousarray(tri_weight, dtype=np.float64), bool(two_sided), out,
                  *_bent_arguments(bent, len(points), visibility, rings, sectors))
    return out


def _bent_arguments(bent, n, visibility, rings, sectors):
    """The kernels' (directions, bent) pair: empty arrays when no bent normals are asked."""
    if bent is None:
        return np.zeros((0, 3)), np.zeros((0, 3))
    if visibility != VIS_CELLS:
        raise ValueError("bent normals come from the hemisphere cells: use VIS_CELLS")
    if bent.shape != (n, 3) or bent.dtype != np.float64 or not bent.flags.c_contiguous:
        raise ValueError(f"bent must be a C-contiguous ({n}, 3) float64 array")
    return cell_directions(rings, sectors), bent


def bent_normals(moments, normals, tangents=None):
    """Unit world-space bent normals from open moments in the cell frames.

    Where nothing is open (a zero moment) the normal itself is returned.
    ``tangents`` must be those the moments were computed with.
    """
    moments = np.asarray(moments, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    if tangents is None:
        frames = np.array([orthonormal_basis(*n) for n in normals]).reshape(-1, 6)
        t, b = frames[:, :3], frames[:, 3:]
    else:
        t = np.asarray(tangents, dtype=np.float64)
        b = np.cross(normals, t)
    world = moments[:, :1] * t + moments[:, 1:2] * b + moments[:, 2:3] * normals
    length = np.linalg.norm(world, axis=1)
    closed = ~(length > 1e-9)
    world[closed] = normals[closed]
    length[closed] = 1.0
    return world / length[:, None]


# a far-field element narrower than this (angular radius, in units of the
# Nusselt disc) whose centre cell is already full is hidden behind what filled it
HIDDEN_RADIUS = 0.4


@jit_serial
def _hidden(cov, capacity, dx, dy, dz, spread, tx, ty, tz, bx, by, bz, rings, sectors):
    """Whether a far-field element in unit direction d lies behind a full cell.

    Its spread deposit would otherwise leak cover into the neighbouring cells,
    which an occluder hidden behind a full cell cannot darken."""
    if spread >= HIDDEN_RADIUS:
        return False
    c = disc_cell(dx * tx + dy * ty + dz * tz, dx * bx + dy * by + dz * bz, rings, sectors)
    return cov[c] >= capacity[c]


def _stack_size(hierarchy):
    """The stack every walk of this tree allocates per receiver: a depth-first
    walk holds at most one node's children per level below the root."""
    h = hierarchy
    return int((h.level.max() + 2) * (h.child_count.max() + 1) + 1)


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
                      tri, tri_area, tri_normal, tri_centre, tri_radius2, node_weight, tri_weight,
                      points, normals, tangents, opening_eps, zone, max_distance, falloff_mode,
                      visibility, rings, sectors, capacity, two_sided, stack_size, out, visits,
                      directions, bent, cells_out, skip, cull_hidden):
    ncells = rings * sectors
    n_split = 2 * _MAX_SPLIT * _MAX_SPLIT * 2
    for r in prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        tx, ty, tz, bx, by, bz = _frame(normals, tangents, r)
        local = np.empty((3, 3))
        poly = np.empty((4, 3))
        cov = np.zeros(ncells)
        grid = np.empty((_MAX_SPLIT + 1, _MAX_SPLIT + 1, 2))
        cells = np.empty(n_split, dtype=np.int64)
        weights = np.empty(n_split)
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
            if far > 0.0 and (skip & SKIP_NODES) == 0:
                d = math.sqrt(d2)
                ux, uy, uz = vx / d, vy / d, vz / d
                cos_r = ux * nx + uy * ny + uz * nz
                if cos_r > 0.0:
                    # nine SH terms of the projected area; a flat-cluster formula
                    # blended in by flatness was tried and measured worse (README)
                    # regularised like the disc kernel: d^2 + A/pi, exact on the
                    # axis of a facing disc, where the point kernel over-counts
                    value = (sh_projected_area(sh, node, ux, uy, uz, two_sided)
                             * cos_r / (math.pi * d2 + area[node])
                             * w * far * node_weight[node]
                             * falloff_weight(d, max_distance, falloff_mode))
                    total += value
                    if (visibility == 1 and value > 0.0 and (skip & SKIP_DEPOSITS) == 0
                            and not (cull_hidden and _hidden(cov, capacity, ux, uy, uz, rad / d,
                                                             tx, ty, tz, bx, by, bz, rings,
                                                             sectors))):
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
                t2 = tri_radius2[i]
                tfar = _blend(e2, opening_eps * max(a, t2), zone) if e2 > t2 else 0.0
                tw = near * tri_weight[i]
                if tfar > 0.0 and (skip & SKIP_POINT_TRIANGLES) == 0:
                    e = math.sqrt(e2)
                    value = (disc_form_factor(wx, wy, wz, a, tri_normal[i, 0], tri_normal[i, 1],
                                              tri_normal[i, 2], nx, ny, nz, two_sided)
                             * tw * tfar * falloff_weight(e, max_distance, falloff_mode))
                    total += value
                    spread = math.sqrt(t2) / e
                    if (visibility == 1 and value > 0.0 and (skip & SKIP_DEPOSITS) == 0
                            and not (cull_hidden and _hidden(cov, capacity, wx / e, wy / e,
                                                             wz / e, spread, tx, ty, tz, bx, by,
                                                             bz, rings, sectors))):
                        deposit_direction(cov, value, wx / e, wy / e, wz / e, spread,
                                          tx, ty, tz, bx, by, bz, rings, sectors)
                if tfar < 1.0 and (skip & SKIP_EXACT_TRIANGLES) == 0:
                    total += _exact_triangle(tri, i, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by,
                                             bz, local, poly, max_distance, falloff_mode,
                                             tw * (1.0 - tfar), visibility, cov, rings, sectors,
                                             grid, cells, weights, two_sided)
        out[r] = _saturated(cov, capacity) if visibility == 1 else total
        visits[r] = count
        if visibility == 1 and bent.shape[0] > 0:
            bent[r, 0], bent[r, 1], bent[r, 2] = open_moment(cov, capacity, directions)
        if cells_out.shape[0] > 0:
            for c in range(ncells):
                cells_out[r, c] = cov[c]


def hierarchy_occlusion(hierarchy, data, points, normals, *, opening_eps=4.0, zone=0.1,
                        max_distance=0.0, falloff_mode=0, visibility=VIS_CELLS, rings=4,
                        sectors=12, node_weight=None, tri_weight=None, two_sided=False,
                        tangents=None, bent=None, cells_out=None, cull_hidden=False,
                        _skip=0):
    """Occlusion at each receiver by a walk of the hierarchy.

    A node is used whole when ``d^2 >= opening_eps * max(A, R^2)`` (``d``: receiver
    to node centre, ``A``: area, ``R``: bounding radius), else its children are
    visited; across ``(1 +- zone)`` times the threshold the two are blended so
    that AO changes continuously as geometry moves. Bottom clusters are opened
    into their triangles, each taken by the point kernel or exactly by the same
    rule.

    ``bent``: as for :func:`exact_occlusion_sum`. ``cells_out``: an optional
    ``(R, rings * sectors)`` array filled with each receiver's unsaturated cell
    coverage (``VIS_CELLS``), so that covers from several walks can be added
    before they saturate. ``cull_hidden`` (``VIS_CELLS``): far-field nodes and
    point-kernel triangles narrower than ``HIDDEN_RADIUS`` whose centre cell is
    already full deposit nothing (exact triangles always do, so at the most
    accurate knob the result is unchanged). ``_skip``: a mask of ``SKIP_*``
    parts left out, for cost measurements only (the result is then not AO).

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
    stack_size = _stack_size(h)
    _hierarchy_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.area, d.centre,
                      d.radius, d.sh, d.tri, d.tri_area, d.tri_normal, d.tri_centre, d.tri_radius2,
                      np.ascontiguousarray(node_weight, dtype=np.float64),
                      np.ascontiguousarray(tri_weight, dtype=np.float64),
                      np.ascontiguousarray(points, dtype=np.float64),
                      np.ascontiguousarray(normals, dtype=np.float64), _tangent_array(tangents),
                      float(opening_eps),
                      float(zone), float(max_distance), int(falloff_mode), int(visibility),
                      int(rings), int(sectors), cell_capacity(rings, sectors), bool(two_sided),
                      stack_size, out, visits,
                      *_bent_arguments(bent, n, visibility, rings, sectors),
                      _cells_argument(cells_out, n, visibility, rings, sectors), int(_skip),
                      bool(cull_hidden))
    return out, visits


def _cells_argument(cells_out, n, visibility, rings, sectors):
    if cells_out is None:
        return np.zeros((0, rings * sectors), dtype=np.float32)
    if visibility != VIS_CELLS:
        raise ValueError("cell coverage exists for VIS_CELLS only")
    if cells_out.shape != (n, rings * sectors) or cells_out.dtype != np.float32 or \
            not cells_out.flags.c_contiguous:
        raise ValueError(f"cells_out must be a C-contiguous ({n}, {rings * sectors}) float32 "
                         "array")
    return cells_out


@jit_parallel
def _segment_hit_kernel(child_start, child_count, tri_start, tri_count, centre, radius, tri,
                        points, normals, start, length, stack_size, out):
    for r in prange(points.shape[0]):
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        ox = points[r, 0] + start * nx
        oy = points[r, 1] + start * ny
        oz = points[r, 2] + start * nz
        reach = length[r] - start
        best = math.inf
        if reach <= 0.0:
            out[r] = best
            continue
        stack = np.empty(stack_size, dtype=np.int64)
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            node = stack[sp]
            # the node's sphere against the segment o + s n, 0 <= s <= min(reach, best)
            cx = centre[node, 0] - ox
            cy = centre[node, 1] - oy
            cz = centre[node, 2] - oz
            s = cx * nx + cy * ny + cz * nz
            top = reach if reach < best else best
            s = 0.0 if s < 0.0 else (top if s > top else s)
            qx, qy, qz = cx - s * nx, cy - s * ny, cz - s * nz
            rad = radius[node]
            if qx * qx + qy * qy + qz * qz > rad * rad * (1.0 + 1e-9) + 1e-300:
                continue
            if child_count[node] > 0:
                for c in range(child_start[node], child_start[node] + child_count[node]):
                    stack[sp] = c
                    sp += 1
                continue
            for i in range(tri_start[node], tri_start[node] + tri_count[node]):
                # Moller-Trumbore, either side of the triangle
                e1x = tri[i, 1, 0] - tri[i, 0, 0]
                e1y = tri[i, 1, 1] - tri[i, 0, 1]
                e1z = tri[i, 1, 2] - tri[i, 0, 2]
                e2x = tri[i, 2, 0] - tri[i, 0, 0]
                e2y = tri[i, 2, 1] - tri[i, 0, 1]
                e2z = tri[i, 2, 2] - tri[i, 0, 2]
                hx = ny * e2z - nz * e2y
                hy = nz * e2x - nx * e2z
                hz = nx * e2y - ny * e2x
                det = e1x * hx + e1y * hy + e1z * hz
                if det == 0.0:
                    continue
                inv = 1.0 / det
                tx = ox - tri[i, 0, 0]
                ty = oy - tri[i, 0, 1]
                tz = oz - tri[i, 0, 2]
                u = (tx * hx + ty * hy + tz * hz) * inv
                if u < 0.0 or u > 1.0:
                    continue
                kx = ty * e1z - tz * e1y
                ky = tz * e1x - tx * e1z
                kz = tx * e1y - ty * e1x
                v = (nx * kx + ny * ky + nz * kz) * inv
                if v < 0.0 or u + v > 1.0:
                    continue
                t = (e2x * kx + e2y * ky + e2z * kz) * inv
                if 0.0 <= t <= reach and t < best:
                    best = t
        out[r] = best + start if best < math.inf else math.inf


def surface_above(hierarchy, data, points, normals, start, length):
    """Distance from each point to the nearest surface straight above it
    (along its normal), looked for between ``start`` and ``length`` (per
    point); ``inf`` where there is none. The walk visits only nodes whose
    bounding sphere meets that short segment."""
    h, d = hierarchy, data
    n = len(points)
    out = np.empty(n)
    if n == 0:
        return out
    stack_size = _stack_size(h)
    length = np.ascontiguousarray(np.broadcast_to(np.asarray(length, dtype=np.float64), (n,)))
    _segment_hit_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.centre,
                        d.radius, d.tri, np.ascontiguousarray(points, dtype=np.float64),
                        np.ascontiguousarray(normals, dtype=np.float64), float(start), length,
                        stack_size, out)
    return out


@jit_parallel
def _winding_kernel(child_start, child_count, tri_start, tri_count, area, centre, radius,
                    normal_sum, tri_closed, tri, points, opening_eps, stack_size, out,
                    closed_part_root):
    inv_4pi = 0.25 / math.pi
    for r in prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        local = np.empty((3, 3))
        stack = np.empty(stack_size, dtype=np.int64)
        stack[0] = 0
        sp = 1
        total = 0.0
        while sp > 0:
            sp -= 1
            node = stack[sp]
            vx = centre[node, 0] - px
            vy = centre[node, 1] - py
            vz = centre[node, 2] - pz
            d2 = vx * vx + vy * vy + vz * vz
            rad = radius[node]
            if area[node] <= 0.0:
                continue  # no closed part below this node
            if closed_part_root[node] and d2 > rad * rad:
                continue  # outside a closed part's bound its winding number is 0
            if d2 > rad * rad and d2 >= opening_eps * max(area[node], rad * rad):
                # far: the node's dipole, sum A_i n_i, seen from the receiver
                d3 = d2 * math.sqrt(d2)
                total += (normal_sum[node, 0] * vx + normal_sum[node, 1] * vy
                          + normal_sum[node, 2] * vz) / d3
                continue
            if child_count[node] > 0:
                for c in range(child_start[node], child_start[node] + child_count[node]):
                    stack[sp] = c
                    sp += 1
                continue
            for i in range(tri_start[node], tri_start[node] + tri_count[node]):
                if tri_closed[i] == 0.0:
                    continue
                for c in range(3):
                    local[c, 0] = tri[i, c, 0] - px
                    local[c, 1] = tri[i, c, 1] - py
                    local[c, 2] = tri[i, c, 2] - pz
                total += triangle_solid_angle(local)
        out[r] = total * inv_4pi


def winding_numbers(hierarchy, data, points, *, opening_eps=4.0):
    """Winding number of the mesh's closed parts at each point (1 inside a closed
    part with outward normals, 0 outside), by the same hierarchy: exact solid
    angles near, node dipoles far (Barill et al. 2018, fast winding numbers);
    a closed part is skipped whole at points outside its bound, where its
    winding number is 0. Open parts are left out: they have no inside."""
    h, d = hierarchy, data
    out = np.zeros(len(points))
    if len(points) == 0:
        return out
    stack_size = _stack_size(h)
    _winding_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.closed_area,
                    d.centre, d.radius, d.closed_normal_sum, h.tri_closed, d.tri,
                    np.ascontiguousarray(points, dtype=np.float64),
                    float(opening_eps), stack_size, out, h.closed_part_root)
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


# receivers whose winding number passes through this ramp go from open to
# buried: inside another closed part every ray is blocked, which occluders
# counted from their front side alone cannot see
INSIDE_RAMP = (0.25, 0.75)


def inside_factor(winding):
    """1 outside every closed part, 0 inside one, linear across ``INSIDE_RAMP``."""
    lo, hi = INSIDE_RAMP
    return np.clip((hi - np.asarray(winding)) / (hi - lo), 0.0, 1.0)
