"""Form-factor kernels: small numba functions on scalars and arrays.

A form factor here is the cosine-weighted fraction of a receiver's hemisphere
that an element covers, so ``AO = 1 - sum of form factors`` (clamped) in the
single-pass approximation. Points are given relative to the receiver.

These functions hold no objects and allocate nothing; callers pass small
scratch arrays (``poly`` of shape ``(4, 3)``) so that the hot loops stay free
of heap allocation.
"""
import functools
import math

import numpy as np

from ._numba import jit_serial

__all__ = [
    "clip_triangle_to_hemisphere",
    "polygon_form_factor",
    "triangle_form_factor",
    "point_form_factor",
    "disc_form_factor",
    "falloff_weight",
    "orthonormal_basis",
    "sh_basis",
    "sh_projected_area",
    "node_projected_area",
    "flat_share",
    "SH_CLAMPED_COSINE",
]

INV_TWO_PI = 0.5 / math.pi

# Falloff codes shared with the solvers (numba cannot take strings cheaply).
FALLOFF_NONE = 0      # no distance limit
FALLOFF_STEP = 1      # occluders beyond max_distance ignored
FALLOFF_QUADRATIC = 2  # weight 1 - (d / max_distance)^2 inside max_distance


@jit_serial
def orthonormal_basis(nx, ny, nz):
    """Two unit tangents completing the unit normal n to a right-handed frame.

    Duff et al. 2017: branch-light and continuous except across nz = 0.
    """
    sign = 1.0 if nz >= 0.0 else -1.0
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    return (1.0 + sign * nx * nx * a, sign * b, -sign * nx,
            b, sign + ny * ny * a, -ny)


@jit_serial
def falloff_weight(distance, max_distance, mode):
    """Weight of an occluder at ``distance`` for a falloff mode code."""
    if mode == FALLOFF_NONE:
        return 1.0
    if distance >= max_distance:
        return 0.0
    if mode == FALLOFF_STEP:
        return 1.0
    q = distance / max_distance
    return 1.0 - q * q


@jit_serial
def clip_triangle_to_hemisphere(tri, nx, ny, nz, poly):
    """Clip a triangle to the open half-space above the receiver's tangent plane.

    Parameters
    ----------
    tri : (3, 3) float64
        Triangle corners relative to the receiver.
    nx, ny, nz : float
        Unit receiver normal.
    poly : (4, 3) float64
        Output: the clipped polygon's corners (a plane cuts a triangle into a
        triangle or a quadrilateral).

    Returns
    -------
    int
        Number of corners written to ``poly`` (0 when nothing is above).
    """
    h0 = tri[0, 0] * nx + tri[0, 1] * ny + tri[0, 2] * nz
    h1 = tri[1, 0] * nx + tri[1, 1] * ny + tri[1, 2] * nz
    h2 = tri[2, 0] * nx + tri[2, 1] * ny + tri[2, 2] * nz
    if h0 <= 0.0 and h1 <= 0.0 and h2 <= 0.0:
        return 0
    if h0 > 0.0 and h1 > 0.0 and h2 > 0.0:
        for i in range(3):
            for k in range(3):
                poly[i, k] = tri[i, k]
        return 3
    count = 0
    for i in range(3):
        j = (i + 1) % 3
        hi = h0 if i == 0 else (h1 if i == 1 else h2)
        hj = h0 if j == 0 else (h1 if j == 1 else h2)
        if hi > 0.0:
            for k in range(3):
                poly[count, k] = tri[i, k]
            count += 1
        if (hi > 0.0) != (hj > 0.0):
            t = hi / (hi - hj)
            for k in range(3):
                poly[count, k] = tri[i, k] + t * (tri[j, k] - tri[i, k])
            count += 1
    return count


@jit_serial
def polygon_form_factor(poly, count, nx, ny, nz):
    """Point-to-polygon form factor (Lambert's edge formula).

    ``F = 1/(2 pi) |sum_i gamma_i n . unit(R_i x R_i+1)|`` with
    ``gamma_i = atan2(|R_i x R_i+1|, R_i . R_i+1)``. The polygon must lie on or
    above the receiver's tangent plane (see ``clip_triangle_to_hemisphere``).
    """
    total = 0.0
    for i in range(count):
        j = i + 1 if i + 1 < count else 0
        ax, ay, az = poly[i, 0], poly[i, 1], poly[i, 2]
        bx, by, bz = poly[j, 0], poly[j, 1], poly[j, 2]
        cx = ay * bz - az * by
        cy = az * bx - ax * bz
        cz = ax * by - ay * bx
        cl = math.sqrt(cx * cx + cy * cy + cz * cz)
        if cl <= 0.0:
            # the edge points straight at the receiver: it subtends no angle
            continue
        gamma = math.atan2(cl, ax * bx + ay * by + az * bz)
        total += gamma * (nx * cx + ny * cy + nz * cz) / cl
    return abs(total) * INV_TWO_PI


@jit_serial
def triangle_form_factor(tri, nx, ny, nz, poly, two_sided=False):
    """Exact form factor of one front-facing triangle, clipped to the hemisphere.

    Parameters
    ----------
    tri : (3, 3) float64
        Corners relative to the receiver, in the mesh's winding order.
    nx, ny, nz : float
        Unit receiver normal.
    poly : (4, 3) float64
        Scratch space.
    two_sided : bool
        Count the triangle whichever side faces the receiver.

    Returns
    -------
    factor : float
        0 for a triangle that faces away from the receiver, is degenerate, or
        lies in a plane through the receiver (it is then seen edge-on).
    centroid_distance : float
        Distance from the receiver to the clipped polygon's vertex mean, for
        distance falloff; 0 when ``factor`` is 0.
    """
    e1x = tri[1, 0] - tri[0, 0]
    e1y = tri[1, 1] - tri[0, 1]
    e1z = tri[1, 2] - tri[0, 2]
    e2x = tri[2, 0] - tri[0, 0]
    e2y = tri[2, 1] - tri[0, 1]
    e2z = tri[2, 2] - tri[0, 2]
    gx = e1y * e2z - e1z * e2y
    gy = e1z * e2x - e1x * e2z
    gz = e1x * e2y - e1y * e2x
    glen = math.sqrt(gx * gx + gy * gy + gz * gz)
    if glen <= 0.0:
        return 0.0, 0.0
    # signed distance of the receiver (the origin) above the triangle's plane
    height = -(tri[0, 0] * gx + tri[0, 1] * gy + tri[0, 2] * gz) / glen
    if two_sided:
        height = abs(height)
    scale = (abs(tri[0, 0]) + abs(tri[0, 1]) + abs(tri[0, 2])
             + abs(e1x) + abs(e1y) + abs(e1z) + abs(e2x) + abs(e2y) + abs(e2z))
    if height <= 1e-12 * scale:
        return 0.0, 0.0
    count = clip_triangle_to_hemisphere(tri, nx, ny, nz, poly)
    if count < 3:
        return 0.0, 0.0
    f = polygon_form_factor(poly, count, nx, ny, nz)
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(count):
        mx += poly[i, 0]
        my += poly[i, 1]
        mz += poly[i, 2]
    return f, math.sqrt(mx * mx + my * my + mz * mz) / count


@jit_serial
def point_form_factor(vx, vy, vz, area, ex, ey, ez, nx, ny, nz, two_sided=False):
    """Far-field form factor of a small element of ``area`` and unit normal ``e``.

    ``v`` is the element centre relative to the receiver:
    ``A max(e . -v, 0) max(n . v, 0) / (pi d^2)`` with unit ``v``.
    Accurate when the element is small against its distance (about -3 % at
    4 radii, -0.1 % at 16); unbounded as ``d -> 0``.
    """
    d2 = vx * vx + vy * vy + vz * vz
    if d2 <= 0.0:
        return 0.0
    d = math.sqrt(d2)
    cos_e = -(ex * vx + ey * vy + ez * vz) / d
    if two_sided:
        cos_e = abs(cos_e)
    cos_r = (nx * vx + ny * vy + nz * vz) / d
    if cos_e <= 0.0 or cos_r <= 0.0:
        return 0.0
    return area * cos_e * cos_r / (math.pi * d2)


@jit_serial
def disc_form_factor(vx, vy, vz, area, ex, ey, ez, nx, ny, nz, two_sided=False):
    """Regularised disc form factor ``(A/pi) cos_E cos_R / (d^2 + A/pi)``.

    Exact on the axis of a facing disc and never above 1, so it is the kernel
    for proxies that a receiver may approach closely.
    """
    d2 = vx * vx + vy * vy + vz * vz
    if d2 <= 0.0:
        return 0.0
    d = math.sqrt(d2)
    cos_e = -(ex * vx + ey * vy + ez * vz) / d
    if two_sided:
        cos_e = abs(cos_e)
    cos_r = (nx * vx + ny * vy + nz * vz) / d
    if cos_e <= 0.0 or cos_r <= 0.0:
        return 0.0
    a = area / math.pi
    return a * cos_e * cos_r / (d2 + a)


# ---------------------------------------------------------------------------
# Per-receiver visibility: hemisphere cells that saturate.
#
# A direction w over the receiver's hemisphere maps to the point (w.t, w.b) of
# the unit disc under it (Nusselt's analogue): the cosine-weighted measure of a
# set of directions is the area of its image on the disc divided by pi. The
# disc is cut into RINGS rings of equal area (edges at sqrt(k / RINGS)) and
# SECTORS sectors. Sectors are cut by a "diamond angle" (a monotone stand-in
# for atan2 that costs one division), so they are not of equal width; each
# cell's own share of the hemisphere (its capacity) is computed exactly by
# :func:`cell_capacity`. An occluder adds its form factor to the cells that its
# image covers, and a cell's coverage saturates at its capacity, so two
# occluders stacked in the same direction are not counted twice.
# ---------------------------------------------------------------------------

# spread elements whose image on the disc is wider than this over several cells
_SPREAD_RADIUS = 0.12


@jit_serial
def diamond_angle(x, y):
    """A monotone function of the polar angle of (x, y), in [0, 4)."""
    if y >= 0.0:
        if x >= 0.0:
            s = x + y
            return y / s if s > 0.0 else 0.0
        return 1.0 - x / (y - x)
    if x < 0.0:
        return 2.0 - y / (-x - y)
    return 3.0 + x / (x - y)


@functools.lru_cache(maxsize=8)
def cell_capacity(rings, sectors):
    """Cosine-weighted share of the hemisphere held by each cell, ``(rings * sectors,)``.

    Sums to 1. The angle at the diamond-angle boundary ``p`` follows from
    ``tan(theta) = p / (1 - p)`` within each quadrant. Memoised (a read-only array).
    """
    p = np.arange(sectors + 1) * 4.0 / sectors
    quadrant = np.minimum(np.floor(p), 3)
    frac = p - quadrant
    theta = quadrant * (np.pi / 2) + np.arctan2(frac, 1.0 - frac)
    theta[-1] = 2 * np.pi
    share = np.diff(theta) / (2 * np.pi) / rings
    out = np.tile(share, rings).astype(np.float64)
    out.flags.writeable = False  # memoised: shared by every caller
    return out


@functools.lru_cache(maxsize=8)
def cell_directions(rings, sectors, samples=512):
    """Directional moment of each hemisphere cell, ``(rings * sectors, 3)`` in
    the receiver's frame (tangent, bitangent, normal).

    The cosine-weighted integral of the unit direction over the cell, over
    ``pi``: its share of the hemisphere times its mean direction, i.e. the mean
    over the whole Nusselt disc of ``(x, y, sqrt(1 - x^2 - y^2))`` restricted to
    the cell. The moments add up to ``(0, 0, 2/3)``, the open hemisphere's;
    by the symmetric sampling the sideways parts cancel to rounding. Computed
    by the midpoint rule, ``samples`` steps in ``rho^2`` and ``8 * samples`` in
    angle. Memoised (a read-only array).
    """
    u = (np.arange(samples) + 0.5) / samples               # rho^2: equal areas
    phi = (np.arange(8 * samples) + 0.5) * (2 * np.pi / (8 * samples))
    rho = np.sqrt(u)[:, None]
    x = (rho * np.cos(phi)[None, :]).ravel()
    y = (rho * np.sin(phi)[None, :]).ravel()
    z = np.sqrt(np.maximum(1.0 - x * x - y * y, 0.0))
    # classified by the solver's own disc_cell, so that the moments belong to
    # exactly the cells that deposits fill
    cell = np.empty(len(x), dtype=np.int64)
    _disc_cells(x, y, rings, sectors, cell)
    n = rings * sectors
    out = np.stack([np.bincount(cell, weights=c, minlength=n) for c in (x, y, z)], axis=1)
    out /= len(x)
    out.flags.writeable = False  # memoised: shared by every caller
    return out


@jit_serial
def open_moment(cov, capacity, directions):
    """The cosine-weighted moment of the open directions, in the receiver's
    cell frame (tangent, bitangent, normal): each cell's open fraction times its
    moment (``directions``, :func:`cell_directions`). ``(0, 0, 2/3)`` when
    nothing occludes, ``0`` when everything does; normalised, the bent normal."""
    lx = 0.0
    ly = 0.0
    lz = 0.0
    for c in range(capacity.shape[0]):
        open_share = 1.0 - (cov[c] / capacity[c] if cov[c] < capacity[c] else 1.0)
        lx += open_share * directions[c, 0]
        ly += open_share * directions[c, 1]
        lz += open_share * directions[c, 2]
    return lx, ly, lz


@jit_serial
def disc_cell(x, y, rings, sectors):
    """Cell index of the disc point (x, y)."""
    ring = int((x * x + y * y) * rings)
    if ring >= rings:
        ring = rings - 1
    sector = int(diamond_angle(x, y) * (0.25 * sectors))
    if sector >= sectors:
        sector = sectors - 1
    return ring * sectors + sector


@jit_serial
def _disc_cells(x, y, rings, sectors, out):
    for i in range(x.shape[0]):
        out[i] = disc_cell(x[i], y[i], rings, sectors)


@jit_serial
def deposit_direction(cov, value, dx, dy, dz, spread, tx, ty, tz, bx, by, bz,
                      rings, sectors):
    """Add ``value`` of form factor in unit direction d, spread over a disc image
    of radius ``spread`` (an element's angular radius) when that is wide."""
    x = dx * tx + dy * ty + dz * tz
    y = dx * bx + dy * by + dz * bz
    if spread <= _SPREAD_RADIUS:
        cov[disc_cell(x, y, rings, sectors)] += value
        return
    # centre and six points around it at 0.6 of the radius: the mean squared
    # distance of a uniform disc's points from its centre is r^2 / 2
    rho = 0.6 * min(spread, 1.0)
    share = value / 7.0
    cov[disc_cell(x, y, rings, sectors)] += share
    for k in range(6):
        # unit vectors at 60 degree steps
        cx = 1.0 if k == 0 else (-1.0 if k == 3 else (0.5 if k == 1 or k == 5 else -0.5))
        cy = 0.0 if k == 0 or k == 3 else (0.8660254037844386 if k < 3 else -0.8660254037844386)
        px = x + rho * cx
        py = y + rho * cy
        q = px * px + py * py
        if q >= 1.0:
            s = 0.999999 / math.sqrt(q)
            px *= s
            py *= s
        cov[disc_cell(px, py, rings, sectors)] += share


@jit_serial
def _disc_point(px, py, pz, tx, ty, tz, bx, by, bz):
    inv = 1.0 / math.sqrt(px * px + py * py + pz * pz)
    return (px * tx + py * ty + pz * tz) * inv, (px * bx + py * by + pz * bz) * inv


_MAX_SPLIT = 6
# polygons whose disc image is wider than this are laid into the cells by
# testing sample directions of every cell against the polygon's cone
_WIDE_IMAGE = 0.6
_CELL_SAMPLES = 4  # per cell, on a 2 x 2 pattern within the cell


RINGS = 4
SECTORS = 12


def _cell_sample_directions(rings, sectors):
    """Local directions (z along the normal) of 4 samples per cell, cell-major."""
    out = np.empty((rings * sectors * _CELL_SAMPLES, 3))
    k = 0
    for c in range(rings * sectors):
        ring, sector = divmod(c, sectors)
        for s in range(_CELL_SAMPLES):
            fr = (ring + (0.25 if s < 2 else 0.75)) / rings
            p4 = 4.0 * (sector + (0.25 if s % 2 == 0 else 0.75)) / sectors
            q = min(int(p4), 3)
            f = p4 - q
            ang = q * 0.5 * math.pi + math.atan2(f, 1.0 - f)
            r = math.sqrt(fr)
            x, y = r * math.cos(ang), r * math.sin(ang)
            out[k] = (x, y, math.sqrt(max(0.0, 1.0 - x * x - y * y)))
            k += 1
    return out


# a constant for the compiled kernels (numba freezes global arrays)
_SAMPLES = _cell_sample_directions(RINGS, SECTORS)


@jit_serial
def _cone_deposit(cov, value, poly, count, tx, ty, tz, bx, by, bz, rings, sectors, hits):
    """Spread ``value`` over the cells in proportion to how much of each cell the
    polygon covers, found by testing 4 directions per cell against its cone.

    Splitting the polygon in 3D fails for a large polygon close to the
    receiver: its outer pieces each project onto many cells but land in one,
    which then saturates. Returns False when no sample hit (a sliver) or the
    cell layout is not the default one, so that the caller splits instead.
    """
    if rings != RINGS or sectors != SECTORS:
        return False
    nx = ty * bz - tz * by
    ny = tz * bx - tx * bz
    nz = tx * by - ty * bx
    # the cone's side planes (edge i from corner i to i + 1), in the receiver's
    # frame (t, b, n); a triangle repeats its first plane as the fourth, which
    # changes no test, so that the sample loop has no inner loop
    x0, y0, z0 = _frame_point(poly, 0, tx, ty, tz, bx, by, bz, nx, ny, nz)
    x1, y1, z1 = _frame_point(poly, 1, tx, ty, tz, bx, by, bz, nx, ny, nz)
    x2, y2, z2 = _frame_point(poly, 2, tx, ty, tz, bx, by, bz, nx, ny, nz)
    x3, y3, z3 = x0, y0, z0
    if count == 4:
        x3, y3, z3 = _frame_point(poly, 3, tx, ty, tz, bx, by, bz, nx, ny, nz)
    e0x, e0y, e0z = y0 * z1 - z0 * y1, z0 * x1 - x0 * z1, x0 * y1 - y0 * x1
    e1x, e1y, e1z = y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2
    e2x, e2y, e2z = y2 * z3 - z2 * y3, z2 * x3 - x2 * z3, x2 * y3 - y2 * x3
    e3x, e3y, e3z = e0x, e0y, e0z
    if count == 4:
        e3x, e3y, e3z = y3 * z0 - z3 * y0, z3 * x0 - x3 * z0, x3 * y0 - y3 * x0
    ncell = rings * sectors
    weight_sum = 0.0
    k = 0
    for c in range(ncell):
        h = 0.0
        for s in range(_CELL_SAMPLES):
            dx, dy, dz = _SAMPLES[k, 0], _SAMPLES[k, 1], _SAMPLES[k, 2]
            k += 1
            first = e0x * dx + e0y * dy + e0z * dz
            # inside: on the same side of every plane as of the first
            if ((e1x * dx + e1y * dy + e1z * dz) * first >= 0.0
                    and (e2x * dx + e2y * dy + e2z * dz) * first >= 0.0
                    and (e3x * dx + e3y * dy + e3z * dz) * first >= 0.0):
                h += 1.0
        # cells differ in share only by their sector's width
        hits[c] = h * _SECTOR_SHARE[c % sectors]
        weight_sum += hits[c]
    if weight_sum <= 0.0:
        return False
    scale = value / weight_sum
    for c in range(ncell):
        if hits[c] > 0.0:
            cov[c] += hits[c] * scale
    return True


@jit_serial
def _frame_point(poly, i, tx, ty, tz, bx, by, bz, nx, ny, nz):
    return (poly[i, 0] * tx + poly[i, 1] * ty + poly[i, 2] * tz,
            poly[i, 0] * bx + poly[i, 1] * by + poly[i, 2] * bz,
            poly[i, 0] * nx + poly[i, 1] * ny + poly[i, 2] * nz)


def _diamond_to_angle(p):
    q = int(p)
    if q > 3:
        q = 3
    f = p - q
    return q * (0.5 * math.pi) + math.atan2(f, 1.0 - f)


def _sector_shares(sectors):
    """Angular width of each sector (bounded by diamond angles 4 k / sectors)."""
    edges = [_diamond_to_angle(4.0 * k / sectors) for k in range(sectors + 1)]
    return np.diff(np.array(edges))


# a constant for the compiled kernels, as _SAMPLES
_SECTOR_SHARE = _sector_shares(SECTORS)


@jit_serial
def deposit_polygon(cov, value, poly, count, tx, ty, tz, bx, by, bz, rings, sectors,
                    grid, cells, weights):
    """Spread an exact polygon's form factor ``value`` over the cells its image covers.

    The polygon (relative to the receiver, above its tangent plane) is cut into
    a fan, each fan triangle into ``m x m`` sub-triangles; each sub-triangle's
    image on the disc is weighted by its own area there, and the weights are
    scaled so that they add up to ``value`` exactly. ``grid``, ``cells`` and
    ``weights`` are scratch arrays of ``2 * 2 * _MAX_SPLIT**2`` entries and
    ``grid`` one of ``(_MAX_SPLIT + 1, _MAX_SPLIT + 1, 2)``.
    """
    x0, y0 = _disc_point(poly[0, 0], poly[0, 1], poly[0, 2], tx, ty, tz, bx, by, bz)
    xmin, xmax, ymin, ymax = x0, x0, y0, y0
    for i in range(1, count):
        x, y = _disc_point(poly[i, 0], poly[i, 1], poly[i, 2], tx, ty, tz, bx, by, bz)
        xmin = min(xmin, x)
        xmax = max(xmax, x)
        ymin = min(ymin, y)
        ymax = max(ymax, y)
    extent = max(xmax - xmin, ymax - ymin)
    if extent <= 2.0 * _SPREAD_RADIUS:
        cx = 0.0
        cy = 0.0
        cz = 0.0
        for i in range(count):
            cx += poly[i, 0]
            cy += poly[i, 1]
            cz += poly[i, 2]
        x, y = _disc_point(cx, cy, cz, tx, ty, tz, bx, by, bz)
        cov[disc_cell(x, y, rings, sectors)] += value
        return
    if extent > _WIDE_IMAGE and _cone_deposit(cov, value, poly, count, tx, ty, tz, bx, by, bz,
                                              rings, sectors, weights):
        return
    m = int(math.ceil(extent / 0.15))
    if m > _MAX_SPLIT:
        m = _MAX_SPLIT
    n_out = 0
    total = 0.0
    for f in range(1, count - 1):
        ax, ay, az = poly[0, 0], poly[0, 1], poly[0, 2]
        ux, uy, uz = poly[f, 0] - ax, poly[f, 1] - ay, poly[f, 2] - az
        vx, vy, vz = poly[f + 1, 0] - ax, poly[f + 1, 1] - ay, poly[f + 1, 2] - az
        # images of the grid points (i, j), i + j <= m, stored row by row
        for i in range(m + 1):
            for j in range(m + 1 - i):
                s = i / m
                r = j / m
                gx, gy = _disc_point(ax + s * ux + r * vx, ay + s * uy + r * vy,
                                     az + s * uz + r * vz, tx, ty, tz, bx, by, bz)
                grid[i, j, 0] = gx
                grid[i, j, 1] = gy
        for i in range(m):
            for j in range(m - i):
                for up in range(2):
                    if up == 1 and j >= m - i - 1:
                        continue
                    if up == 0:
                        i1, j1, i2, j2 = i + 1, j, i, j + 1
                        p0x, p0y = grid[i, j, 0], grid[i, j, 1]
                    else:
                        i1, j1, i2, j2 = i + 1, j + 1, i, j + 1
                        p0x, p0y = grid[i + 1, j, 0], grid[i + 1, j, 1]
                    p1x, p1y = grid[i1, j1, 0], grid[i1, j1, 1]
                    p2x, p2y = grid[i2, j2, 0], grid[i2, j2, 1]
                    area = 0.5 * abs((p1x - p0x) * (p2y - p0y) - (p2x - p0x) * (p1y - p0y))
                    cells[n_out] = disc_cell((p0x + p1x + p2x) / 3.0, (p0y + p1y + p2y) / 3.0,
                                             rings, sectors)
                    weights[n_out] = area
                    total += area
                    n_out += 1
    if total <= 0.0:
        cov[cells[0]] += value
        return
    scale = value / total
    for k in range(n_out):
        cov[cells[k]] += weights[k] * scale


# ---------------------------------------------------------------------------
# Far-field node terms. A node's projected area seen along unit w is
# P(w) = sum_i A_i max(0, -n_i . w). Nine real SH coefficients (bands 0-2) of P
# ring where P has a kink: a flat cluster's P = |N| max(0, t) (N = sum A_i n_i,
# t = -N.w / |N|) comes out 0.094 |N| at grazing and 0.0625 |N| behind instead
# of 0, a false occlusion that every far node seen at a grazing angle adds
# (issue 15: igea +0.0035 at eps 8). So refit takes a flat part F = s N out of
# P exactly, max(0, -F . w), and keeps the SH of the rest. The share s is 1 for
# a flat cluster and falls as its normals spread (flat_share): a curved
# cluster's P is smooth, and a kink taken out of it would ring instead (a
# hemisphere's mean error: 0.0002 A with s = 0, 0.015 A with s = 1).
# ---------------------------------------------------------------------------

# zonal coefficients of the clamped cosine max(0, cos) in real SH bands 0, 1, 2
# (Ramamoorthi and Hanrahan): pi, 2 pi / 3, pi / 4, one per coefficient
SH_CLAMPED_COSINE = (math.pi, 2.0 * math.pi / 3.0, 2.0 * math.pi / 3.0, 2.0 * math.pi / 3.0,
                     0.25 * math.pi, 0.25 * math.pi, 0.25 * math.pi, 0.25 * math.pi,
                     0.25 * math.pi)
SH_COEFFICIENTS = 9


@jit_serial
def sh_basis(x, y, z, out):
    """Real spherical harmonics of bands 0-2 at unit direction (x, y, z)."""
    out[0] = 0.28209479177387814
    out[1] = 0.4886025119029199 * y
    out[2] = 0.4886025119029199 * z
    out[3] = 0.4886025119029199 * x
    out[4] = 1.0925484305920792 * x * y
    out[5] = 1.0925484305920792 * y * z
    out[6] = 0.31539156525252005 * (3.0 * z * z - 1.0)
    out[7] = 1.0925484305920792 * x * z
    out[8] = 0.5462742152960396 * (x * x - y * y)


@jit_serial
def add_clamped_cosine_sh(out, row, nx, ny, nz, weight, basis):
    """Add the SH coefficients of ``weight * max(0, -n . w)`` (an element of
    area ``weight`` and unit normal n, seen along w) to ``out[row]``;
    ``basis`` is 9 floats of scratch."""
    sh_basis(-nx, -ny, -nz, basis)
    for j in range(SH_COEFFICIENTS):
        out[row, j] += weight * SH_CLAMPED_COSINE[j] * basis[j]


@jit_serial
def sh_projected_area(sh, node, x, y, z, two_sided=False):
    """The function whose SH coefficients are ``sh[node]``, seen along unit
    direction (x, y, z), clamped at 0 (nine terms of P itself ring slightly
    negative).

    Two-sided, the area is ``sum A_i |n_i . w|``: twice the even part of the
    one-sided function, i.e. band 1 dropped and bands 0 and 2 doubled.
    """
    v = _sh_value(sh, node, x, y, z, two_sided)
    return v if v > 0.0 else 0.0


@jit_serial
def _sh_value(sh, node, x, y, z, two_sided):
    even = (sh[node, 0] * 0.28209479177387814
            + 1.0925484305920792 * (sh[node, 4] * x * y + sh[node, 5] * y * z
                                    + sh[node, 7] * x * z)
            + 0.31539156525252005 * sh[node, 6] * (3.0 * z * z - 1.0)
            + 0.5462742152960396 * sh[node, 8] * (x * x - y * y))
    if two_sided:
        return 2.0 * even
    return even + 0.4886025119029199 * (sh[node, 1] * y + sh[node, 2] * z + sh[node, 3] * x)


# the flatness 1 - |N| / A over which the flat share falls by 1/e: the least
# squares share on 300 nodes each of the bunny, rocker-arm and fandisk
# (medians 0.94, 0.80, 0.61, 0.31 at flatness 0.995, 0.98, 0.95, 0.89)
FLAT_SHARE_SCALE = 0.1


@jit_serial
def flat_share(normal_length, area):
    """Share of a node's vector area taken out of its SH as a flat disc:
    ``exp(-(1 - |N| / A) / FLAT_SHARE_SCALE)``, 1 for a flat cluster."""
    if area <= 0.0 or normal_length <= 0.0:
        return 0.0
    return math.exp(-(1.0 - normal_length / area) / FLAT_SHARE_SCALE)


@jit_serial
def node_projected_area(sh_residual, flat_normal, node, x, y, z, two_sided=False):
    """Projected area of a far-field node seen along unit direction (x, y, z):
    the exact term of its flat part F, ``max(0, -F . w)`` (two-sided
    ``|F . w|``), plus the SH of the residual (see above); never negative."""
    t = -(flat_normal[node, 0] * x + flat_normal[node, 1] * y + flat_normal[node, 2] * z)
    if two_sided:
        disc = abs(t)
    else:
        disc = t if t > 0.0 else 0.0
    v = disc + _sh_value(sh_residual, node, x, y, z, two_sided)
    return v if v > 0.0 else 0.0


@jit_serial
def triangle_solid_angle(tri):
    """Signed solid angle of a triangle at the origin (Van Oosterom and Strackee).

    Positive when the origin lies behind the triangle (on the side its
    normal points away from), so that a closed mesh with outward normals
    has a total of 4 pi at points inside it and 0 outside.
    """
    ax, ay, az = tri[0, 0], tri[0, 1], tri[0, 2]
    bx, by, bz = tri[1, 0], tri[1, 1], tri[1, 2]
    cx, cy, cz = tri[2, 0], tri[2, 1], tri[2, 2]
    la = math.sqrt(ax * ax + ay * ay + az * az)
    lb = math.sqrt(bx * bx + by * by + bz * bz)
    lc = math.sqrt(cx * cx + cy * cy + cz * cz)
    det = (ax * (by * cz - bz * cy) - ay * (bx * cz - bz * cx) + az * (bx * cy - by * cx))
    den = (la * lb * lc + (ax * bx + ay * by + az * bz) * lc
           + (ax * cx + ay * cy + az * cz) * lb + (bx * cx + by * cy + bz * cz) * la)
    if det == 0.0 and den == 0.0:
        return 0.0
    return 2.0 * math.atan2(det, den)
