"""Exact polygons laid into the hemisphere cells: an image narrower than a
cell into one cell, a wide one by sample directions tested against its cone,
and the rest cut into pieces small against the cells."""
import math

import numpy as np

from .._numba import jit_serial
from .cells import disc_cell, tiny_value

__all__ = ["deposit_polygon", "polygon_image", "deposit_wide_polygon", "split_scratch_size",
           "polygon_pieces", "GRID_SCRATCH"]


@jit_serial
def _disc_point(px, py, pz, tx, ty, tz, bx, by, bz):
    inv = 1.0 / math.sqrt(px * px + py * py + pz * pz)
    return (px * tx + py * ty + pz * tz) * inv, (px * bx + py * by + pz * bz) * inv


_MAX_SPLIT = 8
# the scratch of a split's grid points, x then y, flat and read at offsets: a
# reshape or a view in the kernel is one more reference to count, an atomic
# increment and decrement at every wide deposit
GRID_SCRATCH = 2 * (_MAX_SPLIT + 1) * (_MAX_SPLIT + 1)
# An exact polygon's image wider than WIDE cell sizes is laid into the cells by
# testing sample directions of every cell against the polygon's cone (side x
# side samples per cell), one narrower than ONE_CELL goes whole into one cell,
# and between the two it is cut into pieces of at most STEP cell sizes (at most
# _MAX_SPLIT per side). How finely, the layout says (:func:`polygon_pieces`):
# finer layouts need pieces small against their cells to converge (measured,
# the exact method at 12 x 36 on rocker-arm: MAE 0.0046 with 0.94 / 0.586 /
# 2 x 2, 0.0014 with 0.3 / 0.3 / 4 x 4), while at the default 4 x 12 the
# coarser pieces give the hierarchy the same MAE to four decimals on fandisk,
# rocker-arm and the bunny and cost a fifth less time (the exact method: 0.0026
# against 0.0023 on rocker-arm). Their cone samples stay 2 x 2 a cell: a box
# standing on a quad (tests/test_aomap.py) comes out at most 0.027 too light
# beside it with 2 x 2 (mean 0.0027 over the map), 0.011 with 4 x 4 (mean
# 0.0013), which costs 12-20 % of a default call on rocker-arm and the bunny;
# 3 x 3 overfilled the cells of two plates 0.01 apart (AO 0.04, not 0.009).
_WIDE_IMAGE = 2.35
COARSE_PIECES = (0.94, 0.586, 2)   # one cell, step, samples per side
FINE_PIECES = (0.3, 0.3, 4)
_MAX_SIDE = 4


def _split_tables(largest):
    """An m x m split of a triangle (m = 1 to ``largest``), for every m in
    turn: its grid points (i, j), i + j <= m, row by row, as the fractions
    (i / m, j / m) along its two edges, and its m^2 pieces as three indices
    into those points (each cell (i, j) the piece with its corner at (i, j),
    then the one above it where there is one). Returns the fractions, the
    pieces and where each m's points and pieces start."""
    s_all, r_all, pieces, point_start, piece_start = [], [], [], [0], [0]
    for m in range(1, largest + 1):
        index = {}
        for i in range(m + 1):
            for j in range(m + 1 - i):
                index[i, j] = len(index)
                s_all.append(i / m)
                r_all.append(j / m)
        for i in range(m):
            for j in range(m - i):
                pieces.append((index[i, j], index[i + 1, j], index[i, j + 1]))
                if j < m - i - 1:
                    pieces.append((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))
        point_start.append(len(s_all))
        piece_start.append(len(pieces))
    return (np.array(s_all), np.array(r_all), np.array(pieces, dtype=np.int64),
            np.array(point_start, dtype=np.int64), np.array(piece_start, dtype=np.int64))


_SPLIT_S, _SPLIT_R, _SPLIT_PIECES, _SPLIT_POINT_START, _SPLIT_PIECE_START = _split_tables(
    _MAX_SPLIT)


def _strip_tables(largest):
    """A split of a thin triangle into m strips across its length (m = 1 to
    ``largest``), in the layout of :func:`_split_tables`: the apex (0, 0), then
    for k = 1 to m the points k/m along each of its two long edges; the piece
    at the apex, then each strip between k/m and (k+1)/m as two pieces."""
    s_all, r_all, pieces, point_start, piece_start = [], [], [], [0], [0]
    for m in range(1, largest + 1):
        s_all.append(0.0)
        r_all.append(0.0)
        for k in range(1, m + 1):
            s_all += [k / m, 0.0]
            r_all += [0.0, k / m]
        pieces.append((0, 1, 2))
        for k in range(1, m):
            pieces.append((2 * k - 1, 2 * k + 1, 2 * k + 2))
            pieces.append((2 * k - 1, 2 * k + 2, 2 * k))
        point_start.append(len(s_all))
        piece_start.append(len(pieces))
    return (np.array(s_all), np.array(r_all), np.array(pieces, dtype=np.int64),
            np.array(point_start, dtype=np.int64), np.array(piece_start, dtype=np.int64))


# A triangle whose image is narrower than one piece of the cut (its width,
# twice its area over its longest side, at most the cut's step) gains
# nothing from m pieces across it: it is cut into m strips across its length
# instead (2m - 1 pieces, not m^2), from the corner opposite its shortest side.
# Long CAD slivers, assembly-60: 98 % of the exact triangles that the cut takes
# whole, 20 pieces on average -> 7.4
_STRIP_S, _STRIP_R, _STRIP_PIECES, _STRIP_POINT_START, _STRIP_PIECE_START = _strip_tables(
    (3 * _MAX_SPLIT + 1) // 2)

# Both cuts in one table, the strips after the m x m splits, read at offsets
# (no slice or choice of table made in the kernel); a cut's pieces index its
# own points.
_CUT_S = np.concatenate([_SPLIT_S, _STRIP_S])
_CUT_R = np.concatenate([_SPLIT_R, _STRIP_R])
_CUT_PIECES = np.concatenate([_SPLIT_PIECES, _STRIP_PIECES])
_CUT_POINT_START = np.concatenate([_SPLIT_POINT_START, _STRIP_POINT_START + len(_SPLIT_S)])
_CUT_PIECE_START = np.concatenate([_SPLIT_PIECE_START, _STRIP_PIECE_START + len(_SPLIT_PIECES)])
# where the strips' starts begin in the two start tables
_STRIP_STARTS = len(_SPLIT_POINT_START)


# Pieces in cell sizes shrink with the cells, so the coarse ones serve up to
# 8 x 24 (192 cells): there they gave the hierarchy a lower MAE than the fine
# (eps 8, coarse / fine: assembly-60 0.00238 / 0.00283, box of balls 0.00276
# / 0.00288, stacked plates 0.00448 / 0.00500) at about half the call's time
# on the assemblies, and at 6 x 12 about the same (fandisk 0.00212 / 0.00200,
# rocker-arm 0.00244 / 0.00239, the bunny 0.00317 / 0.00321) for 6-15 % less
FINE_FROM_CELLS = 193


def polygon_pieces(rings, sectors):
    """(one-cell threshold, split step, cone samples per side) for a layout:
    the coarse pieces up to 8 x 24 cells, the fine ones above."""
    return COARSE_PIECES if rings * sectors < FINE_FROM_CELLS else FINE_PIECES


def _diamond_to_angle(p4):
    """The angle of diamond angle ``p4`` in [0, 4] (:func:`diamond_angle`'s inverse)."""
    q = min(int(p4), 3)
    f = p4 - q
    return q * 0.5 * math.pi + math.atan2(f, 1.0 - f)


def _cell_sample_directions(rings, sectors, side):
    """Local directions (z along the normal) of ``side x side`` samples in each
    cell, cell-major, at the centres of equal parts of the cell's projected
    area: equal steps in ``rho^2`` and in the angle (not the diamond angle,
    whose equal steps crowd the samples towards a sector's ends; a triangle
    there took more than its share of a cell's samples; the box on a quad of
    tests/test_aomap.py: max error 0.0273 -> 0.0267, mean 0.0030 -> 0.0027)."""
    count = side * side
    out = np.empty((rings * sectors * count, 3))
    k = 0
    for c in range(rings * sectors):
        ring, sector = divmod(c, sectors)
        a0 = _diamond_to_angle(4.0 * sector / sectors)
        a1 = _diamond_to_angle(4.0 * (sector + 1) / sectors)
        for s in range(count):
            i, j = divmod(s, side)
            fr = (ring + (i + 0.5) / side) / rings
            ang = a0 + (j + 0.5) / side * (a1 - a0)
            r = math.sqrt(fr)
            x, y = r * math.cos(ang), r * math.sin(ang)
            out[k] = (x, y, math.sqrt(max(0.0, 1.0 - x * x - y * y)))
            k += 1
    # rows x, y, z: the cone test's loop then reads each at stride 1 (SIMD loads)
    return np.ascontiguousarray(out.T)


@jit_serial
def _cone_deposit(cov, row, value, poly, count, tx, ty, tz, bx, by, bz, layout, hits):
    """Spread ``value`` over the cells in proportion to how much of each cell the
    polygon covers, found by testing 4 directions per cell against its cone.

    Splitting the polygon in 3D fails for a large polygon close to the
    receiver: its outer pieces each project onto many cells but land in one,
    which then saturates. Returns False when no sample hit (a sliver), so that
    the caller splits instead. :func:`deposit_wide_polygon` inlines the same
    kernels.
    """
    weight_sum = _cone_weights(poly, count, tx, ty, tz, bx, by, bz, layout.samples,
                               layout.sector_share, layout.rings, layout.sectors, hits)
    laid = weight_sum > 0.0
    if laid:
        _lay_cell_hits(cov, row, hits, value / weight_sum, layout.rings * layout.sectors)
    return laid


@jit_serial(inline=True)
def _cone_weights(poly, count, tx, ty, tz, bx, by, bz, samples, share, rings, sectors, hits):
    """Each cell's share of the polygon by the cone's samples into
    ``hits[:cells]``; returns their sum (0 when no sample hit)."""
    e0x, e0y, e0z, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z = _cone_planes(
        poly, count, tx, ty, tz, bx, by, bz)
    ncell = rings * sectors
    per_cell = samples.shape[1] // ncell
    _cone_hits(samples, e0x, e0y, e0z, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z, hits,
               ncell * per_cell)
    return _cell_hits(hits, share, ncell, per_cell, sectors)


@jit_serial(inline=True)
def _cone_planes(poly, count, tx, ty, tz, bx, by, bz):
    """The cone's side planes (edge i from corner i to i + 1) in the receiver's
    frame (t, b, n); a triangle repeats its first plane as the fourth, which
    changes no test, so that the sample loop has no inner loop. (The corners
    read here, not by :func:`_frame_point`: an inlined helper's copy of
    ``poly`` would keep a count of it, see above ``_cone_hits``.)"""
    nx = ty * bz - tz * by
    ny = tz * bx - tx * bz
    nz = tx * by - ty * bx
    x0 = poly[0, 0] * tx + poly[0, 1] * ty + poly[0, 2] * tz
    y0 = poly[0, 0] * bx + poly[0, 1] * by + poly[0, 2] * bz
    z0 = poly[0, 0] * nx + poly[0, 1] * ny + poly[0, 2] * nz
    x1 = poly[1, 0] * tx + poly[1, 1] * ty + poly[1, 2] * tz
    y1 = poly[1, 0] * bx + poly[1, 1] * by + poly[1, 2] * bz
    z1 = poly[1, 0] * nx + poly[1, 1] * ny + poly[1, 2] * nz
    x2 = poly[2, 0] * tx + poly[2, 1] * ty + poly[2, 2] * tz
    y2 = poly[2, 0] * bx + poly[2, 1] * by + poly[2, 2] * bz
    z2 = poly[2, 0] * nx + poly[2, 1] * ny + poly[2, 2] * nz
    # a triangle's fourth corner is its first (read, not chosen in a branch,
    # so that this kernel's last use of ``poly`` lies on every path)
    c = 3 if count == 4 else 0
    x3 = poly[c, 0] * tx + poly[c, 1] * ty + poly[c, 2] * tz
    y3 = poly[c, 0] * bx + poly[c, 1] * by + poly[c, 2] * bz
    z3 = poly[c, 0] * nx + poly[c, 1] * ny + poly[c, 2] * nz
    e0x, e0y, e0z = y0 * z1 - z0 * y1, z0 * x1 - x0 * z1, x0 * y1 - y0 * x1
    e1x, e1y, e1z = y1 * z2 - z1 * y2, z1 * x2 - x1 * z2, x1 * y2 - y1 * x2
    e2x, e2y, e2z = y2 * z3 - z2 * y3, z2 * x3 - x2 * z3, x2 * y3 - y2 * x3
    e3x, e3y, e3z = e0x, e0y, e0z
    if count == 4:
        e3x, e3y, e3z = y3 * z0 - z3 * y0, z3 * x0 - x3 * z0, x3 * y0 - y3 * x0
    return e0x, e0y, e0z, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z


# The wide deposit (deposit_wide_polygon) holds no reference count. numba
# counts a reference to each array argument as a function starts and ends, and
# to each copy that an inlined function makes of one; llvmlite's pruning pass
# drops a count only where it ends once on every path, no other array's count
# ends on the way, and no call lies between (a call's error check is a way out
# of the function without the count's end). So the deposit's loops below are
# inlined into it (it calls nothing), it has no early return, and it reads
# every array once more in its last block; its two loops that add into cov are
# written out there (an inlined kernel's copy of cov kept its count). The one
# kernel before kept nine arrays' counts at every wide deposit, and the
# inlined deposit around it nine more at every exact deposit.
@jit_serial(inline=True)
def _cone_hits(samples, e0x, e0y, e0z, e1x, e1y, e1z, e2x, e2y, e2z, e3x, e3y, e3z, hits, n):
    """Every sample against the cone, in one loop without branches (SIMD):
    1 where it lies inside (on the same side of every plane as of the first)."""
    for k in range(n):
        dx, dy, dz = samples[0, k], samples[1, k], samples[2, k]
        first = e0x * dx + e0y * dy + e0z * dz
        inside = (((e1x * dx + e1y * dy + e1z * dz) * first >= 0.0)
                  & ((e2x * dx + e2y * dy + e2z * dz) * first >= 0.0)
                  & ((e3x * dx + e3y * dy + e3z * dz) * first >= 0.0))
        hits[k] = 1.0 if inside else 0.0


@jit_serial(inline=True)
def _cell_hits(hits, share, ncell, per_cell, sectors):
    """The hits summed per cell (``per_cell`` samples each, cell-major) into
    ``hits[:ncell]``, each times its sector's share; returns their sum."""
    weight_sum = 0.0
    # ring by ring, so that a cell's sector needs no division (c % sectors was
    # an integer division at every cell: 192 of them a deposit at 8 x 24)
    for ring in range(ncell // sectors):
        for sector in range(sectors):
            c = ring * sectors + sector
            h = 0.0
            for k in range(per_cell * c, per_cell * (c + 1)):
                h += hits[k]
            # cells differ in share only by their sector's width
            hits[c] = h * share[sector]
            weight_sum += hits[c]
    return weight_sum


@jit_serial(inline=True)
def _lay_cell_hits(cov, row, hits, scale, ncell):
    """Each cell's share (``hits[:ncell]``) times ``scale`` into row ``row``."""
    for c in range(ncell):
        if hits[c] > 0.0:
            cov[row, c] += hits[c] * scale


@jit_serial(inline=True)
def _under_samples(poly, count, tx, ty, tz, bx, by, bz, floor):
    """Whether the polygon's directions all lie lower above the tangent plane
    than ``floor`` (so that :func:`_cone_deposit` would find no sample in it).

    An edge's great-circle arc between unit directions a and b rises at most
    to ``max(a_z, b_z) / cos(theta / 2)`` (theta the angle between them, and
    ``cos(theta / 2) = |a + b| / 2``); inside the edges the polygon is no
    higher than on them unless it holds the zenith, which it does when the
    zenith lies on the same side of every edge's plane.
    """
    nx = ty * bz - tz * by
    ny = tz * bx - tx * bz
    nz = tx * by - ty * bx
    top = 0.0
    above = 0
    below = 0
    for i in range(count):
        j = i + 1 if i + 1 < count else 0
        # corners i and i + 1 in the receiver's frame (t, b, n): a and q
        ax, ay, az = _frame_point(poly, i, tx, ty, tz, bx, by, bz, nx, ny, nz)
        qx, qy, qz = _frame_point(poly, j, tx, ty, tz, bx, by, bz, nx, ny, nz)
        la = math.sqrt(ax * ax + ay * ay + az * az)
        lb = math.sqrt(qx * qx + qy * qy + qz * qz)
        if not (la > 0.0 and lb > 0.0):
            return False
        ax, ay, az = ax / la, ay / la, az / la
        qx, qy, qz = qx / lb, qy / lb, qz / lb
        sx, sy, sz = ax + qx, ay + qy, az + qz
        half = 0.5 * math.sqrt(sx * sx + sy * sy + sz * sz)
        if not half > 1e-3:
            return False  # an edge of nearly 180 degrees: no useful bound
        top = max(top, max(az, qz) / half)
        # the zenith's side of the edge's plane: the z of a x q
        side = ax * qy - ay * qx
        above += side > 0.0
        below += side < 0.0
    if above == count or below == count:
        return False
    return top < floor * (1.0 - 1e-6)


# inlined: called with the constant corners 0-3, numba compiled a call once per
# constant (Literal[int]) and once for a variable index
@jit_serial(inline=True)
def _frame_point(poly, i, tx, ty, tz, bx, by, bz, nx, ny, nz):
    return (poly[i, 0] * tx + poly[i, 1] * ty + poly[i, 2] * tz,
            poly[i, 0] * bx + poly[i, 1] * by + poly[i, 2] * bz,
            poly[i, 0] * nx + poly[i, 1] * ny + poly[i, 2] * nz)


def _sector_shares(sectors):
    """Angular width of each sector (bounded by diamond angles 4 k / sectors)."""
    edges = [_diamond_to_angle(4.0 * k / sectors) for k in range(sectors + 1)]
    return np.diff(np.array(edges))




@jit_serial(inline=True)
def deposit_polygon(cov, row, value, poly, count, tx, ty, tz, bx, by, bz, layout,
                    grid, cells, weights):
    """Spread an exact polygon's form factor ``value`` over the cells its image covers.

    The polygon (relative to the receiver, above its tangent plane) is cut into
    a fan, each fan triangle into ``m x m`` sub-triangles; each sub-triangle's
    image on the disc is weighted by its own area there, and the weights are
    scaled so that they add up to ``value`` exactly. ``grid``, ``cells`` and
    ``weights`` are scratch arrays of :func:`split_scratch_size` entries and
    ``grid`` one of ``GRID_SCRATCH``. The thresholds
    and the size of the pieces scale with the cells (see ``_WIDE_IMAGE``).

    Two steps: :func:`polygon_image` (inlined: most exact deposits are tiny or
    within one cell, 70 % on the gearbox, and go whole into the cell it
    gives), then, for an image wider than one cell,
    :func:`deposit_wide_polygon` (called). Loops over many deposits write the
    two steps out themselves (``polygon_image`` says why).
    """
    cell, wide, extent, x0, y0, x1, y1, x2, y2 = polygon_image(
        poly, count, tx, ty, tz, bx, by, bz, value, layout)
    if wide:
        deposit_wide_polygon(cov, row, value, poly, count, tx, ty, tz, bx, by, bz,
                             layout.samples, layout.sector_share, layout.rings, layout.sectors,
                             layout.cell_size, layout.polygon_step, layout.sample_floor, grid,
                             cells, weights, extent, x0, y0, x1, y1, x2, y2)
    else:
        cov[row, cell] += value


@jit_serial(inline=True)
def polygon_image(poly, count, tx, ty, tz, bx, by, bz, value, layout):
    """:func:`deposit_polygon`'s first step: whether the polygon's image is
    wider than one cell (and its value not tiny, ``kernels.cells.TINY_SHARE``),
    else the cell of its centre direction, which takes the whole value.
    Returns (cell, wide, extent, the first three corners' images x0, y0, x1,
    y1, x2, y2), the rest for :func:`deposit_wide_polygon`.

    Every array is read in its first lines, without a branch: inlined, this
    copies its array arguments, each a reference that numba counts, and
    llvmlite's pruning pass drops such a count where it ends in the block it
    began in, but not where it ends in a branch and after it, or where a
    call lies between (its error exit leaves without the count's end). The
    whole deposit inlined into a loop over deposits counted nine arrays at
    every deposit; such loops add the value into the cell or call
    :func:`deposit_wide_polygon` themselves, with their own arrays."""
    rings, sectors = layout.rings, layout.sectors
    cell_size, one_cell = layout.cell_size, layout.one_cell_polygon
    # a triangle's fourth corner read as its third again (the same bounds)
    last = 2 + (count == 4)
    p0x, p0y, p0z = poly[0, 0], poly[0, 1], poly[0, 2]
    p1x, p1y, p1z = poly[1, 0], poly[1, 1], poly[1, 2]
    p2x, p2y, p2z = poly[2, 0], poly[2, 1], poly[2, 2]
    p3x, p3y, p3z = poly[last, 0], poly[last, 1], poly[last, 2]
    # (branches on numbers only from here)
    x0 = y0 = x1 = y1 = x2 = y2 = extent = 0.0
    # too little to matter where it lies (kernels.cells.TINY_SHARE): no extent
    wide = value > tiny_value(cell_size)
    if wide:
        x0, y0 = _disc_point(p0x, p0y, p0z, tx, ty, tz, bx, by, bz)
        x1, y1 = _disc_point(p1x, p1y, p1z, tx, ty, tz, bx, by, bz)
        x2, y2 = _disc_point(p2x, p2y, p2z, tx, ty, tz, bx, by, bz)
        x3, y3 = x2, y2
        if count == 4:
            x3, y3 = _disc_point(p3x, p3y, p3z, tx, ty, tz, bx, by, bz)
        extent = max(max(x0, x1, x2, x3) - min(x0, x1, x2, x3),
                     max(y0, y1, y2, y3) - min(y0, y1, y2, y3))
        wide = extent > one_cell * cell_size
    cell = 0
    if not wide:
        # the corners' sum (polygon_vertex_sum's order)
        cx = 0.0 + p0x + p1x + p2x
        cy = 0.0 + p0y + p1y + p2y
        cz = 0.0 + p0z + p1z + p2z
        if count == 4:
            cx += p3x
            cy += p3y
            cz += p3z
        x, y = _disc_point(cx, cy, cz, tx, ty, tz, bx, by, bz)
        cell = disc_cell(x, y, rings, sectors)
    return cell, wide, extent, x0, y0, x1, y1, x2, y2


@jit_serial
def deposit_wide_polygon(cov, row, value, poly, count, tx, ty, tz, bx, by, bz, samples, share,
                         rings, sectors, cell_size, step, sample_floor, grid, cells, weights,
                         extent, x0, y0, x1, y1, x2, y2):
    """:func:`deposit_polygon` for an image wider than one cell (``extent`` and
    the first three corners' images given, by :func:`polygon_image`; the
    layout's arrays and numbers given one by one): by the cone's samples,
    else cut into pieces."""
    laid = False
    # a wide image that lies along the horizon below every cone sample (the
    # receiver's neighbouring triangles, nearly in its tangent plane: nine in
    # ten wide images on the bunny) would hit none of them: it is split at once
    if extent > _WIDE_IMAGE * cell_size and not _under_samples(
            poly, count, tx, ty, tz, bx, by, bz, sample_floor):
        weight_sum = _cone_weights(poly, count, tx, ty, tz, bx, by, bz, samples, share, rings,
                                   sectors, weights)
        if weight_sum > 0.0:
            # _lay_cell_hits written out: inlined, its copy of cov kept a count
            scale = value / weight_sum
            for c in range(rings * sectors):
                if weights[c] > 0.0:
                    cov[row, c] += weights[c] * scale
            laid = True
    if not laid:
        m = int(math.ceil(extent / (step * cell_size)))
        if m > _MAX_SPLIT:
            m = _MAX_SPLIT
        apex, strips = _thin_apex(count, x0, y0, x1, y1, x2, y2, step * cell_size)
        if strips:
            m = (3 * m + 1) // 2
        n_out, total = _cut_pieces(poly, count, tx, ty, tz, bx, by, bz, rings, sectors, m,
                                   apex, strips, grid, cells, weights)
        # _lay_pieces written out (as above)
        scale = value / total if total > 0.0 else 0.0
        rest = 0.0 if total > 0.0 else value
        for k in range(n_out):
            cov[row, cells[k]] += weights[k] * scale
        cov[row, cells[0]] += rest
    # every array read once more here, in the last block, so that each one's
    # count ends in one place (see above _cone_hits); the sum is not used
    return (cov.shape[0] + poly.shape[0] + samples.shape[0] + share.shape[0] + grid.shape[0]
            + cells.shape[0] + weights.shape[0])


@jit_serial(inline=True)
def _cut_pieces(poly, count, tx, ty, tz, bx, by, bz, rings, sectors, m, apex, strips, grid,
                cells, weights):
    """Cut the polygon (a fan from corner 0, or a thin triangle from its apex)
    into the pieces of an m x m split (_split_tables) or of m strips
    (_strip_tables): each piece's cell into ``cells`` and its image's area
    into ``weights``. Returns how many pieces and their areas' sum (in the
    pieces' order). The points' projections and the pieces' cells are loops of
    their own, so that they run as SIMD code; the points' x in grid[:half],
    y in grid[half:] (GRID_SCRATCH)."""
    half = grid.shape[0] // 2
    table = m - 1 + (_STRIP_STARTS if strips else 0)
    p_lo = _CUT_POINT_START[table]
    points = _CUT_POINT_START[table + 1] - p_lo
    t_lo = _CUT_PIECE_START[table]
    pieces = _CUT_PIECE_START[table + 1] - t_lo
    n_out = 0
    total = 0.0
    for f in range(1, count - 1):
        i0 = apex
        i1 = (apex + f) % count
        i2 = (apex + f + 1) % count
        ax, ay, az = poly[i0, 0], poly[i0, 1], poly[i0, 2]
        ux, uy, uz = poly[i1, 0] - ax, poly[i1, 1] - ay, poly[i1, 2] - az
        vx, vy, vz = poly[i2, 0] - ax, poly[i2, 1] - ay, poly[i2, 2] - az
        for q in range(points):
            s = _CUT_S[p_lo + q]
            r = _CUT_R[p_lo + q]
            # _disc_point written out: called, it kept this loop scalar
            px = ax + s * ux + r * vx
            py = ay + s * uy + r * vy
            pz = az + s * uz + r * vz
            inv = 1.0 / math.sqrt(px * px + py * py + pz * pz)
            grid[q] = (px * tx + py * ty + pz * tz) * inv
            grid[half + q] = (px * bx + py * by + pz * bz) * inv
        for k in range(pieces):
            j0 = _CUT_PIECES[t_lo + k, 0]
            j1 = _CUT_PIECES[t_lo + k, 1]
            j2 = _CUT_PIECES[t_lo + k, 2]
            p0x, p0y = grid[j0], grid[half + j0]
            p1x, p1y = grid[j1], grid[half + j1]
            p2x, p2y = grid[j2], grid[half + j2]
            area = 0.5 * abs((p1x - p0x) * (p2y - p0y) - (p2x - p0x) * (p1y - p0y))
            cells[n_out + k] = disc_cell((p0x + p1x + p2x) / 3.0, (p0y + p1y + p2y) / 3.0,
                                         rings, sectors)
            weights[n_out + k] = area
        for k in range(pieces):
            total += weights[n_out + k]
        n_out += pieces
    return n_out, total


@jit_serial(inline=True)
def _thin_apex(count, x0, y0, x1, y1, x2, y2, piece):
    """For a triangle (``count`` 3, its corners' images on the disc given)
    whose image is at most ``piece`` wide (twice its area over its longest
    side): the corner opposite its shortest side, and True; else (0, False)."""
    if count != 3:
        return 0, False
    e0 = (x1 - x2) ** 2 + (y1 - y2) ** 2
    e1 = (x2 - x0) ** 2 + (y2 - y0) ** 2
    e2 = (x0 - x1) ** 2 + (y0 - y1) ** 2
    twice_area = abs((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
    longest = math.sqrt(max(e0, e1, e2))
    if twice_area > piece * longest:
        return 0, False
    if e0 <= e1 and e0 <= e2:
        return 0, True
    return (1, True) if e1 <= e2 else (2, True)


@jit_serial
def split_scratch_size(rings, sectors):
    """Entries of the scratch arrays ``cells`` and ``weights`` that
    :func:`deposit_polygon` needs for ``rings x sectors`` cells."""
    return max(2 * 2 * _MAX_SPLIT * _MAX_SPLIT, _MAX_SIDE * _MAX_SIDE * rings * sectors)
