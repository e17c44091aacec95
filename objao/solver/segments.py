"""The nearest surface straight above each receiver, found on the refitted
tree: what clamps receiver offsets between close plates; and the inside
test's escape rays along the same normals, cast alone or by the same walk.

Walked a packet of receivers at a time, as the occlusion walk is: a node is
skipped for the whole packet when its sphere misses the sphere holding all the
packet's segments, else each lane tests its own segment; the sphere and
triangle tests are loops over the lanes without branches.
"""
import math

import numpy as np

from .._numba import jit_parallel, jit_serial, prange
from .lanes import (D2, FAR, LANE_ROWS, N_X, N_Y, N_Z, NEAR, P_X, P_Y, P_Z, TOTAL, VALUE,
                    packet_bound, push_children)
from .packets import LANES, morton_order, packet_starts
from .records import tree_record

__all__ = ["surface_above", "rays_escape", "ESCAPE_MARGIN"]

# rows of the lane block here: P the segment's start, N its direction, D2 its
# reach, TOTAL the nearest hit so far, NEAR the lanes a node's sphere meets;
# in a walk of both searches at once (BOTH), the offset search's own reach and
# whether the lane's ray has escaped so far (1) or met a triangle (0)
SHORT = FAR
ESCAPED = VALUE

# what a walk of segments looks for
RAYS = 0      # any triangle met along each ray (the inside test's escape rays)
NEAREST = 1   # the nearest triangle along each short segment (the offset search)
BOTH = 2      # the nearest within each segment's first stretch, and any along all of it


@jit_serial
def _segments_met(ln, weights, offset, cx, cy, cz, rad, boxes, node):
    """Each active lane whose segment ``o + s n``, ``0 <= s <= min(reach,
    best)`` (row D2 the reach, row TOTAL the nearest hit so far; a lane whose
    best is 0 has nothing left to find) meets the node's sphere and its box
    (centre, half extents; widened by a millionth of the radius, so that a
    segment along a face of it still meets it): row NEAR; returns how many.
    The offset search and the escape rays walk with it. A receiver's segment
    starts inside the spheres of the bottom clusters around it; their boxes
    often lie below it, which the box test sees (the escape rays, one thread:
    elephant 8.3 -> 3.5 ms, rocker-arm 13 -> 8.9, fandisk 3 -> 1; igea's dense
    patches hold their receivers' points, 178 -> 179; the offset search:
    stacked plates 46 -> 12 ms, box of balls 34 -> 16). The box is read from
    ``boxes[node]`` here: a row passed in is a view, a new reference to count
    atomically at every node (see :func:`objao.solver.lanes.decide_node`)."""
    L = LANES
    bound = rad * rad * (1.0 + 1e-9) + 1e-300
    pad = 1e-6 * rad + 1e-300
    lo_x, hi_x = boxes[node, 0] - boxes[node, 3] - pad, boxes[node, 0] + boxes[node, 3] + pad
    lo_y, hi_y = boxes[node, 1] - boxes[node, 4] - pad, boxes[node, 1] + boxes[node, 4] + pad
    lo_z, hi_z = boxes[node, 2] - boxes[node, 5] - pad, boxes[node, 2] + boxes[node, 5] + pad
    n_met = 0
    for l in range(L):
        nx, ny, nz = ln[N_X * L + l], ln[N_Y * L + l], ln[N_Z * L + l]
        px, py, pz = ln[P_X * L + l], ln[P_Y * L + l], ln[P_Z * L + l]
        qx = cx - px
        qy = cy - py
        qz = cz - pz
        best = ln[TOTAL * L + l]
        top = min(ln[D2 * L + l], best)
        s = min(max(qx * nx + qy * ny + qz * nz, 0.0), top)
        qx -= s * nx
        qy -= s * ny
        qz -= s * nz
        in_box = _meets_box(px, py, pz, nx, ny, nz, top, lo_x, lo_y, lo_z, hi_x, hi_y, hi_z)
        met = ((weights[offset + l] > 0.0) & (best > 0.0)
               & (qx * qx + qy * qy + qz * qz <= bound) & in_box)
        ln[NEAR * L + l] = 1.0 if met else 0.0
        n_met += met
    return n_met


@jit_serial(inline=True)
def _moller_trumbore(ln, l, ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z):
    """Lane ``l``'s segment against the triangle with corner a and edges e1,
    e2: the determinant and the hit's barycentrics u, v and distance t."""
    L = LANES
    nx, ny, nz = ln[N_X * L + l], ln[N_Y * L + l], ln[N_Z * L + l]
    hx = ny * e2z - nz * e2y
    hy = nz * e2x - nx * e2z
    hz = nx * e2y - ny * e2x
    det = e1x * hx + e1y * hy + e1z * hz
    inv = 1.0 / det
    tx = ln[P_X * L + l] - ax
    ty = ln[P_Y * L + l] - ay
    tz = ln[P_Z * L + l] - az
    u = (tx * hx + ty * hy + tz * hz) * inv
    kx = ty * e1z - tz * e1y
    ky = tz * e1x - tx * e1z
    kz = tx * e1y - ty * e1x
    v = (nx * kx + ny * ky + nz * kz) * inv
    t = (e2x * kx + e2y * ky + e2z * kz) * inv
    return det, u, v, t


@jit_serial(inline=True)
def _corner_and_edges(corners, i):
    """Triangle ``i``'s first corner and its two edges from it."""
    ax, ay, az = corners[i, 0, 0], corners[i, 0, 1], corners[i, 0, 2]
    return (ax, ay, az, corners[i, 1, 0] - ax, corners[i, 1, 1] - ay, corners[i, 1, 2] - az,
            corners[i, 2, 0] - ax, corners[i, 2, 1] - ay, corners[i, 2, 2] - az)


@jit_serial(inline=True)
def _nearer_hit(det, u, v, t, reach, best):
    """Whether a hit (Moller-Trumbore's determinant, barycentrics, distance)
    lies on the triangle, within ``reach`` and nearer than ``best``."""
    return ((det != 0.0) & (u >= 0.0) & (u <= 1.0) & (v >= 0.0) & (u + v <= 1.0) & (t >= 0.0)
            & (t <= reach) & (t < best))


@jit_serial(inline=True)
def _widened_hit(det, u, v, t, reach, margin):
    """Whether a ray meets the triangle within ``reach``, the test widened by
    ``margin`` (barycentrics, and distance as a share of the reach); a ray in
    the triangle's plane (det 0) counts as a hit too."""
    return (det == 0.0) | ((u >= -margin) & (v >= -margin) & (u + v <= 1.0 + margin)
                           & (t >= -margin * reach) & (t <= reach))


@jit_serial
def _hits(ln, corners, i):
    """Each meeting lane's segment against triangle ``i`` (Moller-Trumbore,
    either side): the nearest hit so far (row TOTAL) shortened."""
    L = LANES
    ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z = _corner_and_edges(corners, i)
    for l in range(L):
        det, u, v, t = _moller_trumbore(ln, l, ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z)
        best = ln[TOTAL * L + l]
        hit = (ln[NEAR * L + l] > 0.0) & _nearer_hit(det, u, v, t, ln[D2 * L + l], best)
        ln[TOTAL * L + l] = t if hit else best


@jit_serial
def _hits_and_escapes(ln, corners, i, margin):
    """Both searches at triangle ``i``, every meeting lane: the nearest hit
    within the offset search's reach (row SHORT) shortens row TOTAL as
    :func:`_hits` does, and a hit anywhere within the lane's reach (row D2),
    widened by ``margin`` as :func:`_any_hits` widens it, ends the lane's
    escape (row ESCAPED 0) and its reach becomes the short one: what is left
    to find is the nearest hit, and only within that."""
    L = LANES
    ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z = _corner_and_edges(corners, i)
    for l in range(L):
        det, u, v, t = _moller_trumbore(ln, l, ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z)
        met = ln[NEAR * L + l] > 0.0
        best = ln[TOTAL * L + l]
        short = ln[SHORT * L + l]
        reach = ln[D2 * L + l]
        hit = met & _nearer_hit(det, u, v, t, short, best)
        ln[TOTAL * L + l] = t if hit else best
        wide = met & _widened_hit(det, u, v, t, reach, margin)
        ln[ESCAPED * L + l] = 0.0 if wide else ln[ESCAPED * L + l]
        ln[D2 * L + l] = short if wide else reach


@jit_parallel
def _segments_kernel(tree, centre, radius, box, corners, points, directions, start, length,
                     order, packets, mode, margin, escape_reach, out, escaped):
    """Each receiver's segment ``p + s n``, ``start <= s <= length``, walked
    against the tree a packet at a time: the nearest hit's distance from
    ``p + start n`` (``mode`` NEAREST; inf where none), or, for rays (RAYS),
    0 where any triangle is met (widened by ``margin``) and inf where none is
    (row TOTAL). BOTH: the nearest hit as NEAREST finds it, and in
    ``escaped`` whether the segment's ray on to ``length + escape_reach``
    meets no triangle (1; widened by ``margin``) or meets one (0)."""
    L = LANES
    for p in prange(packets.shape[0] - 1):
        first = packets[p]
        m = packets[p + 1] - first
        ln = np.zeros(LANE_ROWS * L)
        stack = np.empty(tree.stack_size, dtype=np.int64)
        stack_w = np.zeros(tree.stack_size * L)
        packet = np.empty(4)
        longest = 0.0
        for l in range(m):
            r = order[first + l]
            for k in range(3):
                ln[(N_X + k) * L + l] = directions[r, k]
                ln[(P_X + k) * L + l] = points[r, k] + start * directions[r, k]
            reach = length[r] - start
            ln[SHORT * L + l] = reach
            ln[ESCAPED * L + l] = 1.0
            # both searches: the ray's reach first, the short one after a hit
            reach = reach + escape_reach if mode == BOTH else reach
            ln[D2 * L + l] = reach
            ln[TOTAL * L + l] = math.inf
            # an empty segment has nothing to find; a ray is always walked
            stack_w[l] = 1.0 if (reach > 0.0) | (mode != NEAREST) else 0.0
            longest = max(longest, reach)
        packet_bound(ln, m, packet)
        # a sphere holding every point of every segment of the packet
        reach_all = packet[3] + longest
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            node = stack[sp]
            cx, cy, cz = centre[node, 0], centre[node, 1], centre[node, 2]
            rad = radius[node]
            # short segments: skip what lies beyond all of them (rays reach past
            # the root's bound, where this never skips)
            dx, dy, dz = cx - packet[0], cy - packet[1], cz - packet[2]
            gap = math.sqrt(dx * dx + dy * dy + dz * dz) - reach_all
            if (mode == NEAREST) and gap > rad * (1.0 + 1e-9):
                continue
            if _segments_met(ln, stack_w, sp * L, cx, cy, cz, rad, box, node) == 0:
                continue
            if tree.child_count[node] > 0:
                sp = push_children(tree, node, stack, stack_w, sp, ln)
                continue
            for i in range(tree.tri_start[node], tree.tri_start[node] + tree.tri_count[node]):
                if mode == NEAREST:
                    _hits(ln, corners, i)
                elif mode == RAYS:
                    _any_hits(ln, corners, i, margin)
                else:
                    _hits_and_escapes(ln, corners, i, margin)
        for l in range(m):
            out[order[first + l]] = ln[TOTAL * L + l]
            if mode == BOTH:
                escaped[order[first + l]] = ln[ESCAPED * L + l]


def surface_above(hierarchy, data, points, normals, start, length, order=None,
                  escape_reach=None):
    """Distance from each point to the nearest surface straight above it
    (along its normal), looked for between ``start`` and ``length`` (per
    point); ``inf`` where there is none. The walk visits only nodes whose
    bounding sphere meets that short segment. ``order``: the points' packet
    order (default their Morton order; any order gives the same distances).

    ``escape_reach``: also whether each ray goes on from ``start`` to
    ``length + escape_reach`` without meeting a triangle (widened by
    ``ESCAPE_MARGIN``, as :func:`rays_escape` tests), in the same walk; then
    ``(distances, escaped)``. The distances are the same to the last bit:
    the walk goes on past what the offset search alone would visit, and a
    lane's reach falls back to its short one once its ray has met anything.
    A receiver lifted along its normal by at most half the distance found
    (:func:`objao.geometry.clamp_offsets`) lies on that ray, so a ray that
    escapes here escapes from the receiver too, up to ``escape_reach``."""
    h, d = hierarchy, data
    n = len(points)
    out = np.empty(n)
    both = escape_reach is not None
    escaped = np.ones(n if both else 0)
    if n == 0:
        return (out, escaped.astype(np.bool_)) if both else out
    points = np.ascontiguousarray(points, dtype=np.float64)
    # always a writable copy: a read-only view (broadcast_to of an array already
    # (n,)) would make numba compile the kernel a second time for it
    length = np.array(np.broadcast_to(np.asarray(length, dtype=np.float64), (n,)))
    _segments_kernel(tree_record(h), d.centre, d.radius, d.box, d.tri, points,
                     np.ascontiguousarray(normals, dtype=np.float64), float(start), length,
                     morton_order(points) if order is None else order, packet_starts(n),
                     BOTH if both else NEAREST, ESCAPE_MARGIN if both else 0.0,
                     float(escape_reach) if both else 0.0, out, escaped)
    distances = np.where(out < math.inf, out + float(start), math.inf)
    return (distances, escaped > 0.0) if both else distances


# the escape test's hit test is widened by this much (barycentrics and
# distance along the ray): a ray through an edge or a corner then counts as a
# hit on both sides, so rounding never lets it pass between two triangles
ESCAPE_MARGIN = 1e-7


@jit_serial
def _any_hits(ln, corners, i, margin):
    """Each meeting lane's ray against triangle ``i`` (either side, widened by
    ``margin``): a hit ends the lane (row TOTAL set to 0, which no node test
    passes again)."""
    L = LANES
    ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z = _corner_and_edges(corners, i)
    for l in range(L):
        det, u, v, t = _moller_trumbore(ln, l, ax, ay, az, e1x, e1y, e1z, e2x, e2y, e2z)
        hit = (ln[NEAR * L + l] > 0.0) & _widened_hit(det, u, v, t, ln[D2 * L + l], margin)
        ln[TOTAL * L + l] = 0.0 if hit else ln[TOTAL * L + l]


@jit_serial(inline=True)
def _meets_box(px, py, pz, nx, ny, nz, reach, lo_x, lo_y, lo_z, hi_x, hi_y, hi_z):
    """Whether the segment ``p + s n``, ``0 <= s <= reach``, meets the box
    ``[lo, hi]`` (slabs; a segment parallel to a slab is bounded by it only
    where it starts between its planes, since 0 * inf would be NaN)."""
    ix, iy, iz = 1.0 / nx, 1.0 / ny, 1.0 / nz
    ax = -math.inf if nx == 0.0 else (lo_x - px) * ix
    bx = math.inf if nx == 0.0 else (hi_x - px) * ix
    ay = -math.inf if ny == 0.0 else (lo_y - py) * iy
    by = math.inf if ny == 0.0 else (hi_y - py) * iy
    az = -math.inf if nz == 0.0 else (lo_z - pz) * iz
    bz = math.inf if nz == 0.0 else (hi_z - pz) * iz
    enter = max(max(min(ax, bx), min(ay, by)), max(min(az, bz), 0.0))
    leave = min(min(max(ax, bx), max(ay, by)), min(max(az, bz), reach))
    inside_x = (nx != 0.0) | ((px >= lo_x) & (px <= hi_x))
    inside_y = (ny != 0.0) | ((py >= lo_y) & (py <= hi_y))
    inside_z = (nz != 0.0) | ((pz >= lo_z) & (pz <= hi_z))
    return (enter <= leave) & inside_x & inside_y & inside_z


def rays_escape(hierarchy, data, points, directions, reach, order=None):
    """Whether the ray from each point along its unit direction, up to
    ``reach``, meets no triangle of the refitted tree (a conservative test:
    the hit test is widened by ``ESCAPE_MARGIN``, so a ray that grazes an
    edge or passes through a corner counts as a hit). ``order``: as for
    :func:`surface_above`.

    Where the ray leaves every closed part's bound without a hit, the point
    lies outside them all: their winding number there is exactly 0, for a
    winding number changes only where a path crosses the surface."""
    h, d = hierarchy, data
    n = len(points)
    if n == 0:
        return np.zeros(0, dtype=np.bool_)
    points = np.ascontiguousarray(points, dtype=np.float64)
    nearest = np.empty(n)
    _segments_kernel(tree_record(h), d.centre, d.radius, d.box, d.tri, points,
                     np.ascontiguousarray(directions, dtype=np.float64), 0.0,
                     np.full(n, float(reach)), morton_order(points) if order is None else order,
                     packet_starts(n), RAYS, ESCAPE_MARGIN, 0.0, nearest, np.empty(0))
    return nearest > 0.0
