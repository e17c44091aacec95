"""Per-receiver visibility: hemisphere cells that saturate, and the deposits
that lay a far-field element's form factor into them (an exact polygon's are
in :mod:`.polygon_cells`, the layout that both take in :mod:`.layout`)."""
import functools
import math

import numpy as np

from .._numba import jit_serial

__all__ = ["cell_capacity", "cell_directions", "open_moment", "disc_cell", "diamond_angle",
           "deposit_direction", "deposit_disc", "spread_cell", "ring1_point", "image_axes",
           "frame_image_axes", "round_axes", "deposit_disc_axes", "spread_rings", "spread_point",
           "spread_layout",
           "one_ring_limit", "splat_point", "splat_cells", "add_splat", "lay_point",
           "sector_coordinate", "SPLAT_FROM", "SPREAD_POINTS", "SPREAD_REACH", "TINY_SHARE",
           "tiny_value"]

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
def open_moment(cov, row, capacity, directions):
    """The cosine-weighted moment of the open directions, in the receiver's
    cell frame (tangent, bitangent, normal): each cell's open fraction times its
    moment (``directions``, :func:`cell_directions`). ``(0, 0, 2/3)`` when
    nothing occludes, ``0`` when everything does; normalised, the bent normal."""
    lx = 0.0
    ly = 0.0
    lz = 0.0
    for c in range(capacity.shape[0]):
        open_share = 1.0 - (cov[row, c] / capacity[c] if cov[row, c] < capacity[c] else 1.0)
        lx += open_share * directions[c, 0]
        ly += open_share * directions[c, 1]
        lz += open_share * directions[c, 2]
    return lx, ly, lz


@jit_serial(inline=True)
def disc_cell(x, y, rings, sectors):
    """Cell index of the disc point (x, y) (ring by ``rho^2``, sector by
    :func:`diamond_angle`; a point outside the unit disc falls in the outer
    ring). Written with selects for the quadrant's branches, the same
    arithmetic: deposits land in random quadrants, and the mispredicted
    branches made a seven-point deposit cost about twice as much (97 against
    50 ns measured). The ring and sector are truncated to 32-bit integers,
    which AVX2 converts four at a time (to 64 bits it has no packed
    conversion, and a loop of these took 3.0 against 1.7 ns a point); every
    index is the same."""
    ring = min(np.int32((x * x + y * y) * rings), np.int32(rings - 1))
    sector = min(np.int32(sector_coordinate(x, y, sectors)), np.int32(sectors - 1))
    return ring * np.int32(sectors) + sector


@jit_serial(inline=True)
def sector_coordinate(x, y, sectors):
    """:func:`diamond_angle` of (x, y) times ``sectors / 4`` (its integer part
    the sector), with selects for the quadrant's branches (the same
    arithmetic, to the last bit)."""
    upper = y >= 0.0
    right = x >= 0.0
    # diamond_angle(x, y) = base + num / den in each quadrant
    base = (0.0 if right else 1.0) if upper else (2.0 if not right else 3.0)
    num = (y if right else -x) if upper else (-y if not right else x)
    den = (x + y if right else y - x) if upper else (-x - y if not right else x - y)
    frac = num / den
    frac = frac if den > 0.0 else 0.0
    return (base + frac) * (0.25 * sectors)


@jit_serial
def _disc_cells(x, y, rings, sectors, out):
    for i in range(x.shape[0]):
        out[i] = disc_cell(x[i], y[i], rings, sectors)


def _spread_pattern(rings_of_points):
    """Unit offsets and ring numbers of a spread deposit's points: the centre,
    then ring j (1 to ``rings_of_points``) of 6 j points at equal angles."""
    dx, dy, ring = [0.0], [0.0], [0.0]
    for j in range(1, rings_of_points + 1):
        for i in range(6 * j):
            a = 2.0 * math.pi * i / (6 * j)
            # exact values on the first ring, so that it is the 7-point pattern as it was
            c, s = ((1.0, 0.0), (0.5, 0.8660254037844386), (-0.5, 0.8660254037844386),
                    (-1.0, 0.0), (-0.5, -0.8660254037844386),
                    (0.5, -0.8660254037844386))[i] if j == 1 else (math.cos(a), math.sin(a))
            dx.append(c)
            dy.append(s)
            ring.append(float(j))
    return tuple(dx), tuple(dy), tuple(ring)


# A wide far-field element's cover is spread over its disc image (angular
# radius rho) by points on rings around the centre: ring j at j D along the
# image's axes (:func:`image_axes`: squeezed along the disc's radius by the
# receiver's cosine and, for a flat element, along its normal's projection by
# its foreshortening), D = SPREAD_REACH rho / (k + 1/2), so that k = 1 is a
# centre and six points at 0.47 rho. The reach was 0.9 for round images; with
# the images' shapes, 0.7 gave the lowest MAE at the default knob on every
# shared mesh and hard scene but one (fandisk, rocker-arm, bunny, assembly-60,
# nested shells, stacked plates, box of balls at 0.9 / 0.7 / 0.5: 0.00235 /
# 0.00227 / 0.00231, 0.00360 / 0.00350 / 0.00385, 0.00537 / 0.00531 / 0.00523,
# 0.0086 / 0.0079 / 0.0073, 0.0113 / 0.0105 / 0.0122, 0.0186 / 0.0170 / 0.0160,
# 0.0104 / 0.0092 / 0.0088): rho is a bound's radius, and an element's image
# is smaller (an equilateral triangle's equal-area disc is 0.64 of its
# circumradius); the images' own areas instead (min(R, sqrt(A / pi))) were
# worse on rocker-arm and the nested shells (0.0047, 0.0148). k grows with
# the image against the cells, so that no point carries more of the image
# than about a cell's worth: (4 x 12 cells: one ring up to rho = 0.384, past
# the widest a far node is at opening_eps 8, 1 / sqrt(0.9 * 8) = 0.373). An
# element narrower than 0.47 cell sizes goes into one cell.
SPREAD_RINGS_MAX = 4
_SPREAD_X, _SPREAD_Y, _SPREAD_RING = _spread_pattern(SPREAD_RINGS_MAX)
# the same as arrays for indexing by a variable: numba lays a tuple indexed so
# out on the stack at every use (a wide deposit cost about 400 ns, 10 a point)
_SPREAD_X_ARRAY = np.array(_SPREAD_X)
_SPREAD_Y_ARRAY = np.array(_SPREAD_Y)
_SPREAD_RING_ARRAY = np.array(_SPREAD_RING)
SPREAD_POINTS = 7   # the points of one ring (k = 1)
SPREAD_REACH = 0.7  # the outermost ring's radius over the element's, at most
_ONE_CELL = 0.47    # in cell sizes: the element goes whole into one cell
_SPREAD_SPACING = 0.9  # in cell sizes: the largest spacing of the points


# A deposit whose value is below this share of a cell's mean capacity
# (cell_size^2 / pi: 1e-3 at 4 x 12 cells) goes whole into the cell of its
# centre, however wide its image, far-field element or exact polygon: where
# the cells do not fill, where in them it lies changes nothing, and where they
# do, at most its value. The exact ones are mostly the receiver's neighbours,
# nearly in its tangent plane (on the bunny at eps 8, 56-58 % of the polygons
# cut into pieces have a form factor below 1e-4); the far ones, distant
# elements (README "Tiny deposits into one cell": the walk 16-27 % faster at
# eps 2, 9-10 % at eps 8, AO within 0.004 of laying them out, the MAE of the
# study's cases the same to 5e-5)
TINY_SHARE = 0.05


@jit_serial(inline=True)
def tiny_value(cell_size):
    """The value below which a deposit goes into one cell (see ``TINY_SHARE``)."""
    return TINY_SHARE * cell_size * cell_size / math.pi


@jit_serial(inline=True)
def one_ring_limit(cell_size):
    """The widest spread that one ring of points covers (k = 1)."""
    return 1.5 * _SPREAD_SPACING * cell_size / 0.9


@jit_serial(inline=True)
def spread_rings(spread, cell_size):
    """How many rings of points spread an element of this angular radius."""
    rho = min(spread, 1.0)
    k = int(math.ceil(0.9 * rho / (_SPREAD_SPACING * cell_size) - 0.5))
    return min(max(k, 1), SPREAD_RINGS_MAX)


# the first ring alone (k = 1: the common case), a short table that loops unroll
_RING1_X = _SPREAD_X[:SPREAD_POINTS]
_RING1_Y = _SPREAD_Y[:SPREAD_POINTS]


@jit_serial(inline=True)
def round_axes(x, y):
    """:func:`image_axes` of a round element (no normal): across the radius
    as it is, along it squeezed by ``cos(theta) = sqrt(1 - x^2 - y^2)``."""
    r2 = x * x + y * y
    rr = math.sqrt(r2)
    c = math.sqrt(max(1.0 - r2, 0.0))
    ex = x / rr if rr > 0.0 else 1.0
    ey = y / rr if rr > 0.0 else 0.0
    return -ey, ex, c * ex, c * ey


@jit_serial(inline=True)
def image_axes(x, y, nx, ny, nz, flat):
    """The axes on the Nusselt disc of an element's image, per unit of its
    angular radius: the deposit's points lie at ``(x, y) + r (X a1 + Y a2)``
    for a pattern point (X, Y) at radius r.

    (x, y) is the disc point of the element's direction u, (nx, ny, nz) its
    unit normal in the receiver's frame (tangent, bitangent, normal) and
    ``flat`` in [0, 1] how flat it is. The disc is an orthographic projection:
    a round image there is squeezed along the radius by ``cos(theta) =
    sqrt(1 - x^2 - y^2)`` (the receiver's cosine of u), so near the rim it is
    a thin arc, not a disc spilling into the rings inside it. A flat element
    is foreshortened by ``|u . n|`` along its normal's projection onto the view
    (a plate seen edge-on is a line): its image's axis there is scaled by
    ``1 - flat (1 - |u . n|)``. Returns ``(a1x, a1y, a2x, a2y)``.
    """
    r2 = x * x + y * y
    c = math.sqrt(max(1.0 - r2, 0.0))
    # the normal against the view's azimuthal and polar unit tangents at u,
    # both times |(x, y)|; normalised with one root and one division
    ap = x * ny - y * nx
    bp = c * (x * nx + y * ny) - r2 * nz
    q = r2 * (ap * ap + bp * bp)
    ok = q > 1e-30
    inv = 1.0 / math.sqrt(q) if ok else 0.0
    g = 1.0 - flat * (1.0 - abs(x * nx + y * ny + c * nz))
    # X across the normal's projection, Y along it (foreshortened); then
    # (azimuth, polar) -> disc: azimuth as it is, polar squeezed by c. Seen
    # face-on or at the zenith the image is taken round
    a1x = (bp * y + c * ap * x) * inv if ok else 1.0
    a1y = (c * ap * y - bp * x) * inv if ok else 0.0
    a2x = g * (c * bp * x - ap * y) * inv if ok else 0.0
    a2y = g * (ap * x + c * bp * y) * inv if ok else 1.0
    return a1x, a1y, a2x, a2y


@jit_serial(inline=True)
def frame_image_axes(x, y, nx, ny, nz, flat, tx, ty, tz, bx, by, bz):
    """:func:`image_axes` of an element of unit normal n given in world space,
    taken into the receiver's frame: tangent t, bitangent b and their cross
    product (a given tangent need not be quite orthogonal to the normal)."""
    qx = ty * bz - tz * by
    qy = tz * bx - tx * bz
    qz = tx * by - ty * bx
    return image_axes(x, y, nx * tx + ny * ty + nz * tz, nx * bx + ny * by + nz * bz,
                      nx * qx + ny * qy + nz * qz, flat)


@jit_serial(inline=True)
def ring1_point(x, y, step, k, a1x, a1y, a2x, a2y):
    """Point ``k`` (``k < 7``) of one ring of a spread deposit centred at disc
    point (x, y) with ring spacing ``step`` along the image's axes (the points
    of :func:`spread_cell` with k = 1, without their cells)."""
    ox = step * _RING1_X[k]
    oy = step * _RING1_Y[k]
    return x + ox * a1x + oy * a2x, y + ox * a1y + oy * a2y


@jit_serial(inline=True)
def spread_point(x, y, step, k, a1x, a1y, a2x, a2y):
    """Point ``k`` of a spread deposit centred at disc point (x, y) with ring
    spacing ``step`` along the image's axes (:func:`image_axes`)."""
    r = step * _SPREAD_RING_ARRAY[k]
    ox = r * _SPREAD_X_ARRAY[k]
    oy = r * _SPREAD_Y_ARRAY[k]
    return x + ox * a1x + oy * a2x, y + ox * a1y + oy * a2y


@jit_serial(inline=True)
def spread_cell(x, y, step, k, a1x, a1y, a2x, a2y, rings, sectors):
    """The cell of :func:`spread_point` ``k``. A point beyond the disc's rim
    needs no pulling back: the diamond angle does not change with scale, and
    the ring is clamped to the outermost."""
    px, py = spread_point(x, y, step, k, a1x, a1y, a2x, a2y)
    return disc_cell(px, py, rings, sectors)


@jit_serial(inline=True)
def spread_layout(spread, cell_size):
    """The points of a wide deposit (``spread`` past one ring) and their ring
    spacing, as :func:`deposit_disc_axes` lays them."""
    k = spread_rings(spread, cell_size)
    return 1 + 3 * k * (k + 1), SPREAD_REACH * min(spread, 1.0) / (k + 0.5)


# Where a receiver's cells fill, far-field deposits laid as points alias: a
# node's image at eps 8 is about a cell wide, so one cell gets more than its
# capacity (the excess is lost) and the one beside it less. rocker-arm at 8 x
# 24 cells: its far field's plain sum within 0.0001 of eps 64's, its cells
# 0.0033 lighter, 0.021 at the receivers whose reference is below 0.5. A point
# laid as a box one cell wide (bilinearly, over the cell it falls in and the
# neighbours nearest it in ring and sector) does not; where the cells stay
# part empty it blurs gaps that are real (the bunny's bumps at 4 x 12: MAE
# 0.0038 -> 0.0046), so the walk splats only for a receiver whose plain sum
# (its occlusion before the cells) reaches SPLAT_FROM. MAE at eps 8 with 6 x
# 12 cells, splatting from 0 / 0.3 / 0.5 / 0.6 / never: rocker-arm 0.00281 /
# 0.00251 / 0.00239 / 0.00244 / 0.00330, the bunny 0.00399 / 0.00341 /
# 0.00321 / 0.00318 / 0.00318, the nested shells 0.00646 / 0.00649 / 0.00654
# / 0.00658 / 0.01178, the box of balls 0.00702 / 0.00701 / 0.00693 / 0.00692
# / 0.00482 (README "The cells' resolution against the deposits' aliasing").
# With several parts at 8 x 24 cells the nested shells were 0.0179 without,
# 0.0103 with (the box of balls 0.0028 / 0.0035, assembly-60 0.0024 / 0.0026:
# their gaps are real, and no threshold of the plain sum from 0.5 to 2 told
# the two apart); several parts keep 4 x 12 cells and no splats
# (kernels.layout)
SPLAT_FROM = 0.5


@jit_serial(inline=True)
def splat_cells(x, y, rings, sectors):
    """The cells and shares of a splat at disc point (x, y) (:func:`splat_point`):
    the point's cell, its sector neighbour, its ring neighbour and the cell
    diagonal to it, and the ring and sector fractions ``a``, ``b`` that go to
    the neighbours (shares ``(1-a)(1-b)``, ``(1-a) b``, ``a (1-b)``, ``a b``).
    Written with selects (the sector by :func:`sector_coordinate`, as
    :func:`disc_cell`'s), so that a loop of these runs as SIMD code and the
    scattered additions follow in a loop of their own."""
    u = (x * x + y * y) * rings
    ring = min(np.int32(u), np.int32(rings - 1))
    fu = min(u - ring, 1.0) - 0.5
    ring2 = ring + np.int32(1) if fu > 0.0 else ring - np.int32(1)
    a = abs(fu) if (ring2 >= 0) & (ring2 < rings) else 0.0
    ring2 = ring2 if a != 0.0 else ring
    s = sector_coordinate(x, y, sectors)
    sector = min(np.int32(s), np.int32(sectors - 1))
    fs = min(s - sector, 1.0) - 0.5
    b = abs(fs)
    sector2 = sector + np.int32(1) if fs > 0.0 else sector - np.int32(1)
    sector2 = sector2 - np.int32(sectors) if sector2 >= sectors else (
        sector2 + np.int32(sectors) if sector2 < 0 else sector2)
    own = ring * np.int32(sectors)
    other = ring2 * np.int32(sectors)
    return own + sector, own + sector2, other + sector, other + sector2, a, b


@jit_serial(inline=True)
def splat_point(cov, row, x, y, value, rings, sectors):
    """Add ``value`` at disc point (x, y) to ``cov[row]`` as a box one cell wide
    in ring (``rho^2 rings``) and sector (diamond angle) coordinates: the cell
    of the point and, by how far the point lies from that cell's middle, the
    next ring and sector towards it (none past the innermost or outermost
    ring; sectors wrap). The four shares add up to ``value``."""
    c0, c1, c2, c3, a, b = splat_cells(x, y, rings, sectors)
    add_splat(cov, row, c0, c1, c2, c3, a, b, value)


@jit_serial(inline=True)
def add_splat(cov, row, c0, c1, c2, c3, a, b, value):
    """The four additions of a splat whose cells and fractions
    :func:`splat_cells` found."""
    cov[row, c0] += value * (1.0 - a) * (1.0 - b)
    cov[row, c1] += value * (1.0 - a) * b
    cov[row, c2] += value * a * (1.0 - b)
    cov[row, c3] += value * a * b


@jit_serial(inline=True)
def lay_point(cov, row, x, y, value, rings, sectors, splat):
    """``value`` at disc point (x, y) into its cell, or splat (:func:`splat_point`)."""
    if splat:
        splat_point(cov, row, x, y, value, rings, sectors)
    else:
        cov[row, disc_cell(x, y, rings, sectors)] += value


@jit_serial
def deposit_disc_axes(cov, row, value, x, y, spread, a1x, a1y, a2x, a2y, rings, sectors,
                      cell_size, splat=False):
    """Add ``value`` of form factor at disc point (x, y) to ``cov[row]``, spread
    over the image of an element of angular radius ``spread`` along the axes
    ``a1``, ``a2`` (:func:`image_axes`) when that is wide against the cells
    (see above); every point takes an equal share."""
    if spread <= _ONE_CELL * cell_size or value <= tiny_value(cell_size):
        lay_point(cov, row, x, y, value, rings, sectors, splat)
        return
    points, step = spread_layout(spread, cell_size)
    share = value / points
    for p in range(points):
        px, py = spread_point(x, y, step, p, a1x, a1y, a2x, a2y)
        lay_point(cov, row, px, py, share, rings, sectors, splat)


@jit_serial
def deposit_disc(cov, row, value, x, y, spread, rings, sectors, cell_size):
    """:func:`deposit_disc_axes` of a round element (:func:`round_axes`)."""
    a1x, a1y, a2x, a2y = round_axes(x, y)
    deposit_disc_axes(cov, row, value, x, y, spread, a1x, a1y, a2x, a2y, rings, sectors,
                      cell_size)


@jit_serial
def deposit_direction(cov, row, value, dx, dy, dz, spread, tx, ty, tz, bx, by, bz, layout,
                      nx=0.0, ny=0.0, nz=0.0, flat=0.0, splat=False):
    """:func:`deposit_disc_axes` of unit direction d, projected onto the
    receiver's Nusselt disc by its tangent frame (t, b), for an element of
    unit normal n (world space) and flatness ``flat`` (0: round)."""
    x = dx * tx + dy * ty + dz * tz
    y = dx * bx + dy * by + dz * bz
    a1x, a1y, a2x, a2y = frame_image_axes(x, y, nx, ny, nz, flat, tx, ty, tz, bx, by, bz)
    deposit_disc_axes(cov, row, value, x, y, spread, a1x, a1y, a2x, a2y, layout.rings,
                      layout.sectors, layout.cell_size, splat)
