"""The nearest surface straight above each receiver, found on the refitted
tree: what clamps receiver offsets between close plates."""
import math

import numpy as np

from .._numba import jit_parallel, prange
from .common import _stack_size

__all__ = ["surface_above"]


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


