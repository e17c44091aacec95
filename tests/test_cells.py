"""Hemisphere cells of any layout: deposits sized to the cells, and the exact
method converging to the rays as the cells get finer."""
import math

import numpy as np
import pytest

import objao
from objao.errors import InvalidOptionError
from objao.kernels import (cell_layout, deposit_disc, deposit_polygon, image_axes, round_axes,
                           triangle_form_factor)
from objao.kernels.cells import _disc_cells
from objao.kernels.polygon_cells import (GRID_SCRATCH, _MAX_SPLIT, _under_samples,
                                         split_scratch_size)
from objao.kernels.form_factors import clip_triangle_to_hemisphere
from objao.procedural import stacked_plates

from conftest import shared_mesh


def _polygon_cover(layout, corners):
    """The cells' cover of one exact polygon (above the receiver at the origin,
    normal +z, frame x, y) deposited with its exact form factor."""
    tri = np.asarray(corners, dtype=np.float64)
    poly = np.empty((4, 3))
    value, _ = triangle_form_factor(tri, 0.0, 0.0, 1.0, poly, True)  # either winding
    n = split_scratch_size(layout.rings, layout.sectors)
    cov = np.zeros((1, layout.rings * layout.sectors))
    deposit_polygon(cov, 0, value, tri, 3, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, layout,
                    np.empty(GRID_SCRATCH), np.empty(n, dtype=np.int64),
                    np.empty(n))
    return value, cov[0]


@pytest.mark.parametrize("layout", [(4, 12), (8, 24), (12, 36)])
def test_a_large_polygon_fills_its_cells_without_overfilling_them(layout):
    # a triangle overhead covering most of the hemisphere: the cells wholly
    # behind it are full, and a deposit sized to the cells puts about their
    # capacity in each (the old pieces, sized for 4 x 12, put a whole piece into
    # one small cell: 2-3 capacities, which saturation then threw away)
    cells = cell_layout(*layout)
    value, cov = _polygon_cover(cells, [[-4.0, -3.0, 1.0], [4.0, -3.0, 1.0], [0.0, 5.0, 1.0]])
    assert cov.sum() == pytest.approx(value, rel=1e-12)  # every bit of the value laid in
    # the zenith cells lie well inside the triangle's image
    inner = cells.capacity[:cells.sectors]
    fill = cov[:cells.sectors] / inner
    # 16 samples per cell: a cell wholly inside gets exactly its share (1), up to
    # the normalisation over the cells the edge cuts (the value over the hits)
    assert np.all(np.abs(fill - 1.0) < 0.1)
    assert (cov / cells.capacity).max() < 1.15


@pytest.mark.parametrize("layout", [(4, 12), (8, 24), (12, 36)])
def test_a_mid_sized_polygon_is_cut_to_the_cells(layout):
    # an image a few cells across goes into pieces of at most 0.3 cell sizes,
    # so that no cell gets more than about its share of the polygon
    cells = cell_layout(*layout)
    h = cells.cell_size
    c = np.array([0.45, 0.1, 0.8])
    c /= np.linalg.norm(c)
    u = np.cross(c, [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    w = np.cross(c, u)
    size = 1.5 * h  # the image's extent, in disc units
    tri = np.array([c + size * (math.cos(a) * u + math.sin(a) * w)
                    for a in (0.0, 2.1, 4.2)])
    value, cov = _polygon_cover(cells, tri)
    assert cov.sum() == pytest.approx(value, rel=1e-12)
    assert np.count_nonzero(cov) >= 3  # spread, not dumped into one cell
    assert (cov / cells.capacity).max() <= 1.2


def _split_reference(layout, value, poly, m, strips=True):
    """The cut of a polygon into ``m x m`` pieces per fan triangle (or, for a
    triangle whose image is at most one piece wide, ``(3 m + 1) // 2`` strips
    across its length), written plainly: each piece's image weighted by its area on the
    disc, laid into the cell of its centroid (what deposit_polygon does between
    its one-cell and cone cases)."""
    def disc(p):
        p = np.asarray(p, dtype=np.float64)
        return p[:2] / np.linalg.norm(p)  # frame t = x, b = y

    cov = np.zeros(layout.rings * layout.sectors)
    pieces = []
    image = [disc(p) for p in poly]
    sides = [np.linalg.norm(image[(k + 1) % 3] - image[(k + 2) % 3]) for k in range(3)]
    d1, d2 = image[1] - image[0], image[2] - image[0]
    if strips and len(poly) == 3 and abs(d1[0] * d2[1] - d1[1] * d2[0]) <= (
            layout.polygon_step * layout.cell_size * max(sides)):
        # a thin triangle: m strips across its length from the corner
        # opposite its shortest side, each strip two pieces
        k0 = int(np.argmin(sides))
        a, b, c = poly[k0], poly[(k0 + 1) % 3], poly[(k0 + 2) % 3]
        m = (3 * m + 1) // 2  # 1.5 strips per piece of the m x m cut
        line = [(disc(a + (k / m) * (b - a)), disc(a + (k / m) * (c - a)))
                for k in range(1, m + 1)]
        pieces.append((disc(a), line[0][0], line[0][1]))
        for (p, q), (p2, q2) in zip(line[:-1], line[1:]):
            pieces += [(p, p2, q2), (p, q2, q)]
    for f in range(1, len(poly) - 1) if not pieces else ():
        a, u, v = poly[0], poly[f] - poly[0], poly[f + 1] - poly[0]
        grid = {(i, j): disc(a + (i / m) * u + (j / m) * v)
                for i in range(m + 1) for j in range(m + 1 - i)}
        for i in range(m):
            for j in range(m - i):
                pieces.append((grid[i, j], grid[i + 1, j], grid[i, j + 1]))
                if j < m - i - 1:
                    pieces.append((grid[i + 1, j], grid[i + 1, j + 1], grid[i, j + 1]))
    areas = [0.5 * abs((p1[0] - p0[0]) * (p2[1] - p0[1]) - (p2[0] - p0[0]) * (p1[1] - p0[1]))
             for p0, p1, p2 in pieces]
    out = np.empty(1, dtype=np.int64)
    for (p0, p1, p2), w in zip(pieces, areas):
        c = (p0 + p1 + p2) / 3.0
        _disc_cells(c[:1], c[1:], layout.rings, layout.sectors, out)
        cov[out[0]] += value * w / sum(areas)
    return cov


@pytest.mark.parametrize("layout", [(4, 12), (8, 24)])
def test_a_cut_polygon_matches_the_plain_cut(layout):
    # mid-sized images (one to 2.3 cell sizes across): the kernel's cut, from
    # its tables of grid points and pieces, against the plain one, for
    # triangles and for quadrilaterals clipped at the horizon
    cells = cell_layout(*layout)
    h = cells.cell_size
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(60):
        c = rng.normal(size=3)
        c[2] = abs(c[2]) + 0.3
        c /= np.linalg.norm(c)
        u = np.cross(c, [0.0, 0.0, 1.0])
        u /= np.linalg.norm(u)
        w = np.cross(c, u)
        size = rng.uniform(0.6, 1.2) * h
        tri = np.array([c + size * (math.cos(a) * u + math.sin(a) * w)
                        for a in rng.uniform(0, 2 * math.pi, 3)])
        poly = np.empty((4, 3))
        count = clip_triangle_to_hemisphere(tri.copy(), 0.0, 0.0, 1.0, poly)
        if count < 3:
            continue
        disc = poly[:count, :2] / np.linalg.norm(poly[:count], axis=1)[:, None]
        extent = (disc.max(axis=0) - disc.min(axis=0)).max()
        if not cells.one_cell_polygon * h < extent <= 2.35 * h:
            continue  # the one-cell and cone cases are not the cut
        m = min(int(math.ceil(extent / (cells.polygon_step * h))), _MAX_SPLIT)
        n = split_scratch_size(cells.rings, cells.sectors)
        cov = np.zeros((1, cells.rings * cells.sectors))
        deposit_polygon(cov, 0, 0.1, poly, count, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, cells,
                        np.empty(GRID_SCRATCH),
                        np.empty(n, dtype=np.int64), np.empty(n))
        np.testing.assert_allclose(cov[0], _split_reference(cells, 0.1, poly[:count], m),
                                   rtol=1e-12, atol=1e-15)
        checked += 1
    assert checked >= 20


def test_a_thin_triangle_is_cut_into_strips_no_worse_than_the_grid():
    # slivers one to three cell sizes long, 0.02 to 0.3 wide: the kernel
    # against the plain strips (rounding), and both cuts against a fine plain
    # cut (40 x 40): the strips' cover is on average at least as close to it
    # as the m x m grid's (measured: L1 0.0138 against 0.0165 of a value of
    # 0.1, with 9.2 pieces against 10.9)
    cells = cell_layout(4, 12)
    h = cells.cell_size
    n = split_scratch_size(cells.rings, cells.sectors)
    rng = np.random.default_rng(5)
    strip_error, grid_error = [], []
    for _ in range(200):
        c = rng.normal(size=3)
        c[2] = abs(c[2]) + 0.3
        c /= np.linalg.norm(c)
        u = np.cross(c, rng.normal(size=3))
        u /= np.linalg.norm(u)
        w = np.cross(c, u)
        length, width = rng.uniform(1.0, 3.0) * h, rng.uniform(0.02, 0.3) * h
        tri = np.array([c - 0.5 * length * u, c + 0.5 * length * u + width * w,
                        c + 0.5 * length * u - width * rng.uniform(0, 1) * w])
        poly = np.empty((4, 3))
        if clip_triangle_to_hemisphere(tri.copy(), 0.0, 0.0, 1.0, poly) != 3:
            continue
        disc = poly[:3, :2] / np.linalg.norm(poly[:3], axis=1)[:, None]
        extent = (disc.max(axis=0) - disc.min(axis=0)).max()
        if not cells.one_cell_polygon * h < extent <= 2.35 * h:
            continue
        m = min(int(math.ceil(extent / (cells.polygon_step * h))), _MAX_SPLIT)
        cov = np.zeros((1, cells.rings * cells.sectors))
        deposit_polygon(cov, 0, 0.1, poly, 3, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, cells,
                        np.empty(GRID_SCRATCH),
                        np.empty(n, dtype=np.int64), np.empty(n))
        strips = _split_reference(cells, 0.1, poly[:3], m)
        np.testing.assert_allclose(cov[0], strips, rtol=1e-12, atol=1e-15)
        grid = _split_reference(cells, 0.1, poly[:3], m, strips=False)
        fine = _split_reference(cells, 0.1, poly[:3], 40, strips=False)
        strip_error.append(np.abs(strips - fine).sum())
        grid_error.append(np.abs(grid - fine).sum())
    assert len(strip_error) >= 60
    # the strips are a cut of their own (most slivers land in other cells' shares)
    assert np.mean(np.array(strip_error) != np.array(grid_error)) > 0.5
    assert np.mean(strip_error) <= np.mean(grid_error)


def _inside_cone(poly, d):
    """Whether unit direction d lies inside the cone of a convex polygon
    (corners relative to its apex), on the inner side of every edge's plane."""
    sides = [np.dot(np.cross(poly[i], poly[(i + 1) % len(poly)]), d) for i in range(len(poly))]
    return all(s >= 0 for s in sides) or all(s <= 0 for s in sides)


def test_a_polygon_under_the_cone_samples_holds_none_of_them():
    # _under_samples lets a wide polygon along the horizon skip the cone
    # deposit's sample test: it must say so only where no sample lies inside
    # the polygon (brute force over all 192), and say it for most slivers
    cells = cell_layout(4, 12)
    dirs = cells.samples.T
    rng = np.random.default_rng(7)
    said = slivers = 0
    for k in range(400):
        low = k % 2 == 0  # half slivers hugging the horizon, half anywhere
        tri = rng.normal(size=(3, 3))
        tri[:, 2] = rng.uniform(-0.05, 0.2, 3) if low else rng.uniform(-0.5, 1.0, 3)
        tri[:, :2] *= rng.uniform(0.5, 3.0)
        poly = np.empty((4, 3))
        count = clip_triangle_to_hemisphere(tri.copy(), 0.0, 0.0, 1.0, poly)
        if count < 3:
            continue
        under = _under_samples(poly, count, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, cells.sample_floor)
        if under:
            said += 1
            assert not any(_inside_cone(poly[:count], d) for d in dirs)
        unit = poly[:count] / np.linalg.norm(poly[:count], axis=1)[:, None]
        if low and unit[:, 2].max() < 0.2:
            slivers += 1
    assert slivers >= 50 and said >= 0.5 * slivers


def _plain_cone_deposit(layout, value, poly, frame):
    """The cone deposit by its definition: every sample direction of every
    cell tested against the polygon's cone (in the receiver's frame), each
    cell weighted by its hits times its sector's width, the weights scaled
    to ``value``; None where no sample hits."""
    t, b, n = frame
    local = np.stack([poly @ t, poly @ b, poly @ n], axis=1)
    per_cell = layout.samples.shape[1] // (layout.rings * layout.sectors)
    hits = np.array([_inside_cone(local, d) for d in layout.samples.T], dtype=float)
    weights = hits.reshape(-1, per_cell).sum(axis=1) * np.tile(layout.sector_share,
                                                               layout.rings)
    if weights.sum() <= 0:
        return None
    return weights * (value / weights.sum())


@pytest.mark.parametrize("layout", [(4, 12), (6, 12), (8, 24)])
def test_the_cone_deposit_lays_what_each_sample_test_gives(layout):
    # the cone deposit (its samples' tests in one branch-free loop, the hits
    # summed per cell in place) against its definition, for polygons anywhere
    # (over the zenith, across the first sector, along the horizon, quads
    # from the clip) in tilted frames
    from objao.kernels.polygon_cells import _cone_deposit
    cells = cell_layout(*layout)
    ncells = cells.rings * cells.sectors
    rng = np.random.default_rng(11)
    hit = empty = 0
    for k in range(300):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        t = np.cross(n, rng.normal(size=3))
        t /= np.linalg.norm(t)
        b = np.cross(n, t)
        tri = rng.normal(size=(3, 3)) * rng.uniform(0.2, 3.0)
        tri += n * rng.uniform(-0.3, 1.0)
        poly = np.empty((4, 3))
        count = clip_triangle_to_hemisphere(tri.copy(), *n, poly)
        if count < 3:
            continue
        cov = np.zeros((1, ncells))
        scratch = np.empty(split_scratch_size(cells.rings, cells.sectors))
        ok = _cone_deposit(cov, 0, 0.3, poly, count, *t, *b, cells, scratch)
        want = _plain_cone_deposit(cells, 0.3, poly[:count], (t, b, n))
        assert ok == (want is not None)
        if want is None:
            empty += 1
            assert not cov.any()
        else:
            hit += 1
            np.testing.assert_allclose(cov[0], want, rtol=1e-12, atol=1e-15)
    assert hit > 150 and empty > 5


def _image_cells(layout, x, y, spread, axes, samples=4000):
    """Cells of a dense sampling of the elliptic image ``(x, y) + r (X a1 + Y a2)``, r <= spread."""
    rng = np.random.default_rng(0)
    r = spread * np.sqrt(rng.random(samples))
    phi = rng.random(samples) * 2 * math.pi
    a1x, a1y, a2x, a2y = axes
    px = x + r * (np.cos(phi) * a1x + np.sin(phi) * a2x)
    py = y + r * (np.cos(phi) * a1y + np.sin(phi) * a2y)
    out = np.empty(samples, dtype=np.int64)
    _disc_cells(px, py, layout.rings, layout.sectors, out)
    return set(out.tolist())


@pytest.mark.parametrize("layout", [(4, 12), (8, 24), (12, 36)])
def test_a_spread_far_field_deposit_follows_the_cells(layout):
    cells = cell_layout(*layout)
    spread = 0.35
    x, y = 0.3, 0.2
    cov = np.zeros((1, cells.rings * cells.sectors))
    # a round image of angular radius 0.35 at disc point (0.3, 0.2), its value
    # its area share of the disc: the squeezed ellipse's, pi 0.35^2 cos / pi
    value = spread * spread * math.sqrt(1.0 - x * x - y * y)
    deposit_disc(cov, 0, value, x, y, spread, cells.rings, cells.sectors, cells.cell_size)
    assert cov.sum() == pytest.approx(value, rel=1e-12)
    # the points are spaced at most 0.87 cell sizes: finer cells get more of
    # them, so the cover spreads over about as many cells as the image's area
    # holds (the points reach 0.7 of its radius), and never outside the image
    image = _image_cells(cells, x, y, spread, round_axes(x, y))
    covered = set(np.flatnonzero(cov[0]).tolist())
    assert covered <= image
    assert len(covered) >= 0.3 * value * cells.rings * cells.sectors
    # the points cover about half the image's area (0.7^2), so a cell in it
    # holds about twice its share, more where a point more falls in it: no
    # cell takes much of the whole image
    assert (cov[0] / cells.capacity).max() < 4.0


def test_a_round_image_near_the_rim_stays_in_the_outer_ring():
    # near the horizon (disc radius 0.97, cos 0.24) a round image of angular
    # radius 0.3 is a thin arc on the disc: 0.07 deep, not 0.3 (the ring inside
    # the outer one ends at sqrt(3 / 4) = 0.866)
    cells = cell_layout(4, 12)
    cov = np.zeros((1, 48))
    x, y = 0.97 * math.cos(0.4), 0.97 * math.sin(0.4)
    deposit_disc(cov, 0, 1.0, x, y, 0.3, cells.rings, cells.sectors, cells.cell_size)
    assert cov[0, 36:].sum() == pytest.approx(1.0, rel=1e-12)
    assert np.count_nonzero(cov[0]) >= 2  # spread along the rim, across sectors


def _local_frame(u):
    """A receiver frame (tangent, bitangent, normal) = identity, and unit u."""
    return np.asarray(u, dtype=np.float64) / np.linalg.norm(u)


def _ellipse_radius(points, x, y, axes):
    """|M^-1 (p - centre)| for image points p, M = [a1 a2]: 1 on the ellipse."""
    a1x, a1y, a2x, a2y = axes
    m = np.array([[a1x, a2x], [a1y, a2y]])
    q = np.linalg.solve(m, (points - [x, y]).T)
    return np.linalg.norm(q, axis=0)


@pytest.mark.parametrize("u, n", [((0.3, 0.2, 0.9), (0.0, 0.0, -1.0)),
                                  ((0.8, -0.1, 0.25), (-0.6, 0.3, -0.4)),
                                  ((-0.2, 0.7, 0.5), (0.1, -0.9, 0.2))])
def test_image_axes_are_the_projected_image_of_a_small_flat_disc(u, n):
    # brute force: the rim of a flat disc of radius rho (normal n) at unit
    # distance along u, each rim point's direction projected onto the Nusselt
    # disc; image_axes must give that ellipse to first order in rho
    u = _local_frame(u)
    n = np.asarray(n, dtype=np.float64) / np.linalg.norm(n)
    rho = 1e-4
    s1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    s1 /= np.linalg.norm(s1)
    s2 = np.cross(n, s1)
    phi = np.linspace(0, 2 * math.pi, 64, endpoint=False)
    rim = u + rho * (np.cos(phi)[:, None] * s1 + np.sin(phi)[:, None] * s2)
    rim /= np.linalg.norm(rim, axis=1)[:, None]
    axes = np.array(image_axes(u[0], u[1], n[0], n[1], n[2], 1.0)) * rho
    r = _ellipse_radius(rim[:, :2], u[0], u[1], axes)
    np.testing.assert_allclose(r, 1.0, atol=1e-3)  # O(rho) = 1e-4, with margin


@pytest.mark.parametrize("u", [(0.3, 0.2, 0.9), (0.8, -0.1, 0.25), (0.0, 0.0, 1.0)])
def test_round_image_axes_are_the_projected_image_of_a_small_cap(u):
    # a spherical cap of angular radius rho around u: its rim's directions on the disc
    u = _local_frame(u)
    rho = 1e-4
    w1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    w1 /= np.linalg.norm(w1)
    w2 = np.cross(u, w1)
    phi = np.linspace(0, 2 * math.pi, 64, endpoint=False)
    rim = u * math.cos(rho) + math.sin(rho) * (np.cos(phi)[:, None] * w1
                                               + np.sin(phi)[:, None] * w2)
    for axes in (round_axes(u[0], u[1]), image_axes(u[0], u[1], 0.3, -0.5, 0.8, 0.0)):
        r = _ellipse_radius(rim[:, :2], u[0], u[1], np.array(axes) * rho)
        np.testing.assert_allclose(r, 1.0, atol=1e-3)


def _exact_cells_mae(v, f, reference, receivers, layouts):
    from objao.geometry import closed_triangle_mask, vertex_tangents
    from objao.raytrace import clamped_offsets
    from objao.solver import VIS_CELLS, exact_occlusion_sum, exact_winding_numbers, inside_factor

    n = objao.vertex_normals(v, f)
    t = vertex_tangents(v, f, n)
    off = clamped_offsets(v[f], v, n, 1e-4 * np.linalg.norm(np.ptp(v, axis=0)))
    p = v[receivers] + off[receivers, None] * n[receivers]
    inside = inside_factor(exact_winding_numbers(v[f][closed_triangle_mask(v, f)], p))
    out = {}
    for rings, sectors in layouts:
        cover = exact_occlusion_sum(v[f], p, n[receivers], visibility=VIS_CELLS, rings=rings,
                                    sectors=sectors, tangents=t[receivers])
        err = np.clip((1.0 - cover) * inside, 0.0, 1.0) - reference
        out[rings, sectors] = (float(np.abs(err).mean()), float(err.mean()))
    return out


LAYOUTS = [(4, 12), (8, 24), (12, 36)]


def test_exact_cells_converge_on_a_closed_mesh():
    # fandisk, 1200 receivers against the shared 2 x 2048-ray reference:
    # measured MAE 0.00173 / 0.00128 / 0.00068 (bias -0.0006 / +0.0008 /
    # +0.0003), the coarse pieces up to 8 x 24 and the fine ones at 12 x 36
    # (kernels.polygon_cells.FINE_FROM_CELLS; fine pieces at 8 x 24: 0.0007);
    # the deposits sized for 4 x 12 gave 0.0017 / 0.0055 / 0.0100 (+0.0099)
    path, ref = shared_mesh("fandisk.obj")
    m = objao.load_mesh(path)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    pick = np.sort(np.random.default_rng(0).choice(len(v), 1200, replace=False))
    err = _exact_cells_mae(v, f, np.load(ref)[pick], pick, LAYOUTS)
    assert err[8, 24][0] < 0.85 * err[4, 12][0]
    assert err[12, 36][0] < 0.7 * err[8, 24][0]
    assert err[12, 36][0] < 0.0012 and abs(err[12, 36][1]) < 0.0008


def test_exact_cells_converge_on_stacked_plates():
    # plates stacked closely: every receiver between two plates sees layers
    # behind layers; 400 receivers against 2048 stratified rays (noise about
    # 0.006 per receiver, 0.0003 in the mean). Measured MAE 4x12 / 8x24 /
    # 12x36: 0.0149 / 0.0066 / 0.0029; the deposits sized for 4 x 12 gave
    # 0.0149 / 0.0130 / 0.0237 (bias +0.0229: too little occlusion)
    v, f = stacked_plates()
    pick = np.sort(np.random.default_rng(1).choice(len(v), 400, replace=False))
    ref = objao.ambient_occlusion(v, f, method="raytrace", rays=2048, seed=5)[pick]
    err = _exact_cells_mae(v, f, ref, pick, LAYOUTS)
    assert err[8, 24][0] < 0.6 * err[4, 12][0]
    assert err[12, 36][0] < 0.8 * err[8, 24][0]
    assert err[12, 36][0] < 0.005 and abs(err[12, 36][1]) < 0.003


def test_cell_layout_is_an_option_everywhere():
    mesh = objao.load_mesh(objao.bundled_file("knight.off"))
    coarse = objao.ambient_occlusion(mesh)
    fine = objao.ambient_occlusion(mesh, cell_layout=(8, 24))
    assert fine.shape == coarse.shape and np.isfinite(fine).all()
    assert 0 < np.abs(fine - coarse).mean() < 0.02  # the same AO, counted in other cells
    solver = objao.HierarchicalAO(mesh.vertices, mesh.faces, cell_layout=(8, 24))
    assert np.array_equal(solver.solve(), fine)
    ao, bent = objao.ambient_occlusion(mesh, cell_layout=(6, 18), bent_normals=True)
    np.testing.assert_allclose(np.linalg.norm(bent, axis=1), 1.0, atol=1e-5)
    exact = objao.ambient_occlusion(mesh, method="exact", visibility="cells",
                                    cell_layout=(8, 24))
    assert np.abs(exact - fine).mean() < 0.01
    scene = objao.Scene(cell_layout=(8, 24))
    obj = scene.add(mesh)
    np.testing.assert_allclose(scene.solve()[obj], fine, atol=2e-6)  # float32 covers
    for bad in ((0, 12), (4, 3), (4,), "4x12", (4.5, 12)):
        with pytest.raises(InvalidOptionError, match="cell_layout"):
            objao.ambient_occlusion(mesh, cell_layout=bad)


def _plain_disc_cell(x, y, rings, sectors):
    """The cell of a disc point from its definition: ring by rho^2, sector by
    the diamond angle (base quadrant plus num / den), in plain Python."""
    ring = min(int((x * x + y * y) * rings), rings - 1)
    if y >= 0:
        base, num, den = (0.0, y, x + y) if x >= 0 else (1.0, -x, y - x)
    else:
        base, num, den = (2.0, -y, -x - y) if x < 0 else (3.0, x, x - y)
    frac = num / den if den > 0 else 0.0
    return ring * sectors + min(int((base + frac) * 0.25 * sectors), sectors - 1)


@pytest.mark.parametrize("layout", [(4, 12), (8, 24), (5, 7)])
def test_disc_cells_follow_the_definition(layout):
    # the kernel truncates to 32-bit integers (AVX2 packs those); every index
    # must be the one the definition gives, also on the axes and quadrant lines
    rings, sectors = layout
    rng = np.random.default_rng(3)
    xy = np.vstack([rng.uniform(-1.3, 1.3, (20000, 2)),
                    [(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (-0.5, 0.0), (0.0, -0.5), (0.3, 0.3),
                     (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3), (1.0, 0.0), (0.0, -1.0)]])
    out = np.empty(len(xy), dtype=np.int64)
    _disc_cells(np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), rings, sectors,
                out)
    plain = [_plain_disc_cell(x, y, rings, sectors) for x, y in xy]
    np.testing.assert_array_equal(out, plain)


@pytest.mark.parametrize("splat", [False, True])
@pytest.mark.parametrize("layout", [(4, 12), (8, 24)])
def test_the_far_log_lays_what_one_deposit_at_a_time_lays(layout, splat):
    # the packet walk logs far-field entries and lays them in SIMD loops (one
    # ring of points, the wider ones gathered apart, a full log flushed at
    # once, the one-cell entries in a log of their own); each cell must get
    # what deposit_direction gives one entry at a time, to rounding. Spreads
    # from one cell to past the fourth ring of points
    from objao.solver.deposits import LOG_ENTRIES, deposit_log, held_log, log_far
    from objao.solver.lanes import (D_X, D_Y, LANE_ROWS, SPREAD, TOTAL, VALUE, B_X, B_Y, B_Z,
                                    T_X, T_Y, T_Z)
    from objao.solver.packets import LANES
    from objao.kernels import deposit_direction
    cells = cell_layout(*layout)
    ncells = cells.rings * cells.sectors
    rng = np.random.default_rng(5)
    L = LANES
    ln = np.zeros(LANE_ROWS * L)
    frames = []
    for l in range(L):
        t = rng.normal(size=3)
        t /= np.linalg.norm(t)
        b = np.cross(rng.normal(size=3), t)
        b /= np.linalg.norm(b)
        ln[[T_X * L + l, T_Y * L + l, T_Z * L + l]] = t
        ln[[B_X * L + l, B_Y * L + l, B_Z * L + l]] = b
        frames.append((t, b, np.cross(t, b)))
    far, _, _, counts, scratch = deposit_log(LOG_ENTRIES)
    cov = np.zeros((L, ncells))
    ref = np.zeros((L, ncells))
    entries = 3 * LOG_ENTRIES  # both logs flushed on the way
    # a flushed log is held both as points and splatted until the end decides
    held = held_log(True, ncells)
    splat_from = 0.5
    for e in range(entries):
        if splat and e == 5 * LOG_ENTRIES // 2:
            # the even lanes' sums reach splat_from on the way: their later
            # flushes (the one-cell log's, near e = 350) go into the cells
            # splatted at once, the earlier ones (the far log's, near e =
            # 210) were held both ways
            assert held[1, 0::2].any()
            flushed = held.copy()
            ln[TOTAL * L:TOTAL * L + L:2] = 1.0
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        flat = float(rng.choice([0.0, rng.random(), 1.0]))
        for l in range(L):
            t, b, nrm = frames[l]
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            u = u if u @ nrm > 0 else u - 2 * (u @ nrm) * nrm
            spread = float(rng.choice([0.02, rng.uniform(0.0, 1.1)]))
            # some too small to matter where they lie (they go into one cell)
            value = float(rng.choice([rng.random(), 1e-4 * rng.random(), 0.0],
                                     p=[0.8, 0.1, 0.1]))
            ln[D_X * L + l], ln[D_Y * L + l] = u @ t, u @ b
            ln[SPREAD * L + l], ln[VALUE * L + l] = spread, value
            if value > 0:
                deposit_direction(ref, l, value, *u, spread, *t, *b, cells, *normal, flat,
                                  splat)
        log_far(ln, L, cov, far, counts, scratch, cells.rings, cells.sectors, cells.cell_size,
                *normal, flat, held, splat_from)
    if splat:
        # and the even lanes held nothing more after the switch
        np.testing.assert_array_equal(held[:, 0::2], flushed[:, 0::2])
    from objao.solver.deposits import replay_log, take_held
    for l in range(L):
        take_held(cov, held, l, splat)
        replay_log(cov, ln, l, far, counts, scratch, cells.rings, cells.sectors,
                   cells.cell_size, splat)
    assert (ref > 0).sum() > L * ncells // 2  # most cells got something
    # the sums' order differs (a wide entry's points come after the narrow ones)
    np.testing.assert_allclose(cov, ref, rtol=1e-12, atol=1e-12)


def _box_overlaps(c, count, wrap):
    """Shares of a box [c - 1/2, c + 1/2] over cells [k, k + 1) of one axis:
    beyond the ends it wraps round (sectors) or stays in the end cell (rings)."""
    shares = np.zeros(count)
    lo, hi = c - 0.5, c + 0.5
    for k in range(int(np.floor(lo)) - 1, int(np.floor(hi)) + 2):
        part = max(0.0, min(hi, k + 1) - max(lo, k))
        if part > 0:
            shares[k % count if wrap else min(max(k, 0), count - 1)] += part
    return shares


@pytest.mark.parametrize("layout", [(4, 12), (6, 12), (8, 24)])
def test_a_splat_is_the_box_of_one_cell_around_its_point(layout):
    # the plain definition: in ring (rho^2 R) and sector (diamond angle S / 4)
    # coordinates the point's value covers a box one cell wide centred on it,
    # each cell taking its overlap; points inside, at the rim, past it, on
    # cell edges and at the centre
    from objao.kernels import diamond_angle, splat_point
    rings, sectors = layout
    rng = np.random.default_rng(11)
    r = np.sqrt(rng.random(300) * 1.05)
    a = rng.random(300) * 2 * np.pi
    xy = np.column_stack([r * np.cos(a), r * np.sin(a)])
    xy = np.vstack([xy, [[0.0, 0.0], [1.0, 0.0], [0.0, -1.0], [np.sqrt(0.5), 0.0]]])
    for x, y in xy:
        cov = np.zeros((1, rings * sectors))
        splat_point(cov, 0, x, y, 0.37, rings, sectors)
        u = min((x * x + y * y) * rings, rings - 1e-12)
        s_coord = diamond_angle(x, y) * sectors / 4
        ring_share = _box_overlaps(u, rings, False)
        sector_share = _box_overlaps(s_coord, sectors, True)
        expected = 0.37 * np.outer(ring_share, sector_share).ravel()
        np.testing.assert_allclose(cov[0], expected, atol=1e-12)
        assert cov.sum() == pytest.approx(0.37, abs=1e-12)


def test_a_polygon_of_tiny_form_factor_goes_into_one_cell():
    # a long triangle low over the horizon spans several sectors; with a form
    # factor below the rule's share of the smallest capacity it goes whole into
    # the cell of its centre, above it it is cut across those sectors; the
    # total is its value either way
    from objao.kernels import tiny_value
    layout = cell_layout(4, 12)
    tri = np.array([[1.0, -0.8, 0.05], [1.0, 0.8, 0.05], [1.2, 0.0, 0.08]])
    poly = np.empty((4, 3))
    count = clip_triangle_to_hemisphere(tri, 0.0, 0.0, 1.0, poly)
    n = split_scratch_size(layout.rings, layout.sectors)
    scratch = (np.empty(GRID_SCRATCH), np.empty(n, dtype=np.int64),
               np.empty(n))
    tiny = 0.5 * tiny_value(layout.cell_size)
    for value, cells_hit in ((tiny, 1), (100 * tiny, None)):
        cov = np.zeros((1, layout.rings * layout.sectors))
        deposit_polygon(cov, 0, value, poly, count, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, layout,
                        *scratch)
        assert cov.sum() == pytest.approx(value, rel=1e-12)
        hit = np.flatnonzero(cov[0])
        if cells_hit == 1:
            assert len(hit) == 1
            # the centre's cell: outer ring, the sector straight ahead (+x)
            assert hit[0] // layout.sectors == layout.rings - 1
        else:
            assert len(hit) >= 3  # cut across the sectors it spans


@pytest.mark.parametrize("layout", [(4, 12), (6, 12)])
def test_centre_cells_are_the_cells_a_tiny_exact_deposit_goes_into(layout):
    # the walk finds the one cell of each lane's tiny exact deposit in a loop
    # over the lanes (solver.exact_lanes.centre_cells); deposit_polygon, given the
    # clipped polygon, must lay that value into that cell and nowhere else.
    # Triangles all above, clipped to a triangle and to a quad; frames tilted
    from objao.kernels import clip_triangle_to_hemisphere
    from objao.kernels.cells import tiny_value
    from objao.solver.exact_lanes import centre_cells
    from objao.solver.lanes import (B_X, B_Y, B_Z, CELL, LANE_ROWS, N_X, N_Y, N_Z, P_X, P_Y, P_Z,
                                    T_X, T_Y, T_Z, VALUE)
    from objao.solver.packets import LANES
    cells = cell_layout(*layout)
    ncells = cells.rings * cells.sectors
    tiny = tiny_value(cells.cell_size)
    rng = np.random.default_rng(11)
    L = LANES
    grid = np.empty(GRID_SCRATCH)
    n_split = split_scratch_size(cells.rings, cells.sectors)
    scratch_cells = np.empty(n_split, dtype=np.int64)
    scratch_weights = np.empty(n_split)
    counts = {3: 0, 4: 0, "tiny": 0}
    for trial in range(40):
        ln = np.zeros(LANE_ROWS * L)
        frames = []
        for l in range(L):
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            t = np.cross(n, rng.normal(size=3))
            t /= np.linalg.norm(t)
            b = np.cross(n, t)
            p = rng.normal(size=3) * 0.3
            for rows, vec in (((P_X, P_Y, P_Z), p), ((N_X, N_Y, N_Z), n),
                              ((T_X, T_Y, T_Z), t), ((B_X, B_Y, B_Z), b)):
                ln[[r * L + l for r in rows]] = vec
            # a value below tiny for even lanes, above it for odd ones
            ln[VALUE * L + l] = tiny * (0.5 if l % 2 == 0 else 2.0)
            frames.append((p, n, t, b))
        corners = rng.normal(size=(1, 3, 3))
        centre_cells(ln, corners, 0, tiny, cells.rings, cells.sectors)
        for l in range(L):
            p, n, t, b = frames[l]
            poly = np.empty((4, 3))
            count = clip_triangle_to_hemisphere(corners[0] - p, *n, poly)
            got = int(ln[CELL * L + l])
            if count < 3 or l % 2 == 1:
                if l % 2 == 1:
                    assert got == -1
                continue
            counts[count] += 1
            counts["tiny"] += 1
            cov = np.zeros((1, ncells))
            value = ln[VALUE * L + l]
            deposit_polygon(cov, 0, value, poly, count, *t, *b, cells, grid, scratch_cells,
                            scratch_weights)
            assert np.flatnonzero(cov[0]).tolist() == [got]
            assert cov[0, got] == value
    # both kinds of clip were met, and enough of them
    assert counts[3] >= 20 and counts[4] >= 20
