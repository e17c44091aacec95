"""The packet walk's loops over lanes (one lane per receiver of a packet).

Each function here runs one loop over the ``LANES`` receivers of a packet for
one node or triangle, written without branches (selects only) so that LLVM
turns it into SIMD code (packed ``...pd`` instructions on ymm registers; see
``objao bench simd``). A packet's per-lane data is one flat float64 array of
rows of ``LANES`` values (the ``_ROW`` constants): each loop then reads and
writes one base pointer at constant offsets. Rows of a 2D array, or separate
arrays, keep LLVM from proving the rows apart, and it leaves the loop scalar
(measured: 64 against 35 ns for the 16-lane decision loop).

The results are those of a walk of each receiver alone, to rounding: the same
decisions, the same kernels (the point kernel, the far-field node term, the
cell a direction falls in; the clipped-triangle form factor in
:mod:`.exact_lanes`), evaluated lane by lane.
"""
import math

import numpy as np

from .._numba import jit_serial
from ..kernels import falloff_weight, projected_area_from
from .packets import LANES

# rows of the lane block: receiver data, then the current node's or triangle's
P_X, P_Y, P_Z, N_X, N_Y, N_Z, T_X, T_Y, T_Z, B_X, B_Y, B_Z = range(12)
(V_X, V_Y, V_Z, D2, FAR, NEAR, VALUE, U_X, U_Y, U_Z, DIST, TOTAL, W, SPREAD, D_X, D_Y, TRI_W,
 PIECE, ABOVE, CELL) = range(12, 32)
LANE_ROWS = 32

# which occluders a lane takes, by the rigid piece they ride (see pieces.py):
# all; all but its own piece's (a frame of an animation, the own piece's term
# kept); or its own piece's alone (that kept term)
ALL_PIECES = 0
OTHER_PIECES = 1
OWN_PIECE = 2

# how a node or triangle stands to a whole packet, from the packet's bound
MIXED = 0      # lanes decide one by one
ALL_FAR = 1    # every lane takes it whole (blend 1)
ALL_NEAR = 2   # every lane opens it (blend 0)
# the packet tests are made conservative by this relative margin, so that no
# rounding lets a lane's own test disagree with the packet's
_MARGIN = 1e-9
# a lane is behind a triangle where the triangle's normal and the direction
# to its centre agree beyond this squared cosine (a cosine of 1e-6: far above
# the rounding of the exact kernel's own front-facing test)
_BEHIND = 1e-12


@jit_serial
def packet_bound(ln, m, packet):
    """Centre and radius of a sphere holding the packet's ``m`` receivers."""
    L = LANES
    cx = 0.0
    cy = 0.0
    cz = 0.0
    for l in range(m):
        cx += ln[P_X * L + l]
        cy += ln[P_Y * L + l]
        cz += ln[P_Z * L + l]
    cx /= m
    cy /= m
    cz /= m
    reach = 0.0
    for l in range(m):
        dx = ln[P_X * L + l] - cx
        dy = ln[P_Y * L + l] - cy
        dz = ln[P_Z * L + l] - cz
        reach = max(reach, math.sqrt(dx * dx + dy * dy + dz * dz))
    packet[0] = cx
    packet[1] = cy
    packet[2] = cz
    packet[3] = reach * (1.0 + _MARGIN) + 1e-300


@jit_serial
def classify(cx, cy, cz, bound2, lo, hi, packet):
    """Whether every lane of the packet (centre ``packet[0:3]``, radius
    ``packet[3]``) lies beyond ``hi`` and outside the bound ``bound2`` (all
    far), within ``lo`` or the bound (all near), or neither, in squared
    distance from (cx, cy, cz)."""
    dx = cx - packet[0]
    dy = cy - packet[1]
    dz = cz - packet[2]
    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
    reach = packet[3]
    inner = dist - reach
    if inner > 0.0:
        inner2 = inner * inner * (1.0 - _MARGIN)
        if inner2 > bound2 and inner2 >= hi:
            return ALL_FAR
    outer = dist + reach
    outer2 = outer * outer * (1.0 + _MARGIN)
    if outer2 <= lo or outer2 <= bound2:
        return ALL_NEAR
    return MIXED


@jit_serial(inline=True)
def decide_node(ln, weights, offset, count, cx, cy, cz, rad, lo, band, kind, falloff_mode,
                max_distance, boxes, node):
    """One node, every lane: its weight (row W, from ``weights[offset:]``), the
    vector to the centre (V, D2), the share taken whole (FAR) and the weight
    left for the children (NEAR: 0 where the node lies wholly below the lane's
    tangent plane or beyond the distance limit). Counts the lane's visit.
    Returns the number of lanes taking some of it whole and opening it.
    ``boxes[node]``: the node's box (centre, half extents), read here rather
    than passed as a row, whose view is a new reference (an atomic increment
    and decrement at every node, on a count both threads share)."""
    L = LANES
    rad2 = rad * rad
    inv_band = 1.0 / band if band > 0.0 else 0.0
    n_far = 0
    n_near = 0
    for l in range(L):
        w = weights[offset + l]
        vx = cx - ln[P_X * L + l]
        vy = cy - ln[P_Y * L + l]
        vz = cz - ln[P_Z * L + l]
        d2 = vx * vx + vy * vy + vz * vz
        ln[W * L + l] = w
        ln[V_X * L + l] = vx
        ln[V_Y * L + l] = vy
        ln[V_Z * L + l] = vz
        ln[D2 * L + l] = d2
        count[l] += w > 0.0
        nx, ny, nz = ln[N_X * L + l], ln[N_Y * L + l], ln[N_Z * L + l]
        # some of the node above the lane's tangent plane: its sphere and its
        # box (centre, half extents) reach over it. Wholly below, everything
        # in it adds exactly 0, so it is not opened
        above = (vx * nx + vy * ny + vz * nz >= -rad) & (
            (boxes[node, 0] - ln[P_X * L + l]) * nx + (boxes[node, 1] - ln[P_Y * L + l]) * ny
            + (boxes[node, 2] - ln[P_Z * L + l]) * nz + boxes[node, 3] * abs(nx)
            + boxes[node, 4] * abs(ny) + boxes[node, 5] * abs(nz) >= 0.0)
        ln[ABOVE * L + l] = 1.0 if above else 0.0
        live = (w > 0.0) & above
        if falloff_mode != 0:
            live = live & (math.sqrt(d2) - rad < max_distance)
        t = (d2 - lo) * inv_band if band > 0.0 else 1.0
        t = min(max(t, 0.0), 1.0)
        far = t if (d2 > lo) & (d2 > rad2) else 0.0
        far = 1.0 if kind == ALL_FAR else (0.0 if kind == ALL_NEAR else far)
        # a far node's term is zero for a lane it lies wholly below (cos_r < 0)
        # or beyond the distance limit (falloff 0), so all-far lanes need no test
        far = far if (live | (kind == ALL_FAR)) else 0.0
        near = w * (1.0 - far) if (live & (kind != ALL_FAR)) else 0.0
        ln[FAR * L + l] = far
        ln[NEAR * L + l] = near
        n_far += (far > 0.0) & (w > 0.0)
        n_near += near > 0.0
    return n_far, n_near


@jit_serial
def restrict_to_pieces(ln, mask, piece_mode, rad, falloff_mode, max_distance):
    """After :func:`decide_node`, for walks that take only some rigid pieces'
    occluders: a lane leaves out a node that holds nothing it takes (mask: the
    pieces whose occluders the node holds, bit 63 for occluders riding none),
    and opens rather than takes whole a node that holds both what it takes and
    what it leaves out. Returns the lanes taking some of it whole and opening it."""
    L = LANES
    n_far = 0
    n_near = 0
    for l in range(L):
        b = int(ln[PIECE * L + l])
        bit = np.int64(1) << np.int64(b if b >= 0 else 62)
        own = (b >= 0) & ((mask & bit) != 0)
        only_own = (b >= 0) & (mask == bit)
        if piece_mode == OTHER_PIECES:
            skip = only_own
            mixed = own & (not only_own)
        else:
            skip = not own
            mixed = own & (not only_own)
        w = ln[W * L + l]
        live = (w > 0.0) & (ln[ABOVE * L + l] > 0.0)
        if falloff_mode != 0:
            live = live & (math.sqrt(ln[D2 * L + l]) - rad < max_distance)
        far = ln[FAR * L + l]
        near = ln[NEAR * L + l]
        # a node holding both must be opened: what the lane took whole goes down
        near = (w if live else 0.0) if mixed else near
        far = 0.0 if (mixed | skip) else far
        near = 0.0 if skip else near
        ln[FAR * L + l] = far
        ln[NEAR * L + l] = near
        n_far += (far > 0.0) & (w > 0.0)
        n_near += near > 0.0
    return n_far, n_near


@jit_serial(inline=True)
def _seen_from_behind(vx, vy, vz, v2, gx, gy, gz, g2, two_sided):
    """Whether a receiver at ``-v`` from a one-sided triangle's centre (``v2``
    its squared length) lies behind it: the triangle's normal ``g`` (``g2`` its
    squared length) and ``v`` agree beyond a cosine of ``sqrt(_BEHIND)``.
    Never for a two-sided one."""
    facing = vx * gx + vy * gy + vz * gz
    return (not two_sided) & (facing > 0.0) & (facing * facing > _BEHIND * v2 * g2)


@jit_serial(inline=True)
def decide_triangle(ln, count, ex, ey, ez, t2, lo, band, kind, piece, piece_mode, enx, eny, enz,
                    two_sided):
    """One triangle of an opened bottom cluster (riding rigid piece ``piece``,
    -1: none; unit normal ``en``), every lane: its weight (TRI_W: NEAR, or 0
    where the lane's ``piece_mode`` leaves the triangle out, or where a
    one-sided triangle faces away from the lane: both kernels give it 0
    there), the vector to its centre (V, D2) and the share taken by the point
    kernel (FAR; the rest is exact). Counts the lane's visit. Returns the
    number of lanes with a point share and with an exact share.

    Half of the triangles that a lane would take exactly on an assembly face
    away from it (the far sides of the closed parts near it): left out here,
    they cost no exact or point term, and a triangle that no lane takes costs
    nothing more."""
    L = LANES
    inv_band = 1.0 / band if band > 0.0 else 0.0
    # int64s, not the constant 0: inlined into the walk, the count passed on
    # to exact_terms was typed Literal[int](0) there, a second compile of it
    n_point = np.int64(0)
    n_exact = np.int64(0)
    for l in range(L):
        near = ln[NEAR * L + l]
        count[l] += near > 0.0
        own = (piece >= 0) & (ln[PIECE * L + l] == piece)
        keep = (piece_mode == ALL_PIECES) | ((piece_mode == OTHER_PIECES) & (not own)) | (
            (piece_mode == OWN_PIECE) & own)
        vx = ex - ln[P_X * L + l]
        vy = ey - ln[P_Y * L + l]
        vz = ez - ln[P_Z * L + l]
        e2 = vx * vx + vy * vy + vz * vz
        # a one-sided triangle that the lane sees from behind: both kernels
        # give it 0 there, so neither runs for it
        behind = _seen_from_behind(vx, vy, vz, e2, enx, eny, enz, 1.0, two_sided)
        near = near if keep & (not behind) else 0.0
        ln[TRI_W * L + l] = near
        ln[V_X * L + l] = vx
        ln[V_Y * L + l] = vy
        ln[V_Z * L + l] = vz
        ln[D2 * L + l] = e2
        t = (e2 - lo) * inv_band if band > 0.0 else 1.0
        t = min(max(t, 0.0), 1.0)
        far = t if (e2 > lo) & (e2 > t2) else 0.0
        far = 1.0 if kind == ALL_FAR else (0.0 if kind == ALL_NEAR else far)
        ln[FAR * L + l] = far
        n_point += (near > 0.0) & (far > 0.0)
        n_exact += (near > 0.0) & (far < 1.0)
    return n_point, n_exact


@jit_serial
def far_terms(ln, coeffs, weight, rad, two_sided, max_distance, falloff_mode):
    """Row VALUE: each lane's form factor of a node taken whole (weight W times
    the FAR share), added to row TOTAL; rows U, DIST, SPREAD and D keep its
    direction, distance, angular radius and disc point for the cell deposits."""
    L = LANES
    inv_pi = 1.0 / math.pi
    for l in range(L):
        d = math.sqrt(ln[D2 * L + l])
        # one division a lane, the rest multiplied (divisions bound these
        # loops); tests/reference_walk.py makes the directions the same way, so
        # that the cells they fall in round alike
        inv_d = 1.0 / d
        ux = ln[V_X * L + l] * inv_d
        uy = ln[V_Y * L + l] * inv_d
        uz = ln[V_Z * L + l] * inv_d
        cos_r = ux * ln[N_X * L + l] + uy * ln[N_Y * L + l] + uz * ln[N_Z * L + l]
        # the exact term of the node's flat part plus nine SH terms of the rest,
        # as a point kernel at the centre. Not regularised (d^2 + A/pi, exact on
        # a facing disc's axis): over a cluster seen from outside its bound the
        # mean 1/r^2 exceeds 1/d^2, which the regularisation made worse (eps 2
        # MAE 0.0075 -> 0.0059 fandisk, 0.0117 -> 0.0085 rocker-arm); the
        # opening rule bounds the term
        far = ln[FAR * L + l]
        w = ln[W * L + l]
        v = (projected_area_from(coeffs, ux, uy, uz, two_sided) * cos_r * (inv_pi * inv_d * inv_d)
             * w * far * weight * falloff_weight(d, max_distance, falloff_mode))
        v = v if (far > 0.0) & (w > 0.0) & (cos_r > 0.0) else 0.0
        ln[VALUE * L + l] = v
        ln[TOTAL * L + l] += v
        ln[U_X * L + l] = ux
        ln[U_Y * L + l] = uy
        ln[U_Z * L + l] = uz
        ln[DIST * L + l] = d
        ln[SPREAD * L + l] = rad * inv_d
        ln[D_X * L + l] = ux * ln[T_X * L + l] + uy * ln[T_Y * L + l] + uz * ln[T_Z * L + l]
        ln[D_Y * L + l] = ux * ln[B_X * L + l] + uy * ln[B_Y * L + l] + uz * ln[B_Z * L + l]


@jit_serial(inline=True)
def image_normal(flat_normal, area, node):
    """A node's image for the cell deposits: its flat part's unit normal and
    how flat it is (the flat part's share of its area, in [0, 1])."""
    fx, fy, fz = flat_normal[node, 0], flat_normal[node, 1], flat_normal[node, 2]
    length = math.sqrt(fx * fx + fy * fy + fz * fz)
    a = area[node]
    if not length > 0.0:
        return 0.0, 0.0, 0.0, 0.0  # no flat part: a round image
    return fx / length, fy / length, fz / length, min(length / a, 1.0) if a > 0.0 else 0.0


@jit_serial
def point_terms(ln, area, enx, eny, enz, t2, tri_weight, two_sided, max_distance,
                falloff_mode):
    """Row VALUE: each lane's point-kernel form factor of a triangle (weight:
    NEAR times the triangle's factor times the FAR share), added to TOTAL;
    rows U and SPREAD as for :func:`far_terms`. Returns the lanes with a term."""
    L = LANES
    scale = area / math.pi
    radius = math.sqrt(t2)
    n_point = 0
    for l in range(L):
        e = math.sqrt(ln[D2 * L + l])
        inv_e = 1.0 / e
        vx = ln[V_X * L + l]
        vy = ln[V_Y * L + l]
        vz = ln[V_Z * L + l]
        # the plain point kernel, for the node term's reason; outside the
        # triangle's bound it stays below 0.42
        cos_e = -(enx * vx + eny * vy + enz * vz) * inv_e
        cos_e = abs(cos_e) if two_sided else cos_e
        cos_r = (ln[N_X * L + l] * vx + ln[N_Y * L + l] * vy + ln[N_Z * L + l] * vz) * inv_e
        tw = ln[TRI_W * L + l] * tri_weight
        tfar = ln[FAR * L + l]
        v = (scale * cos_e * cos_r * (inv_e * inv_e) * tw * tfar
             * falloff_weight(e, max_distance, falloff_mode))
        ok = (tfar > 0.0) & (tw > 0.0) & (cos_e > 0.0) & (cos_r > 0.0)
        v = v if ok else 0.0
        ln[VALUE * L + l] = v
        ln[TOTAL * L + l] += v
        ux = vx * inv_e
        uy = vy * inv_e
        uz = vz * inv_e
        ln[U_X * L + l] = ux
        ln[U_Y * L + l] = uy
        ln[U_Z * L + l] = uz
        ln[SPREAD * L + l] = radius * inv_e
        ln[D_X * L + l] = ux * ln[T_X * L + l] + uy * ln[T_Y * L + l] + uz * ln[T_Z * L + l]
        ln[D_Y * L + l] = ux * ln[B_X * L + l] + uy * ln[B_Y * L + l] + uz * ln[B_Z * L + l]
        n_point += v > 0.0
    return n_point


@jit_serial
def take_polygon(ln, count, fans):
    """Before a polygon node's fan triangles: each lane's share of the node
    that it would have opened (NEAR) is taken exactly (FAR 0; :func:`fan_lanes`
    sets each fan triangle's TRI_W), and counted as ``fans`` triangle visits."""
    L = LANES
    for l in range(L):
        near = ln[NEAR * L + l]
        ln[FAR * L + l] = 0.0
        count[l] += fans if near > 0.0 else 0


@jit_serial
def fan_lanes(ln, corners, i, two_sided):
    """Before a polygon node's fan triangle ``i``: each lane that takes the
    polygon (NEAR) takes the triangle (TRI_W), but for a lane behind it, where
    both kernels give 0 (as :func:`decide_triangle` leaves it out). Returns
    the lanes that take it."""
    L = LANES
    ax, ay, az = corners[i, 0, 0], corners[i, 0, 1], corners[i, 0, 2]
    e1x, e1y, e1z = corners[i, 1, 0] - ax, corners[i, 1, 1] - ay, corners[i, 1, 2] - az
    e2x, e2y, e2z = corners[i, 2, 0] - ax, corners[i, 2, 1] - ay, corners[i, 2, 2] - az
    gx = e1y * e2z - e1z * e2y
    gy = e1z * e2x - e1x * e2z
    gz = e1x * e2y - e1y * e2x
    g2 = gx * gx + gy * gy + gz * gz
    cx = ax + (e1x + e2x) / 3.0
    cy = ay + (e1y + e2y) / 3.0
    cz = az + (e1z + e2z) / 3.0
    n_take = 0
    for l in range(L):
        vx = cx - ln[P_X * L + l]
        vy = cy - ln[P_Y * L + l]
        vz = cz - ln[P_Z * L + l]
        behind = _seen_from_behind(vx, vy, vz, vx * vx + vy * vy + vz * vz, gx, gy, gz, g2,
                                   two_sided)
        near = ln[NEAR * L + l]
        take = near if not behind else 0.0
        ln[TRI_W * L + l] = take
        n_take += take > 0.0
    return n_take


@jit_serial
def count_exact(ln, exact_count, triangles):
    """Count ``triangles`` exact triangles for every lane with an exact share
    (TRI_W above 0, FAR below 1) of the one it is at."""
    L = LANES
    for l in range(L):
        exact_count[l] += triangles if (ln[TRI_W * L + l] > 0.0) & (ln[FAR * L + l] < 1.0) else 0


@jit_serial(inline=True)
def lanes_with_value(ln, m):
    """A mask of the first ``m`` lanes whose VALUE is above 0 (bit ``l`` for
    lane ``l``), for loops that take their lanes from it
    (:func:`objao.solver.packets.lowest_lane`)."""
    L = LANES
    active = 0
    for l in range(m):
        active |= (1 << l) if ln[VALUE * L + l] > 0.0 else 0
    return active


@jit_serial
def lane_block():
    """A packet's lane block, zeroed."""
    return np.zeros(LANE_ROWS * LANES)


@jit_serial(inline=True)
def push_children(tree, node, stack, stack_w, sp, ln):
    """Push ``node``'s children, each with its own row of the lanes' NEAR
    weights (the walks of one weight per entry: the winding and the offset
    search); returns the new stack size."""
    L = LANES
    for c in range(tree.child_start[node], tree.child_start[node] + tree.child_count[node]):
        stack[sp] = c
        for l in range(L):
            stack_w[sp * L + l] = ln[NEAR * L + l]
        sp += 1
    return sp

