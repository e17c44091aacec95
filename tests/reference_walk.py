"""The per-receiver walks that the packet walks replaced (objao 0.2, with the
far-field term of 0.3): each receiver pays its own traversal, scalar float64.

Kept as a reference: the packet walk makes exactly these decisions per lane,
so on the same receivers both must give the same occlusion and visits (to
rounding, or bit for bit while both compute in float64 in the same order).
"""
import math

import numpy as np
import numba

from objao.kernels import (GRID_SCRATCH, deposit_direction, falloff_weight, node_projected_area,
                           open_moment, point_form_factor)
from objao.kernels import (SPLAT_FROM, auto_element_eps, auto_splat, cell_capacity,
                           cell_directions, cell_layout, split_scratch_size, triangle_solid_angle)
from objao.solver.common import _frame, _hidden, _saturated
from objao.solver.exact import _exact_triangle

@numba.njit(cache=True)
def _blend(d2, threshold, zone):
    """Weight of the far-field (coarse) evaluation: 0 open, 1 coarse, smooth between."""
    lo = (1.0 - zone) * threshold
    if d2 <= lo:
        return 0.0
    if zone <= 0.0:
        return 1.0
    w = (d2 - lo) / (2.0 * zone * threshold)
    return 1.0 if w >= 1.0 else w



SKIP_NODES = 1
SKIP_EXACT_TRIANGLES = 2
SKIP_POINT_TRIANGLES = 4
SKIP_DEPOSITS = 8


@numba.njit(parallel=True, cache=True)
def _hierarchy_kernel(child_start, child_count, tri_start, tri_count, area, centre, radius,
                      sh_residual, flat_normal,
                      tri, tri_area, tri_normal, tri_centre, tri_radius2, node_weight, tri_weight,
                      points, normals, tangents, opening_eps, element_eps, zone, max_distance,
                      falloff_mode, visibility, rings, sectors, capacity, layout, two_sided,
                      stack_size, out, visits, directions, bent, cells_out, skip, cull_hidden, box, fan_start, fan_count,
                      fan_corners, splat):
    ncells = rings * sectors
    n_split = split_scratch_size(rings, sectors)
    for r in numba.prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        tx, ty, tz, bx, by, bz = _frame(normals, tangents, r)
        local = np.empty((3, 3))
        poly = np.empty((4, 3))
        cov = np.zeros((1, ncells))
        grid = np.empty(GRID_SCRATCH)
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
            # wholly below the tangent plane (its sphere or its box, as centre
            # and half extents), or beyond the distance limit: no effect
            if vx * nx + vy * ny + vz * nz < -rad:
                continue
            if ((box[node, 0] - px) * nx + (box[node, 1] - py) * ny + (box[node, 2] - pz) * nz
                    + box[node, 3] * abs(nx) + box[node, 4] * abs(ny) + box[node, 5] * abs(nz)
                    < 0.0):
                continue
            if falloff_mode != 0 and math.sqrt(d2) - rad >= max_distance:
                continue
            threshold = opening_eps * max(area[node], rad * rad)
            far = _blend(d2, threshold, zone) if d2 > rad * rad else 0.0
            if far > 0.0 and (skip & SKIP_NODES) == 0:
                d = math.sqrt(d2)
                inv_d = 1.0 / d  # the walk's directions, rounded as it rounds them
                ux, uy, uz = vx * inv_d, vy * inv_d, vz * inv_d
                cos_r = ux * nx + uy * ny + uz * nz
                if cos_r > 0.0:
                    # the exact term of the node's vector area plus nine SH terms
                    # of the rest, as a point kernel at the centre. Not regularised
                    # (d^2 + A/pi, exact on a facing disc's axis): over a cluster
                    # seen from outside its bound the mean 1/r^2 exceeds 1/d^2,
                    # which the regularisation made worse (measured: eps 2 MAE
                    # 0.0075 -> 0.0059 fandisk, 0.0117 -> 0.0085 rocker-arm); the
                    # opening rule keeps the term bounded (d^2 > R^2, d^2 >= eps A)
                    value = (node_projected_area(sh_residual, flat_normal, node, ux, uy, uz,
                                                 two_sided)
                             * cos_r / (math.pi * d2)
                             * w * far * node_weight[node]
                             * falloff_weight(d, max_distance, falloff_mode))
                    total += value
                    if (visibility == 1 and value > 0.0 and (skip & SKIP_DEPOSITS) == 0
                            and not (cull_hidden and _hidden(cov, 0, capacity, ux, uy, uz, rad * inv_d,
                                                             tx, ty, tz, bx, by, bz, rings,
                                                             sectors))):
                        # the image of the node's flat part: its unit normal, and
                        # the share of its area it holds as its flatness
                        fx, fy, fz = flat_normal[node, 0], flat_normal[node, 1], flat_normal[node, 2]
                        flen = math.sqrt(fx * fx + fy * fy + fz * fz)
                        flat = min(flen / area[node], 1.0) if area[node] > 0.0 and flen > 0.0 else 0.0
                        inv = 1.0 / flen if flen > 0.0 else 0.0
                        deposit_direction(cov, 0, value, ux, uy, uz, rad * inv_d, tx, ty, tz,
                                          bx, by, bz, layout, fx * inv, fy * inv, fz * inv, flat,
                                          splat[r])
            near = w * (1.0 - far)
            if near <= 0.0:
                continue
            if fan_count[node] > 0:
                # a polygon node: its region's flat convex polygon, exactly
                for t in range(fan_start[node], fan_start[node] + fan_count[node]):
                    count += 1
                    if (skip & SKIP_EXACT_TRIANGLES) == 0:
                        total += _exact_triangle(fan_corners, t, px, py, pz, nx, ny, nz, tx, ty,
                                                 tz, bx, by, bz, local, poly, max_distance,
                                                 falloff_mode, near * node_weight[node],
                                                 visibility, cov, 0, layout, grid, cells,
                                                 weights, two_sided)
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
                tfar = _blend(e2, element_eps * max(a, t2), zone) if e2 > t2 else 0.0
                tw = near * tri_weight[i]
                if tfar > 0.0 and (skip & SKIP_POINT_TRIANGLES) == 0:
                    e = math.sqrt(e2)
                    # the plain point kernel, for the node term's reason; outside
                    # the triangle's bound it stays below 0.42
                    value = (point_form_factor(wx, wy, wz, a, tri_normal[i, 0], tri_normal[i, 1],
                                               tri_normal[i, 2], nx, ny, nz, two_sided)
                             * tw * tfar * falloff_weight(e, max_distance, falloff_mode))
                    total += value
                    inv_e = 1.0 / e
                    spread = math.sqrt(t2) * inv_e
                    if (visibility == 1 and value > 0.0 and (skip & SKIP_DEPOSITS) == 0
                            and not (cull_hidden and _hidden(cov, 0, capacity, wx * inv_e,
                                                             wy * inv_e, wz * inv_e, spread, tx,
                                                             ty, tz, bx, by, bz, rings,
                                                             sectors))):
                        deposit_direction(cov, 0, value, wx * inv_e, wy * inv_e, wz * inv_e,
                                          spread,
                                          tx, ty, tz, bx, by, bz, layout, tri_normal[i, 0],
                                          tri_normal[i, 1], tri_normal[i, 2], 1.0, splat[r])
                if tfar < 1.0 and (skip & SKIP_EXACT_TRIANGLES) == 0:
                    total += _exact_triangle(tri, i, px, py, pz, nx, ny, nz, tx, ty, tz, bx, by,
                                             bz, local, poly, max_distance, falloff_mode,
                                             tw * (1.0 - tfar), visibility, cov, 0, layout,
                                             grid, cells, weights, two_sided)
        out[r] = _saturated(cov, 0, capacity) if visibility == 1 else total
        visits[r] = count
        if visibility == 1 and bent.shape[0] > 0:
            bent[r, 0], bent[r, 1], bent[r, 2] = open_moment(cov, 0, capacity, directions)
        if cells_out.shape[0] > 0:
            for c in range(ncells):
                cells_out[r, c] = cov[0, c]




def per_receiver_walk(hierarchy, data, points, normals, *, opening_eps=4.0, zone=0.1,
                      max_distance=0.0, falloff_mode=0, visibility=1, rings=4, sectors=12,
                      node_weight=None, tri_weight=None, two_sided=False, tangents=None,
                      bent=False, cull_hidden=False, splat=None, element_eps=None):
    """Occlusion, visits (and open moments with ``bent=True``) of the per-receiver walk."""
    h, d = hierarchy, data
    n = len(points)
    out = np.zeros(n)
    visits = np.zeros(n, dtype=np.int64)
    node_weight = np.ones(h.node_count) if node_weight is None else node_weight
    tri_weight = np.ones(len(h.tri_order)) if tri_weight is None else tri_weight
    stack_size = int((h.level.max() + 2) * (h.child_count.max() + 1) + 1)
    moments = np.zeros((n, 3)) if bent else np.zeros((0, 3))
    directions = cell_directions(rings, sectors) if bent else np.zeros((0, 3))
    tangents = np.zeros((0, 3)) if tangents is None else np.ascontiguousarray(tangents, float)
    no_splat = np.zeros(n, dtype=np.bool_)
    if element_eps is None:
        element_eps = auto_element_eps(opening_eps)
    splat = auto_splat(h.part_count) if splat is None else splat
    if visibility == 1 and not cull_hidden and splat:
        # the walk splats the far field's deposits of a receiver whose plain sum
        # reaches SPLAT_FROM, on a tree of one part (kernels.cells): the plain
        # sums first, then the cells
        plain = per_receiver_walk(h, d, points, normals, opening_eps=opening_eps, zone=zone,
                                  max_distance=max_distance, falloff_mode=falloff_mode,
                                  visibility=0, rings=rings, sectors=sectors,
                                  node_weight=node_weight, tri_weight=tri_weight,
                                  two_sided=two_sided, tangents=tangents if len(tangents) else None,
                                  element_eps=element_eps)
        splat = plain[0] >= SPLAT_FROM
    else:
        splat = no_splat
    _hierarchy_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.area, d.centre,
                      d.radius, d.sh_residual, d.flat_normal, d.tri, d.tri_area, d.tri_normal,
                      d.tri_centre, d.tri_radius2, np.ascontiguousarray(node_weight, float),
                      np.ascontiguousarray(tri_weight, float),
                      np.ascontiguousarray(points, float), np.ascontiguousarray(normals, float),
                      tangents, float(opening_eps), float(element_eps), float(zone),
                      float(max_distance),
                      int(falloff_mode), int(visibility), int(rings), int(sectors),
                      cell_capacity(rings, sectors), cell_layout(rings, sectors), bool(two_sided),
                      stack_size, out, visits,
                      directions, moments, np.zeros((0, rings * sectors), dtype=np.float32), 0,
                      bool(cull_hidden), _node_box_centres(h, d.tri), d.fan_start,
                      # polygon nodes are opened under a distance falloff
                      d.fan_count if falloff_mode == 0 else np.zeros_like(d.fan_count),
                      d.fan_corners, splat)
    return (out, visits, moments) if bent else (out, visits)


@numba.njit(parallel=True, cache=True)
def _winding_kernel(child_start, child_count, tri_start, tri_count, area, centre, radius,
                    normal_sum, tri_closed, tri, points, opening_eps, stack_size, out,
                    closed_part_root, box):
    inv_4pi = 0.25 / math.pi
    for r in numba.prange(points.shape[0]):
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
            if closed_part_root[node] and (
                    d2 > rad * rad or abs(px - box[node, 0]) > box[node, 3]
                    or abs(py - box[node, 1]) > box[node, 4]
                    or abs(pz - box[node, 2]) > box[node, 5]):
                continue  # outside a closed part's bound or box its winding number is 0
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

def _node_box_centres(h, corners):
    """Every node's axis-aligned box as centre and half extents, as the walks
    take it: the corners of every triangle in its subtree, gathered node by
    node (a node with none: an empty box)."""
    lo = np.full((len(h.child_count), 3), np.inf)
    hi = np.full((len(h.child_count), 3), -np.inf)
    for root in range(len(h.child_count)):
        todo, tris = [root], []
        while todo:
            node = todo.pop()
            if h.child_count[node] > 0:
                todo.extend(range(h.child_start[node], h.child_start[node] + h.child_count[node]))
            else:
                tris.extend(range(h.tri_start[node], h.tri_start[node] + h.tri_count[node]))
        if tris:
            pts = corners[tris].reshape(-1, 3)
            lo[root], hi[root] = pts.min(axis=0), pts.max(axis=0)
    return np.ascontiguousarray(np.hstack([0.5 * (lo + hi), 0.5 * (hi - lo)]))


def per_receiver_winding(hierarchy, data, points, opening_eps=4.0):
    """The winding numbers of the per-receiver walk (objao 0.2), with a closed
    part skipped at points outside its axis-aligned box too."""
    h, d = hierarchy, data
    out = np.zeros(len(points))
    stack_size = int((h.level.max() + 2) * (h.child_count.max() + 1) + 1)
    _winding_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.closed_area,
                    d.centre, d.radius, d.closed_normal_sum, h.tri_closed, d.tri,
                    np.ascontiguousarray(points, dtype=np.float64), float(opening_eps),
                    stack_size, out, h.closed_part_root, _node_box_centres(h, d.tri))
    return out


@numba.njit(parallel=True, cache=True)
def _segment_hit_kernel(child_start, child_count, tri_start, tri_count, centre, radius, tri,
                        points, normals, start, length, stack_size, out):
    for r in numba.prange(points.shape[0]):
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

def per_receiver_surface_above(hierarchy, data, points, normals, start, length):
    """``surface_above`` of the per-receiver walk (objao 0.2)."""
    h, d = hierarchy, data
    n = len(points)
    out = np.empty(n)
    stack_size = int((h.level.max() + 2) * (h.child_count.max() + 1) + 1)
    length = np.ascontiguousarray(np.broadcast_to(np.asarray(length, dtype=np.float64), (n,)))
    _segment_hit_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.centre,
                        d.radius, d.tri, np.ascontiguousarray(points, dtype=np.float64),
                        np.ascontiguousarray(normals, dtype=np.float64), float(start), length,
                        stack_size, out)
    return out
