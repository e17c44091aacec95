"""Generalised winding numbers of a mesh's closed parts on the hierarchy (the
inside test): a receiver buried inside another closed part sees nothing.

Exact solid angles near, node dipoles far (Barill et al. 2018, fast winding
numbers), walked a packet of receivers at a time as the occlusion walk is
(:mod:`objao.solver.walk`): every lane takes a node's dipole or opens it by
its own test, the packet's traversal is shared, and the dipoles and solid
angles are loops over the lanes without branches.
"""
import math

import numpy as np

from .._numba import jit_parallel, jit_serial, prange
from ..kernels import atan2_branchless, solid_angle_terms
from .lanes import (ALL_FAR, LANE_ROWS, MIXED, NEAR, P_X, P_Y, P_Z, TOTAL, classify, packet_bound,
                    push_children)
from .packets import LANES, morton_order, order_of_subset, packet_starts
from .records import tree_record
from .segments import rays_escape

__all__ = ["winding_numbers", "escape_reach", "inside_factor", "buried", "INSIDE_RAMP"]


@jit_serial
def _outside_box(ln, l, box, node):
    """Whether lane ``l``'s point lies outside the node's box (centre, half extents)."""
    L = LANES
    return ((abs(ln[P_X * L + l] - box[node, 0]) > box[node, 3])
            | (abs(ln[P_Y * L + l] - box[node, 1]) > box[node, 4])
            | (abs(ln[P_Z * L + l] - box[node, 2]) > box[node, 5]))


@jit_serial
def _packet_outside_box(packet, box, node):
    """Whether the packet's bounding sphere lies wholly outside the node's box."""
    d2 = 0.0
    for k in range(3):
        gap = max(abs(packet[k] - box[node, k]) - box[node, 3 + k], 0.0)
        d2 += gap * gap
    return d2 > packet[3] * packet[3]


@jit_serial
def _dipoles(ln, weights, offset, cx, cy, cz, nsx, nsy, nsz, bound2, threshold, kind,
             closed_root, box, node):
    """One node, every lane: the node's dipole ``sum A_i n_i`` where the lane
    takes it whole (added to TOTAL), else the lane opens it (NEAR). The root of
    a closed part adds nothing at lanes outside its bound or its box, where its
    winding number is exactly 0 (a dipole there would add its error). Returns
    the lanes opening it."""
    L = LANES
    n_near = 0
    for l in range(L):
        w = weights[offset + l]
        vx = cx - ln[P_X * L + l]
        vy = cy - ln[P_Y * L + l]
        vz = cz - ln[P_Z * L + l]
        d2 = vx * vx + vy * vy + vz * vz
        far = (d2 > bound2) & (d2 >= threshold)
        far = True if kind == ALL_FAR else (far if kind == MIXED else False)
        outside = closed_root & ((d2 > bound2) | _outside_box(ln, l, box, node))
        inv = 1.0 / (d2 * math.sqrt(d2))
        dipole = (nsx * vx + nsy * vy + nsz * vz) * inv
        ln[TOTAL * L + l] += dipole if far & (w > 0.0) & (not outside) else 0.0
        near = w if not (far | outside) else 0.0
        ln[NEAR * L + l] = near
        n_near += near > 0.0
    return n_near


@jit_serial
def _solid_angles(ln, corners, i):
    """Every opening lane's signed solid angle of triangle ``i`` (Van Oosterom
    and Strackee: :func:`objao.kernels.solid_angle_terms`), into TOTAL."""
    L = LANES
    for l in range(L):
        px, py, pz = ln[P_X * L + l], ln[P_Y * L + l], ln[P_Z * L + l]
        ax, ay, az = corners[i, 0, 0] - px, corners[i, 0, 1] - py, corners[i, 0, 2] - pz
        bx, by, bz = corners[i, 1, 0] - px, corners[i, 1, 1] - py, corners[i, 1, 2] - pz
        cx, cy, cz = corners[i, 2, 0] - px, corners[i, 2, 1] - py, corners[i, 2, 2] - pz
        det, den = solid_angle_terms(ax, ay, az, bx, by, bz, cx, cy, cz)
        angle = 2.0 * atan2_branchless(det, den)
        ok = (ln[NEAR * L + l] > 0.0) & ((det != 0.0) | (den != 0.0))
        ln[TOTAL * L + l] += angle if ok else 0.0


@jit_parallel
def _winding_kernel(tree, area, centre, radius, normal_sum, tri_closed, closed_part_root,
                    corners, points, order, packets, opening_eps, box, out):
    L = LANES
    inv_4pi = 0.25 / math.pi
    for p in prange(packets.shape[0] - 1):
        first = packets[p]
        m = packets[p + 1] - first
        ln = np.zeros(LANE_ROWS * L)
        stack = np.empty(tree.stack_size, dtype=np.int64)
        stack_w = np.zeros(tree.stack_size * L)
        packet = np.empty(4)
        for l in range(m):
            r = order[first + l]
            ln[P_X * L + l] = points[r, 0]
            ln[P_Y * L + l] = points[r, 1]
            ln[P_Z * L + l] = points[r, 2]
            stack_w[l] = 1.0
        packet_bound(ln, m, packet)
        stack[0] = 0
        sp = 1
        while sp > 0:
            sp -= 1
            node = stack[sp]
            if area[node] <= 0.0:
                continue  # no closed part below this node
            rad2 = radius[node] * radius[node]
            threshold = opening_eps * max(area[node], rad2)
            kind = classify(centre[node, 0], centre[node, 1], centre[node, 2], rad2, threshold,
                            threshold, packet)
            closed_root = closed_part_root[node] != 0
            if closed_root and (kind == ALL_FAR or _packet_outside_box(packet, box, node)):
                continue  # the whole packet outside these closed parts' bound or box: 0
            n_near = _dipoles(ln, stack_w, sp * L, centre[node, 0], centre[node, 1],
                              centre[node, 2], normal_sum[node, 0], normal_sum[node, 1],
                              normal_sum[node, 2], rad2, threshold, kind, closed_root, box, node)
            if n_near == 0:
                continue
            if tree.child_count[node] > 0:
                sp = push_children(tree, node, stack, stack_w, sp, ln)
                continue
            for i in range(tree.tri_start[node], tree.tri_start[node] + tree.tri_count[node]):
                if tri_closed[i] != 0.0:
                    _solid_angles(ln, corners, i)
        for l in range(m):
            out[order[first + l]] = ln[TOTAL * L + l] * inv_4pi


def escape_reach(hierarchy, data):
    """How far the inside test's escape rays go (4 radii of the root's sphere,
    which holds the mesh), or None where it casts none (several parts, or an
    open one): for a search that casts them beside its own
    (:func:`objao.solver.receivers.tree_hits`)."""
    h = hierarchy
    return 4.0 * float(data.radius[0]) if h.part_count == 1 and bool(h.part_closed[0]) else None


def winding_numbers(hierarchy, data, points, *, opening_eps=4.0, order=None, directions=None,
                    escaped=None):
    """Winding number of the mesh's closed parts at each point (1 inside a closed
    part with outward normals, 0 outside), by the same hierarchy: exact solid
    angles near, node dipoles far (Barill et al. 2018, fast winding numbers);
    a closed part is skipped whole at points outside its bound or its
    axis-aligned box, where its winding number is 0. Open parts are left out:
    they have no inside.
    ``order``: the points' packet order (default their Morton order), for a
    caller that walks the same points again.

    ``directions`` (unit, one per point; the receivers' normals): where the
    mesh is one closed part, a point whose ray along its direction leaves the
    mesh's bound without meeting a triangle (:func:`rays_escape`) lies
    outside, and its winding number is 0 without the walk. Only the others
    are walked. A receiver on a single closed part lies inside it only where
    the part passes through itself, and its walk is the part's whole near
    field: on igea (one closed part, 134k receivers) the inside test took
    621 ms on one thread, 160 ms with the rays (all of them escape). Where
    there are several parts the rays mostly meet another part (the box of
    balls: 27 % escape) and the walk already skips each part outside whose
    box a point lies, so the rays are not cast.

    ``escaped``: those rays' flags, cast already by the offset search's walk
    (:func:`objao.solver.receivers.tree_hits` with :func:`escape_reach`),
    along the same directions from the same points; then none are cast here."""
    h, d = hierarchy, data
    out = np.zeros(len(points))
    if len(points) == 0:
        return out
    points = np.ascontiguousarray(points, dtype=np.float64)
    reach = escape_reach(h, d)
    if reach is not None and (directions is not None or escaped is not None):
        # the root's sphere holds the mesh: from inside it, 4 radii leave it
        if escaped is None:
            escaped = rays_escape(h, d, points, directions, reach, order=order)
        walked = np.flatnonzero(~np.asarray(escaped, dtype=np.bool_))
        if len(walked) < len(points):
            out[walked] = winding_numbers(
                h, d, points[walked], opening_eps=opening_eps,
                order=None if order is None else order_of_subset(order, walked, len(points)))
            return out
    # a closed part's axis-aligned box (d.box) is a tighter bound than its
    # sphere where parts are long or flat (plates stacked in a pile, shafts): a
    # point outside it has winding number 0 too
    # the nodes above the parts hold whole parts too: outside their bound or
    # box the closed parts below them add exactly 0 (the box receivers of the
    # box of balls: inside test 47.6 -> 45.3 ms one thread, gearbox 34.8 -> 30.7)
    whole_parts = ((h.closed_part_root != 0) | (h.node_part < 0)).astype(np.int8)
    _winding_kernel(tree_record(h), d.closed_area, d.centre, d.radius, d.closed_normal_sum,
                    h.tri_closed, whole_parts, d.tri, points,
                    morton_order(points) if order is None else order,
                    packet_starts(len(points)), float(opening_eps), d.box, out)
    return out


# receivers whose winding number passes through this ramp go from open to
# buried: inside another closed part every ray is blocked, which occluders
# counted from their front side alone cannot see
INSIDE_RAMP = (0.25, 0.75)


def inside_factor(winding):
    """1 outside every closed part, 0 inside one, linear across ``INSIDE_RAMP``."""
    lo, hi = INSIDE_RAMP
    return np.clip((hi - np.asarray(winding)) / (hi - lo), 0.0, 1.0)


def buried(winding):
    """Where a receiver lies inside a closed part (its inside factor 0): its AO
    is 0 whatever its cells hold and nothing is open there (its bent normal is
    its normal), so the solvers leave its walk out."""
    return inside_factor(winding) == 0.0
