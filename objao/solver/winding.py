"""Generalised winding numbers of a mesh's closed parts on the hierarchy (the
inside test): a receiver buried inside another closed part sees nothing."""
import math

import numpy as np

from .._numba import jit_parallel, prange
from ..kernels import triangle_solid_angle
from .common import _stack_size

__all__ = ["winding_numbers", "inside_factor", "INSIDE_RAMP"]


@jit_parallel
def _winding_kernel(child_start, child_count, tri_start, tri_count, area, centre, radius,
                    normal_sum, tri_closed, tri, points, opening_eps, stack_size, out):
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
    angles near, node dipoles far (Barill et al. 2018, fast winding numbers).
    Open parts are left out: they have no inside."""
    h, d = hierarchy, data
    out = np.zeros(len(points))
    if len(points) == 0:
        return out
    stack_size = _stack_size(h)
    _winding_kernel(h.child_start, h.child_count, h.tri_start, h.tri_count, d.closed_area,
                    d.centre, d.radius, d.closed_normal_sum, h.tri_closed, d.tri,
                    np.ascontiguousarray(points, dtype=np.float64),
                    float(opening_eps), stack_size, out)
    return out


# receivers whose winding number passes through this ramp go from open to
# buried: inside another closed part every ray is blocked, which occluders
# counted from their front side alone cannot see
INSIDE_RAMP = (0.25, 0.75)


def inside_factor(winding):
    """1 outside every closed part, 0 inside one, linear across ``INSIDE_RAMP``."""
    lo, hi = INSIDE_RAMP
    return np.clip((hi - np.asarray(winding)) / (hi - lo), 0.0, 1.0)
