"""The packet walk's exact triangles, across the lanes: a triangle clipped to
each lane's hemisphere and its form factor by Lambert's edge formula
(:func:`exact_terms`), and the one cell a tiny exact deposit goes into
(:func:`centre_cells`). Split from :mod:`.lanes`, whose row layout and
branch-free style these loops share (packed ``...pd`` instructions; ``objao
bench simd``); :func:`objao.kernels.triangle_form_factor` is the scalar
kernel they agree with, lane by lane.
"""
import math

from .._numba import jit_serial
from ..kernels import atan2_nonnegative, disc_cell, falloff_weight
from .lanes import (B_X, B_Y, B_Z, CELL, FAR, N_X, N_Y, N_Z, P_X, P_Y, P_Z, T_X, T_Y, T_Z,
                    TOTAL, TRI_W, VALUE)
from .packets import LANES, lowest_lane

__all__ = ["exact_terms", "centre_cells", "FEW_EXACT_LANES"]

# exact_terms computes only the lanes that take a triangle exactly when at
# most this many do, else all sixteen in one SIMD loop
FEW_EXACT_LANES = 4


@jit_serial(inline=True)
def _edge_term(ax, ay, az, bx, by, bz, nx, ny, nz):
    """One edge of Lambert's sum: ``gamma n . unit(a x b)`` (0 for a degenerate edge)."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    cl = math.sqrt(cx * cx + cy * cy + cz * cz)
    gamma = atan2_nonnegative(cl, ax * bx + ay * by + az * bz)
    t = gamma * (nx * cx + ny * cy + nz * cz) / cl
    return t if cl > 0.0 else 0.0


@jit_serial(inline=True)
def _lane_corners(ln, l, ax, ay, az, bx, by, bz, qx, qy, qz):
    """A triangle's corners relative to lane ``l``'s receiver, and their
    heights above its tangent plane."""
    L = LANES
    px, py, pz = ln[P_X * L + l], ln[P_Y * L + l], ln[P_Z * L + l]
    nx, ny, nz = ln[N_X * L + l], ln[N_Y * L + l], ln[N_Z * L + l]
    x0, y0, z0 = ax - px, ay - py, az - pz
    x1, y1, z1 = bx - px, by - py, bz - pz
    x2, y2, z2 = qx - px, qy - py, qz - pz
    return (x0, y0, z0, x1, y1, z1, x2, y2, z2, x0 * nx + y0 * ny + z0 * nz,
            x1 * nx + y1 * ny + z1 * nz, x2 * nx + y2 * ny + z2 * nz)


@jit_serial(inline=True)
def _exact_lane(ln, l, ax, ay, az, bx, by, bz, qx, qy, qz, gx, gy, gz, glen, edges, tri_weight,
                two_sided, max_distance, falloff_mode):
    """Lane ``l``'s term of :func:`exact_terms` (0 where the lane has none)."""
    L = LANES
    inv_two_pi = 0.5 / math.pi
    nx, ny, nz = ln[N_X * L + l], ln[N_Y * L + l], ln[N_Z * L + l]
    x0, y0, z0, x1, y1, z1, x2, y2, z2, h0, h1, h2 = _lane_corners(
        ln, l, ax, ay, az, bx, by, bz, qx, qy, qz)
    a0 = h0 > 0.0
    a1 = h1 > 0.0
    a2 = h2 > 0.0
    # the receiver above the triangle's plane (front-facing), not in it
    height = -(x0 * gx + y0 * gy + z0 * gz) / glen
    height = abs(height) if two_sided else height
    scale = abs(x0) + abs(y0) + abs(z0) + edges
    # where an edge crosses the plane (used only where its corners straddle it)
    t01 = h0 / (h0 - h1)
    t12 = h1 / (h1 - h2)
    t20 = h2 / (h2 - h0)
    c01x, c01y, c01z = x0 + t01 * (x1 - x0), y0 + t01 * (y1 - y0), z0 + t01 * (z1 - z0)
    c12x, c12y, c12z = x1 + t12 * (x2 - x1), y1 + t12 * (y2 - y1), z1 + t12 * (z2 - z1)
    c20x, c20y, c20z = x2 + t20 * (x0 - x2), y2 + t20 * (y0 - y2), z2 + t20 * (z0 - z2)
    # each edge's part above the plane: from its first end (a corner, or the
    # crossing) to its second; an edge wholly below collapses to a point
    s01x = x0 if a0 else c01x
    s01y = y0 if a0 else c01y
    s01z = z0 if a0 else c01z
    f01x = x1 if a1 else c01x
    f01y = y1 if a1 else c01y
    f01z = z1 if a1 else c01z
    s12x = x1 if a1 else c12x
    s12y = y1 if a1 else c12y
    s12z = z1 if a1 else c12z
    f12x = x2 if a2 else c12x
    f12y = y2 if a2 else c12y
    f12z = z2 if a2 else c12z
    s20x = x2 if a2 else c20x
    s20y = y2 if a2 else c20y
    s20z = z2 if a2 else c20z
    f20x = x0 if a0 else c20x
    f20y = y0 if a0 else c20y
    f20z = z0 if a0 else c20z
    total = 0.0
    total += _edge_term(s01x, s01y, s01z, f01x, f01y, f01z, nx, ny, nz) if (a0 | a1) else 0.0
    total += _edge_term(s12x, s12y, s12z, f12x, f12y, f12z, nx, ny, nz) if (a1 | a2) else 0.0
    total += _edge_term(s20x, s20y, s20z, f20x, f20y, f20z, nx, ny, nz) if (a2 | a0) else 0.0
    # the chord along the horizon, from where the boundary leaves the
    # hemisphere (an edge from above to below) to where it comes back
    out01 = a0 & (not a1)
    out12 = a1 & (not a2)
    ox = c01x if out01 else (c12x if out12 else c20x)
    oy = c01y if out01 else (c12y if out12 else c20y)
    oz = c01z if out01 else (c12z if out12 else c20z)
    in01 = (not a0) & a1
    in12 = (not a1) & a2
    ix = c01x if in01 else (c12x if in12 else c20x)
    iy = c01y if in01 else (c12y if in12 else c20y)
    iz = c01z if in01 else (c12z if in12 else c20z)
    clipped = (a0 | a1 | a2) & (not (a0 & a1 & a2))
    total += _edge_term(ox, oy, oz, ix, iy, iz, nx, ny, nz) if clipped else 0.0
    factor = abs(total) * inv_two_pi
    # the clipped polygon's vertex mean, for distance falloff
    if falloff_mode != 0:
        count = (1.0 if a0 else 0.0) + (1.0 if a1 else 0.0) + (1.0 if a2 else 0.0)
        mx = (x0 if a0 else 0.0) + (x1 if a1 else 0.0) + (x2 if a2 else 0.0)
        my = (y0 if a0 else 0.0) + (y1 if a1 else 0.0) + (y2 if a2 else 0.0)
        mz = (z0 if a0 else 0.0) + (z1 if a1 else 0.0) + (z2 if a2 else 0.0)
        k01 = a0 != a1
        k12 = a1 != a2
        k20 = a2 != a0
        count += (1.0 if k01 else 0.0) + (1.0 if k12 else 0.0) + (1.0 if k20 else 0.0)
        mx += (c01x if k01 else 0.0) + (c12x if k12 else 0.0) + (c20x if k20 else 0.0)
        my += (c01y if k01 else 0.0) + (c12y if k12 else 0.0) + (c20y if k20 else 0.0)
        mz += (c01z if k01 else 0.0) + (c12z if k12 else 0.0) + (c20z if k20 else 0.0)
        dist = math.sqrt(mx * mx + my * my + mz * mz) / max(count, 1.0)
        factor *= falloff_weight(dist, max_distance, falloff_mode)
    tw = ln[TRI_W * L + l] * tri_weight * (1.0 - ln[FAR * L + l])
    ok = ((ln[TRI_W * L + l] > 0.0) & (ln[FAR * L + l] < 1.0) & (glen > 0.0)
          & (height > 1e-12 * scale) & (a0 | a1 | a2))
    v = factor * tw if ok else 0.0
    return v


@jit_serial
def exact_terms(ln, corners, i, tri_weight, two_sided, max_distance, falloff_mode,
                lanes=LANES):
    """Row VALUE: each lane's exact form factor of triangle ``i`` clipped to
    its hemisphere (weight: NEAR times the factor times the exact share
    ``1 - FAR``), added to TOTAL; the clip and Lambert's edge formula as
    :func:`objao.kernels.triangle_form_factor` makes them, branch-free.
    Returns the lanes with a term.

    ``lanes``: how many lanes take the triangle exactly (the walk knows it
    from :func:`decide_triangle`). On single meshes three of sixteen do on
    average (the elephant 3.0, the bunny 3.3; the assemblies 10-11), and the
    sixteen-lane loop pays for all sixteen: up to :data:`FEW_EXACT_LANES`
    of them, only theirs are computed, lane by lane."""
    L = LANES
    ax, ay, az = corners[i, 0, 0], corners[i, 0, 1], corners[i, 0, 2]
    bx, by, bz = corners[i, 1, 0], corners[i, 1, 1], corners[i, 1, 2]
    qx, qy, qz = corners[i, 2, 0], corners[i, 2, 1], corners[i, 2, 2]
    e1x, e1y, e1z = bx - ax, by - ay, bz - az
    e2x, e2y, e2z = qx - ax, qy - ay, qz - az
    gx = e1y * e2z - e1z * e2y
    gy = e1z * e2x - e1x * e2z
    gz = e1x * e2y - e1y * e2x
    glen = math.sqrt(gx * gx + gy * gy + gz * gz)
    edges = abs(e1x) + abs(e1y) + abs(e1z) + abs(e2x) + abs(e2y) + abs(e2z)
    n_exact = 0
    if lanes <= FEW_EXACT_LANES:
        # the lanes taken from a mask (packets.lowest_lane says why)
        active = 0
        for l in range(L):
            ln[VALUE * L + l] = 0.0
            active |= (1 << l) if (ln[TRI_W * L + l] > 0.0) & (ln[FAR * L + l] < 1.0) else 0
        while active != 0:
            l = lowest_lane(active)
            active &= active - 1
            v = _exact_lane(ln, l, ax, ay, az, bx, by, bz, qx, qy, qz, gx, gy, gz, glen,
                            edges, tri_weight, two_sided, max_distance, falloff_mode)
            ln[VALUE * L + l] = v
            ln[TOTAL * L + l] += v
            n_exact += v > 0.0
        return n_exact
    for l in range(L):
        v = _exact_lane(ln, l, ax, ay, az, bx, by, bz, qx, qy, qz, gx, gy, gz, glen, edges,
                        tri_weight, two_sided, max_distance, falloff_mode)
        ln[VALUE * L + l] = v
        ln[TOTAL * L + l] += v
        n_exact += v > 0.0
    return n_exact


@jit_serial(inline=True)
def _clip_order_sum(a0, a1, a2, t01, t12, t20, c0, c1, c2):
    """One coordinate of a triangle's clipped polygon's vertex sum, its
    corners (``c``, above where ``a``) and edge crossings (at ``t``) added in
    the order :func:`objao.kernels.clip_triangle_to_hemisphere` writes them."""
    total = 0.0
    total += c0 if a0 else 0.0
    total += (c0 + t01 * (c1 - c0)) if a0 != a1 else 0.0
    total += c1 if a1 else 0.0
    total += (c1 + t12 * (c2 - c1)) if a1 != a2 else 0.0
    total += c2 if a2 else 0.0
    total += (c2 + t20 * (c0 - c2)) if a2 != a0 else 0.0
    return total


@jit_serial
def centre_cells(ln, corners, i, tiny, rings, sectors):
    """Row CELL: for each lane whose exact VALUE of triangle ``i`` is at most
    ``tiny`` (a deposit that goes whole into one cell,
    :func:`objao.kernels.deposit_polygon`), that cell, else -1: the cell of
    the clipped polygon's vertex sum, its corners added in the order
    :func:`objao.kernels.clip_triangle_to_hemisphere` gives them, so that the
    cell and the deposit are the replay's to the last bit; for every lane at
    once instead of one by one at the replay (most of an assembly's exact
    deposits are tiny)."""
    L = LANES
    ax, ay, az = corners[i, 0, 0], corners[i, 0, 1], corners[i, 0, 2]
    bx, by, bz = corners[i, 1, 0], corners[i, 1, 1], corners[i, 1, 2]
    qx, qy, qz = corners[i, 2, 0], corners[i, 2, 1], corners[i, 2, 2]
    for l in range(L):
        x0, y0, z0, x1, y1, z1, x2, y2, z2, h0, h1, h2 = _lane_corners(
            ln, l, ax, ay, az, bx, by, bz, qx, qy, qz)
        a0 = h0 > 0.0
        a1 = h1 > 0.0
        a2 = h2 > 0.0
        t01 = h0 / (h0 - h1)
        t12 = h1 / (h1 - h2)
        t20 = h2 / (h2 - h0)
        mx = _clip_order_sum(a0, a1, a2, t01, t12, t20, x0, x1, x2)
        my = _clip_order_sum(a0, a1, a2, t01, t12, t20, y0, y1, y2)
        mz = _clip_order_sum(a0, a1, a2, t01, t12, t20, z0, z1, z2)
        r2 = mx * mx + my * my + mz * mz
        # no corner above (no value): any cell, not used
        inv = 1.0 / math.sqrt(r2) if r2 > 0.0 else 0.0
        dx = (mx * ln[T_X * L + l] + my * ln[T_Y * L + l] + mz * ln[T_Z * L + l]) * inv
        dy = (mx * ln[B_X * L + l] + my * ln[B_Y * L + l] + mz * ln[B_Z * L + l]) * inv
        v = ln[VALUE * L + l]
        cell = disc_cell(dx, dy, rings, sectors) if (v > 0.0) & (v <= tiny) else -1
        ln[CELL * L + l] = float(cell)
