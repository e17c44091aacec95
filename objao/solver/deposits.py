"""Cell deposits of the packet walk, lane by lane: an exact triangle's clipped
polygon, a far-field element's spread image, and the deferred log that holds
a packet's deposits until the end of its walk (split from :mod:`.lanes`,
whose loops run across the lanes; these run per lane, over a lane's entries).
"""
import numpy as np

from .._numba import jit_serial
from ..kernels import (SPREAD_POINTS, SPREAD_REACH, clip_triangle_to_hemisphere,
                       deposit_direction, deposit_wide_polygon, disc_cell, frame_image_axes,
                       one_ring_limit, polygon_image, ring1_point, spread_layout,
                       spread_point, tiny_value)
from ..kernels.cells import _ONE_CELL as ONE_CELL
from ..kernels.cells import add_splat, splat_cells
from .common import _hidden
from .lanes import (B_X, B_Y, B_Z, CELL, D_X, D_Y, N_X, N_Y, N_Z, P_X, P_Y, P_Z, SPREAD, T_X,
                    T_Y, T_Z, TOTAL, U_X, U_Y, U_Z, VALUE, lanes_with_value)
from .packets import LANES, lowest_lane

__all__ = ["deposit_exact", "deposit_cells", "LOG_ENTRIES", "deposit_log", "log_far", "held_log",
           "take_held",
           "replay_far", "replay_single", "replay_log", "log_exact", "replay_exact"]


@jit_serial
def deposit_exact(cov, ln, m, corners, i, local, poly, layout, samples, share, grid,
                  split_cells, split_weights):
    """Each lane's exact value (row VALUE) laid into its cells by the clipped
    polygon's image (:func:`objao.kernels.deposit_polygon`), lane by lane.
    ``samples`` and ``share`` are the layout's (``layout.samples``,
    ``layout.sector_share``), read by the caller once: read here, each
    would be a reference counted at every call."""
    L = LANES
    for l in range(m):
        v = ln[VALUE * L + l]
        if v <= 0.0:
            continue
        nx, ny, nz = ln[N_X * L + l], ln[N_Y * L + l], ln[N_Z * L + l]
        for c in range(3):
            local[c, 0] = corners[i, c, 0] - ln[P_X * L + l]
            local[c, 1] = corners[i, c, 1] - ln[P_Y * L + l]
            local[c, 2] = corners[i, c, 2] - ln[P_Z * L + l]
        count = clip_triangle_to_hemisphere(local, nx, ny, nz, poly)
        tx, ty, tz = ln[T_X * L + l], ln[T_Y * L + l], ln[T_Z * L + l]
        bx, by, bz = ln[B_X * L + l], ln[B_Y * L + l], ln[B_Z * L + l]
        # deposit_polygon's two steps written out (polygon_image says why)
        cell, wide, extent, x0, y0, x1, y1, x2, y2 = polygon_image(
            poly, count, tx, ty, tz, bx, by, bz, v, layout)
        if not wide:
            cov[l, cell] += v
        else:
            deposit_wide_polygon(cov, l, v, poly, count, tx, ty, tz, bx, by, bz, samples, share,
                                 layout.rings, layout.sectors, layout.cell_size,
                                 layout.polygon_step, layout.sample_floor, grid, split_cells,
                                 split_weights, extent, x0, y0, x1, y1, x2, y2)


@jit_serial
def deposit_cells(cov, ln, m, layout, cull_hidden, enx, eny, enz, flat):
    """Each lane's VALUE laid into its cells (:func:`objao.kernels.deposit_direction`:
    direction U, spread over the image of an element of angular radius SPREAD
    and unit normal (enx, eny, enz) of flatness ``flat`` when that is wide),
    lane by lane. Vectorised over the lanes (the cells of a centre and six
    points for all 16 lanes at once, then the additions) it was slower:
    measured 270-420 against about 170 ns per packet, because half the lanes
    have nothing to deposit at a typical node."""
    L = LANES
    for l in range(m):
        v = ln[VALUE * L + l]
        if v <= 0.0:
            continue
        ux, uy, uz = ln[U_X * L + l], ln[U_Y * L + l], ln[U_Z * L + l]
        spread = ln[SPREAD * L + l]
        tx, ty, tz = ln[T_X * L + l], ln[T_Y * L + l], ln[T_Z * L + l]
        bx, by, bz = ln[B_X * L + l], ln[B_Y * L + l], ln[B_Z * L + l]
        if cull_hidden and _hidden(cov, l, layout.capacity, ux, uy, uz, spread, tx, ty, tz, bx, by,
                                   bz, layout.rings, layout.sectors):
            continue  # behind a full cell: its spread would leak to the cells beside
        deposit_direction(cov, l, v, ux, uy, uz, spread, tx, ty, tz, bx, by, bz, layout, enx, eny,
                          enz, flat)


# Deferred cell deposits. The far-field terms of a packet (nodes and
# point-kernel triangles) are logged per lane as (disc x, disc y, spread, value)
# and laid into the cells afterwards, all entries of a lane in one loop that
# SIMD runs over the entries (every lane of that loop has work, and the cells
# of the points come without branches), and exact triangles as (index,
# value). A receiver whose whole occlusion stays below the smallest cell's
# share cannot fill any cell, so its cells change nothing: its log is dropped.
# A full log is laid into the cells at once, which changes nothing either (the
# cover of a cell is a sum; only the rounding of its order differs).
LOG_ENTRIES = 128
# a far entry k of lane l: disc point (x, y), spread, value, and the element's
# unit normal (world space) and flatness, far[l, 0:8, k]; one that goes into one
# cell, its disc point and value, far[l, 8:11, k] (counted apart). Each quantity
# a row of its own, so that the replay's loops over the entries read them as
# contiguous vectors (entries as rows of 4 + 4, read at a stride, made the
# images' axes cost 15 against 4 ns an entry)


@jit_serial
def deposit_log(rows):
    """A packet's log: far-field entries ``(LANES, 11, LOG_ENTRIES + 1)`` (rows 0-7
    the entries wider than one cell, rows 8-10 those that go into one cell:
    x, y, value), exact entries (triangle and its one cell or -1, value) and
    the counts per lane (far entries, exact entries, one-cell entries)."""
    # a spare column: log_far writes each entry into both logs
    far = np.empty((LANES, 11, rows + 1))
    exact_tri = np.empty((LANES, 2, rows), dtype=np.int64)
    exact_value = np.empty((LANES, rows))
    counts = np.zeros((LANES, 3), dtype=np.int64)
    cells = np.empty(rows * SPREAD_POINTS, dtype=np.int32)
    return far, exact_tri, exact_value, counts, cells


@jit_serial(inline=True)
def log_far(ln, m, cov, far, counts, cells, rings, sectors, cell_size, enx, eny, enz, flat,
            held, splat_from):
    """Log each lane's far-field VALUE at its disc point (D) and SPREAD, with
    the element's unit normal (world space) and flatness for its image. One
    narrower than a cell (a third to two fifths of the entries at eps 8), or of
    a value too small to matter where it lies (:func:`objao.kernels.tiny_value`),
    goes into a log of its own (its disc point and value alone), and then skips
    the image's axes and points. A full log is laid in at once: into ``cov``
    where no lane splats (``held`` of length 0), else into ``held[0]`` as
    points and ``held[1]`` splatted, since whether the lane splats is known
    only at the end of its walk (:func:`take_held`); but a lane whose sum has
    reached ``splat_from`` already will splat (every term is at least 0), so
    its log goes into ``cov`` splatted (the receivers of the nested shells:
    most of their logs, which laid both ways made their walk 2x as long).

    Inlined into the walk: called, a function that calls another (here
    :func:`_flush`) keeps numba's reference counts of its array arguments, an
    atomic increment and decrement of each at every call (six arrays, at
    every far node and point-kernel triangle; the elephant's solve 0.80-0.88
    of the time without them, with the other counts the walk dropped)."""
    L = LANES
    single = ONE_CELL * cell_size
    tiny = tiny_value(cell_size)
    active = lanes_with_value(ln, m)
    while active != 0:
        l = lowest_lane(active)
        active &= active - 1
        v = ln[VALUE * L + l]
        spread = ln[SPREAD * L + l]
        # a computed flag, not a constant: numba compiles a callee once per
        # constant argument value (Literal[bool]), and this chain of calls
        # made the walk's first compile 20-30 s longer
        one_cell = (spread <= single) | (v <= tiny)
        wide_n = counts[l, 0]
        one_n = counts[l, 2]
        n = one_n if one_cell else wide_n
        if n == LOG_ENTRIES:
            _flush(cov, held, ln, l, far, n, cells, rings, sectors, cell_size, splat_from,
                   one_cell)
            one_n = 0 if one_cell else one_n
            wide_n = wide_n if one_cell else 0
        # the entry written into both logs, counted in its own: a select
        # instead of a branch that a quarter to two fifths of the entries take
        # (the log behind its count is not read; a full one's spare column
        # takes the write)
        dx = ln[D_X * L + l]
        dy = ln[D_Y * L + l]
        far[l, 8, one_n] = dx
        far[l, 9, one_n] = dy
        far[l, 10, one_n] = v
        far[l, 0, wide_n] = dx
        far[l, 1, wide_n] = dy
        far[l, 2, wide_n] = spread
        far[l, 3, wide_n] = v
        far[l, 4, wide_n] = enx
        far[l, 5, wide_n] = eny
        far[l, 6, wide_n] = enz
        far[l, 7, wide_n] = flat
        counts[l, 2] = one_n + (1 if one_cell else 0)
        counts[l, 0] = wide_n + (0 if one_cell else 1)


@jit_serial
def _flush(cov, held, ln, l, far, n, cells, rings, sectors, cell_size, splat_from, single):
    """Lay lane ``l``'s full log (the one-cell entries' if ``single``, else
    the wider ones') in at once, as :func:`log_far` says: into ``cov`` as
    points where no lane splats, splatted where the lane's sum has reached
    ``splat_from``, else into ``held`` both ways."""
    # the flags computed, not constants (see log_far): one compiled callee
    splat = held.shape[0] > 0 and ln[TOTAL * LANES + l] >= splat_from
    if held.shape[0] == 0 or splat:
        _replay_entries(cov, ln, l, far, n, cells, rings, sectors, cell_size, splat, single)
    else:
        _replay_entries(held[0], ln, l, far, n, cells, rings, sectors, cell_size, splat, single)
        _replay_entries(held[1], ln, l, far, n, cells, rings, sectors, cell_size, not splat,
                        single)


@jit_serial
def _replay_entries(cov, ln, l, far, n, cells, rings, sectors, cell_size, splat, single):
    if single:
        replay_single(cov, l, far, n, cells, rings, sectors, splat)
    else:
        replay_far(cov, ln, l, far, n, cells, rings, sectors, cell_size, splat)


@jit_serial
def held_log(splats, ncells):
    """The cells of flushed far-field logs, as points and splatted
    ``(2, LANES, ncells)``, for a walk whose lanes may splat; else empty."""
    return np.zeros((2 if splats else 0, LANES, ncells))


@jit_serial
def take_held(cov, held, l, splat):
    """Add lane ``l``'s flushed far-field cells (:func:`log_far`), splatted or not."""
    if held.shape[0] == 0:
        return
    k = 1 if splat else 0
    for c in range(cov.shape[1]):
        cov[l, c] += held[k, l, c]


@jit_serial
def replay_log(cov, ln, l, far, counts, cells, rings, sectors, cell_size, splat):
    """Lay all of lane ``l``'s logged far-field entries into its cells, their
    points splatted if ``splat`` (:func:`objao.kernels.splat_point`)."""
    replay_single(cov, l, far, counts[l, 2], cells, rings, sectors, splat)
    replay_far(cov, ln, l, far, counts[l, 0], cells, rings, sectors, cell_size, splat)


@jit_serial
def replay_single(cov, l, far, n, cells, rings, sectors, splat):
    """Lay lane ``l``'s ``n`` logged one-cell entries into its cells: their
    cells in one SIMD loop, then the additions (or each splatted)."""
    if splat:
        cells4, fractions = _splat_cells_of(far[l, 8, :n], far[l, 9, :n], rings, sectors)
        for k in range(n):
            add_splat(cov, l, cells4[0, k], cells4[1, k], cells4[2, k], cells4[3, k],
                      fractions[0, k], fractions[1, k], far[l, 10, k])
        return
    for k in range(n):
        cells[k] = disc_cell(far[l, 8, k], far[l, 9, k], rings, sectors)
    for k in range(n):
        cov[l, cells[k]] += far[l, 10, k]


@jit_serial
def replay_far(cov, ln, l, far, n, cells, rings, sectors, cell_size, splat):
    """Lay lane ``l``'s ``n`` logged far-field entries into its cells, as
    :func:`objao.kernels.deposit_direction` would have one by one. The images'
    axes and the points of one ring (the common case) are found in one loop
    over the entries, and the points' cells in a loop of their own; both run
    as SIMD code (no branches: measured 3x faster than one deposit at a time).
    The wider ones (past one ring: a quarter of the bunny's far entries at
    eps 2, none at eps 8) are gathered and laid the same way, their points in
    one loop and the points' cells in another (:func:`_replay_wide`). Entries
    that go into one cell are not here: :func:`log_far` keeps them in a log
    of their own (:func:`replay_single`)."""
    L = LANES
    tx, ty, tz = ln[T_X * L + l], ln[T_Y * L + l], ln[T_Z * L + l]
    bx, by, bz = ln[B_X * L + l], ln[B_Y * L + l], ln[B_Z * L + l]
    h = cell_size
    one_ring = one_ring_limit(h)
    # the points' x and y in two arrays: interleaved in one, the splat's
    # strided views of it made numba compile _splat_cells_of a second time
    points_x = np.empty(SPREAD_POINTS * n)
    points_y = np.empty(SPREAD_POINTS * n)
    for k in range(n):
        x = far[l, 0, k]
        y = far[l, 1, k]
        step = SPREAD_REACH * min(far[l, 2, k], 1.0) / 1.5
        a1x, a1y, a2x, a2y = frame_image_axes(x, y, far[l, 4, k], far[l, 5, k],
                                              far[l, 6, k], far[l, 7, k], tx, ty, tz, bx,
                                              by, bz)
        for j in range(SPREAD_POINTS):
            px, py = ring1_point(x, y, step, j, a1x, a1y, a2x, a2y)
            points_x[7 * k + j] = px
            points_y[7 * k + j] = py
    # the points' cells in a loop of their own: in the loop above, with the
    # axes' arithmetic, LLVM left it scalar (objao bench simd: 0 packed
    # instructions against 172); a splat finds its own cells
    if not splat:
        for q in range(SPREAD_POINTS * n):
            cells[q] = disc_cell(points_x[q], points_y[q], rings, sectors)
    else:
        cells4, fractions = _splat_cells_of(points_x, points_y, rings, sectors)
    # an int64, not the constant 0: numba compiled _replay_wide once for the
    # literal 0 (Literal[int]) and once more for an integer
    wide = np.int64(0)
    # each of the pattern's points adds into a row of its own, so that the
    # seven additions of an entry whose points share a cell do not wait on
    # one another; the rows are summed at the end
    ncells = rings * sectors
    acc = np.zeros((SPREAD_POINTS, 0 if splat else ncells))
    for k in range(n):
        v = far[l, 3, k]
        if far[l, 2, k] <= one_ring:
            share = v / 7.0
            if splat:
                for q in range(7 * k, 7 * k + SPREAD_POINTS):
                    add_splat(cov, l, cells4[0, q], cells4[1, q], cells4[2, q], cells4[3, q],
                              fractions[0, q], fractions[1, q], share)
                continue
            for j in range(SPREAD_POINTS):
                acc[j, cells[7 * k + j]] += share
        else:
            # its ring-one cells are not needed: the slot holds its index now
            cells[wide] = k
            wide += 1
    if not splat:  # splatted points went into cov at once
        for c in range(ncells):
            total = 0.0
            for j in range(SPREAD_POINTS):
                total += acc[j, c]
            cov[l, c] += total
    if wide > 0:
        _replay_wide(cov, l, far, cells, wide, tx, ty, tz, bx, by, bz, rings, sectors, h, splat)


@jit_serial
def _replay_wide(cov, l, far, entries, count, tx, ty, tz, bx, by, bz, rings, sectors, cell_size,
                 splat):
    """Lay far entries ``entries[:count]`` of lane ``l``, each wider than one
    ring, into its cells: the points of :func:`objao.kernels.deposit_disc_axes`
    (the same points, shares and cells), all entries' points in one loop, their
    cells in another, then the additions. One deposit at a time, each point's
    cell found beside its arithmetic, ran scalar.

    Every array is made before the branches on ``splat`` (empty where that
    way does not need it), and each way has loops of its own: an array made
    in one branch kept numba's reference count going down and up again at
    every point of the loop after it (an atomic decrement and increment a
    point, and that loop scalar: at eps 1 the elephant's samples were a third
    in the runtime's counts; README "A reference count at every wide point")."""
    sizes = np.empty(count, dtype=np.int64)
    steps = np.empty(count)
    for w in range(count):
        sizes[w], steps[w] = spread_layout(far[l, 2, entries[w]], cell_size)
    total = sizes.sum()
    px = np.empty(total)
    py = np.empty(total)
    start = 0
    for w in range(count):
        k = entries[w]
        x = far[l, 0, k]
        y = far[l, 1, k]
        points, step = sizes[w], steps[w]
        a1x, a1y, a2x, a2y = frame_image_axes(x, y, far[l, 4, k], far[l, 5, k],
                                              far[l, 6, k], far[l, 7, k], tx, ty, tz, bx,
                                              by, bz)
        for p in range(points):
            px[start + p], py[start + p] = spread_point(x, y, step, p, a1x, a1y, a2x, a2y)
        start += points
    split = total if splat else 0
    cells4 = np.empty((4, split), dtype=np.int32)
    fractions = np.empty((2, split))
    cell = np.empty(total - split, dtype=np.int32)
    if splat:
        _splat_cells_into(px, py, rings, sectors, cells4, fractions)
        start = 0
        for w in range(count):
            points = sizes[w]
            share = far[l, 3, entries[w]] / points
            for q in range(start, start + points):
                add_splat(cov, l, cells4[0, q], cells4[1, q], cells4[2, q], cells4[3, q],
                          fractions[0, q], fractions[1, q], share)
            start += points
    else:
        for q in range(total):
            cell[q] = disc_cell(px[q], py[q], rings, sectors)
        start = 0
        for w in range(count):
            points = sizes[w]
            share = far[l, 3, entries[w]] / points
            for q in range(start, start + points):
                cov[l, cell[q]] += share
            start += points


@jit_serial
def _splat_cells_of(xs, ys, rings, sectors):
    """:func:`objao.kernels.cells.splat_cells` of every disc point (xs, ys), in
    one loop that runs as SIMD code: the four cells ``(4, n)`` and the two
    fractions ``(2, n)``. Splatted one at a time, beside the scattered
    additions, a point's cells stayed scalar (a splatting receiver cost twice
    a plain one's replay)."""
    n = xs.shape[0]
    cells4 = np.empty((4, n), dtype=np.int32)
    fractions = np.empty((2, n))
    _splat_cells_into(xs, ys, rings, sectors, cells4, fractions)
    return cells4, fractions


@jit_serial(inline=True)
def _splat_cells_into(xs, ys, rings, sectors, cells4, fractions):
    """:func:`_splat_cells_of` into arrays made by the caller."""
    for k in range(xs.shape[0]):
        c0, c1, c2, c3, a, b = splat_cells(xs[k], ys[k], rings, sectors)
        cells4[0, k] = c0
        cells4[1, k] = c1
        cells4[2, k] = c2
        cells4[3, k] = c3
        fractions[0, k] = a
        fractions[1, k] = b


@jit_serial(inline=True)
def log_exact(ln, m, i, cov, corners, fans, exact_tri, exact_value, counts, local, poly, layout,
              samples, share, grid, split_cells, split_weights):
    """Log each lane's exact VALUE of triangle ``i`` (``i < 0``: fan triangle
    ``-1 - i`` of a polygon node) and its row CELL (the one cell a tiny
    deposit goes into, else -1; :func:`exact_lanes.centre_cells`). Inlined into
    the walk, as :func:`log_far` is and for the same reason."""
    L = LANES
    active = lanes_with_value(ln, m)
    while active != 0:
        l = lowest_lane(active)
        active &= active - 1
        v = ln[VALUE * L + l]
        n = counts[l, 1]
        if n == LOG_ENTRIES:
            replay_exact(cov, ln, l, corners, fans, exact_tri, exact_value, n, local, poly,
                         layout, samples, share, grid, split_cells, split_weights)
            n = 0
        exact_tri[l, 0, n] = i
        exact_tri[l, 1, n] = np.int64(ln[CELL * L + l])
        exact_value[l, n] = v
        counts[l, 1] = n + 1


@jit_serial
def replay_exact(cov, ln, l, corners, fans, exact_tri, exact_value, n, local, poly, layout,
                 samples, share, grid, split_cells, split_weights):
    """Lay lane ``l``'s logged exact triangles (elements, or polygon nodes'
    fan triangles) into its cells by their clipped polygons' images
    (:func:`objao.kernels.deposit_polygon`); a tiny one into the cell logged
    with it, as ``deposit_polygon`` would lay it. ``samples`` and ``share``
    as for :func:`deposit_exact`."""
    L = LANES
    px, py, pz = ln[P_X * L + l], ln[P_Y * L + l], ln[P_Z * L + l]
    nx, ny, nz = ln[N_X * L + l], ln[N_Y * L + l], ln[N_Z * L + l]
    tx, ty, tz = ln[T_X * L + l], ln[T_Y * L + l], ln[T_Z * L + l]
    bx, by, bz = ln[B_X * L + l], ln[B_Y * L + l], ln[B_Z * L + l]
    for k in range(n):
        one = exact_tri[l, 1, k]
        if one >= 0:
            cov[l, one] += exact_value[l, k]
            continue
        i = exact_tri[l, 0, k]
        src = corners if i >= 0 else fans
        j = i if i >= 0 else -1 - i
        for c in range(3):
            local[c, 0] = src[j, c, 0] - px
            local[c, 1] = src[j, c, 1] - py
            local[c, 2] = src[j, c, 2] - pz
        count = clip_triangle_to_hemisphere(local, nx, ny, nz, poly)
        v = exact_value[l, k]
        # deposit_polygon's two steps written out (polygon_image says why)
        cell, wide, extent, x0, y0, x1, y1, x2, y2 = polygon_image(
            poly, count, tx, ty, tz, bx, by, bz, v, layout)
        if not wide:
            cov[l, cell] += v
        else:
            deposit_wide_polygon(cov, l, v, poly, count, tx, ty, tz, bx, by, bz, samples, share,
                                 layout.rings, layout.sectors, layout.cell_size,
                                 layout.polygon_step, layout.sample_floor, grid, split_cells,
                                 split_weights, extent, x0, y0, x1, y1, x2, y2)
