"""AO maps: texel receivers, their AO against analytic and ray-traced values,
seams, padding and the image's orientation (objao.aomap, objao.texels)."""
import numpy as np
import pytest
import trimesh

import objao
from objao.aomap import bake_ao_map
from objao.texels import (corner_normals, pad_map, sample_bilinear, texel_receivers,
                          uv_to_pixels)
from objao.uv_layout import planar_unwrap


def quad(half=1.0):
    """A square of side 2 * half on z = 0, facing +z, UVs (0..1) along x and y."""
    v = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, half, 0]], float)
    return v, np.array([[0, 1, 2], [0, 2, 3]]), (v[:, :2] + half) / (2 * half)


def wall(height=0.5, x0=0.0, thickness=0.2, length=40.0):
    w = trimesh.creation.box(extents=(thickness, length, height))
    w.apply_translation((x0 + thickness / 2, 0, height / 2))
    return w


def wall_occlusion(d, height):
    """DESIGN.md 6: a floor point at distance d from an infinite wall of height H."""
    return 0.5 * (1 - 1 / np.sqrt(1 + (height / d) ** 2))


def prop_scene():
    """A low-poly floor slab with two boxes on it, one chart per flat face."""
    floor = trimesh.creation.box(extents=(4, 4, 0.2))
    floor.apply_translation((0, 0, -0.1))
    a = trimesh.creation.box(extents=(1, 1, 1))
    a.apply_translation((0.3, 0, 0.5))
    b = trimesh.creation.box(extents=(0.5, 1.6, 0.4))
    b.apply_translation((-1.0, 0.6, 0.2))
    return trimesh.util.concatenate([floor, a, b])


# -- the contact shadow of a wall on a quad, against the analytic value ------------

def test_quad_contact_shadow_matches_the_wall_formula_at_texel_centres():
    height = 0.5
    v, f, uv = quad()
    image, rec, values = bake_ao_map(v, 64, faces=f, uv=uv, occluders=wall(height),
                                     return_receivers=True)
    # the receivers of the centre texels are the texel centres mapped to the quad
    inside = rec.inside
    x = -1 + 2 * (rec.cols + 0.5) / 64
    y = -1 + 2 * (1 - (rec.rows + 0.5) / 64)
    assert np.allclose(rec.points[inside], np.column_stack([x, y, 0 * x])[inside], atol=1e-12)
    assert np.allclose(rec.normals, (0, 0, 1))
    assert np.array_equal(image[rec.rows, rec.cols], values)
    # texels off the wall's foot (the offset's clamp under it aside): the
    # infinite-wall formula; the wall is 40 long, so its ends change the
    # occlusion at these distances by < 1e-3. Measured: MAE 0.0017, largest
    # 0.0086 (the cells' quantisation next to the wall). The occlusion here
    # averages 0.2, so 15 % more or less occlusion would be an MAE of 0.03.
    d = np.where(rec.points[:, 0] < 0, -rec.points[:, 0], rec.points[:, 0] - 0.2)
    use = inside & (d > 0.02) & ((rec.points[:, 0] < 0) | (rec.points[:, 0] > 0.2))
    err = values[use] - (1 - wall_occlusion(d[use], height))
    assert np.abs(err).mean() < 0.005
    assert np.abs(err).max() < 0.02
    # under the wall the floor is buried: dark, as per vertex
    under = inside & (rec.points[:, 0] > 0.02) & (rec.points[:, 0] < 0.18)
    assert under.any() and values[under].max() < 0.05


def test_quad_contact_shadow_matches_rays_at_the_same_texels():
    # the same map against 4096 cosine rays at each texel's own receiver
    # (noise about 0.004): the hierarchy within 0.005 on average, 0.025 at most
    v, f, uv = quad()
    box = trimesh.creation.box(extents=(0.6, 0.6, 0.6))
    box.apply_translation((0.1, -0.2, 0.3))
    image, rec, values = bake_ao_map(v, 32, faces=f, uv=uv, occluders=box,
                                     return_receivers=True)
    scene_v = np.vstack([v, box.vertices])
    scene_f = np.vstack([f, box.faces + 4])
    rays = objao.ambient_occlusion_at(scene_v, rec.points, rec.normals, scene_f,
                                      method="raytrace", rays=4096, seed=5,
                                      offset=1e-4 * np.linalg.norm(np.ptp(v, axis=0)))
    open_part = rays > 0.05      # texels not buried under the box
    err = values[open_part] - rays[open_part]
    assert np.abs(err).mean() < 0.005
    # at most: measured 0.027 beside the box, the default 4 x 12 cells' own
    # error there (the exact method with those cells gives the same texels
    # the same value; 65536 rays agree with the 4096 to 0.001)
    assert np.abs(err).max() < 0.032
    assert (rays < 0.75).sum() > 20   # there is a contact shadow to get right


# -- every texel is its receiver's AO ---------------------------------------------

def _reference_texels(vertices, faces, uv, shape):
    """Plain-Python rasterization: for each texel, the triangle holding its
    centre (first in order) and the barycentric weights, else None."""
    height, width = shape
    px = uv_to_pixels(uv, shape)
    out = {}
    for i in range(height):
        for j in range(width):
            c = np.array([j + 0.5, i + 0.5])
            for t, (a, b, d) in enumerate(px[faces]):
                m = np.column_stack([b - a, d - a])
                if abs(np.linalg.det(m)) < 1e-12:
                    continue
                s, r = np.linalg.solve(m, c - a)
                w = np.array([1 - s - r, s, r])
                if (w >= -1e-12).all():
                    out[(i, j)] = (t, w)
                    break
    return out


def test_every_covered_texel_equals_the_solver_at_its_point():
    mesh = planar_unwrap(prop_scene(), 40, padding=1)
    v, f, uv = np.asarray(mesh.vertices), np.asarray(mesh.faces), mesh.visual.uv
    normals = corner_normals(v, f)
    image, rec, values = bake_ao_map(mesh, 40, padding=0, return_receivers=True)
    ref = _reference_texels(v, f, uv, (40, 40))
    got = {(i, j): k for k, (i, j) in enumerate(zip(rec.rows, rec.cols))}
    # every centre-covered texel is a receiver at its barycentric point...
    assert set(ref) <= set(got) and set(ref) == {key for key, k in got.items() if rec.inside[k]}
    keys = sorted(ref)
    tri = np.array([ref[k][0] for k in keys])
    w = np.array([ref[k][1] for k in keys])
    points = np.einsum("tk,tkd->td", w, v[f[tri]])
    n = np.einsum("tk,tkd->td", w, normals[tri])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    k = np.array([got[key] for key in keys])
    assert np.allclose(rec.points[k], points, atol=1e-9)
    assert np.allclose(rec.normals[k], n, atol=1e-9)
    # ...whose AO is the solver's at that point and normal: the walk of each
    # receiver is its own, in any order or chunk (1e-6: float32 output)
    at = objao.ambient_occlusion_at(mesh, points, n)
    rows, cols = np.array(keys).T
    assert np.abs(image[rows, cols] - at).max() <= 1e-6
    # the border texels lie on a triangle's edge, within half a texel's
    # diagonal of their centre, and on the nearest triangle (no centre inside)
    border = np.flatnonzero(~rec.inside)
    assert len(border) > 50
    assert (rec.weights[border] == 0).any(axis=1).all()
    px = uv_to_pixels(uv, (40, 40))
    at_uv = np.einsum("tk,tkd->td", rec.weights[border], px[f[rec.faces[border]]])
    centre = np.column_stack([rec.cols[border] + 0.5, rec.rows[border] + 0.5])
    gap = np.linalg.norm(at_uv - centre, axis=1)
    assert gap.max() <= np.sqrt(0.5) + 1e-9
    at_border = objao.ambient_occlusion_at(mesh, rec.points[border], rec.normals[border])
    assert np.abs(image[rec.rows[border], rec.cols[border]] - at_border).max() <= 1e-6


def test_progress_counts_every_texel_and_chunks_change_nothing(monkeypatch):
    import objao.api

    mesh = planar_unwrap(prop_scene(), 96, padding=2)
    plain = bake_ao_map(mesh, 96)
    monkeypatch.setattr(objao.api, "_POINT_CHUNK", 1000)   # several chunks
    counts = []
    chunked, rec, _ = bake_ao_map(mesh, 96, progress=counts.append, return_receivers=True)
    assert len(counts) > 3 and sum(counts) == len(rec.rows)
    assert np.array_equal(np.isnan(plain), np.isnan(chunked))
    assert np.array_equal(plain[~np.isnan(plain)], chunked[~np.isnan(chunked)])


# -- adaptive bakes ----------------------------------------------------------------

def _slow_stencil(rows, cols, coarse_at, r, c):
    """The stencil of texel (r, c) by its definition: the solved neighbours a
    bilinear filter on the even grid reads, or None where one is missing."""
    if r % 2 == 0 and c % 2 == 0:
        return None
    if r % 2 == 1 and c % 2 == 1:
        at = [(r - 1, c - 1), (r - 1, c + 1), (r + 1, c - 1), (r + 1, c + 1)]
    elif r % 2 == 1:
        at = [(r - 1, c), (r + 1, c)]
    else:
        at = [(r, c - 1), (r, c + 1)]
    if not all(a in coarse_at for a in at):
        return None
    return sorted(coarse_at[a] for a in at)


def test_stencils_are_the_bilinear_neighbours_and_interpolate_linear_values_exactly():
    from objao.texels import coarse_texels, interpolate_texels, texel_stencils

    v, f, uv = quad()
    rec = texel_receivers(v, f, uv, corner_normals(v, f), (24, 24))
    stencils = texel_stencils(rec, v, f, uv_to_pixels(uv, (24, 24)))
    coarse = coarse_texels(rec)
    coarse_at = {(r, c): k for k, (r, c) in enumerate(zip(rec.rows, rec.cols)) if coarse[k]}
    with_stencil = 0
    for k, (r, c) in enumerate(zip(rec.rows, rec.cols)):
        want = None if coarse[k] else _slow_stencil(rec.rows, rec.cols, coarse_at, r, c)
        got = stencils[k]
        if want is None:
            assert (got == -1).all()
        else:
            with_stencil += 1
            assert sorted(set(got.tolist())) == want
    assert with_stencil > 0.6 * len(rec.rows)   # one flat chart: all but the coarse grid
    # a field linear in the texel's position is interpolated exactly...
    values = 0.3 + 0.01 * rec.rows - 0.004 * rec.cols
    filled, done = interpolate_texels(values, stencils, tolerance=1.0)
    assert done.sum() == with_stencil
    assert np.abs(filled[done] - values[done]).max() <= 1e-12
    # ...and none where its neighbours span more than the tolerance
    _, done = interpolate_texels(values, stencils, tolerance=0.001)
    assert not done.any()


def test_stencils_never_cross_a_seam():
    from objao.texels import texel_stencils

    # two squares far apart in space whose charts abut in the map (u = 0.5);
    # and the valley's two charts, split at a curved seam
    v1, f1, uv1 = quad()
    v2 = v1 + (0.0, 0.0, 5.0)
    uv_a, uv_b = uv1 * (0.5, 1.0), uv1 * (0.5, 1.0) + (0.5, 0.0)
    vertices = np.vstack([v1, v2])
    faces = np.vstack([f1, f1 + 4])
    uv = np.vstack([uv_a, uv_b])
    for vertices, faces, uv, size in ((vertices, faces, uv, 33),
                                      valley_in_two_charts()[:3] + (64,)):
        rec = texel_receivers(vertices, faces, uv, corner_normals(vertices, faces),
                              (size, size))
        stencils = texel_stencils(rec, vertices, faces, uv_to_pixels(uv, (size, size)))
        has = (stencils >= 0).all(axis=1)
        assert has.sum() > 200
        # every stencil lies in its texel's own chart
        chart = rec.faces >= len(faces) // 2
        assert (chart[stencils[has]] == chart[has][:, None]).all()


def test_adaptive_bake_solves_a_part_and_stays_within_its_tolerance():
    v, f, uv = quad()
    box = trimesh.creation.box(extents=(0.6, 0.6, 0.6))
    box.apply_translation((0.1, -0.2, 0.3))
    full, rec, values = bake_ao_map(v, 128, faces=f, uv=uv, occluders=box, padding=0,
                                    return_receivers=True)
    counts = []
    adaptive, rec2, values2 = bake_ao_map(v, 128, faces=f, uv=uv, occluders=box, padding=0,
                                          return_receivers=True, adaptive=True,
                                          progress=counts.append)
    assert sum(counts) == len(values2)
    diff = np.abs(values2 - values)
    # solved texels are the full bake's, bit for bit; measured on the rest:
    # max 0.018 (a texel beside the contact shadow's edge, whose neighbours
    # span just under the 0.02 tolerance), mean 0.0006; 45 % solved
    solved = diff == 0
    assert 0.25 <= solved.mean() <= 0.6
    assert diff.max() <= 0.03 and diff.mean() <= 0.002
    # the shadow's edge is solved, not smeared: the texels under and beside
    # the box (AO < 0.5) come out as the full bake's (measured: equal)
    dark = values < 0.5
    assert dark.sum() > 50 and diff[dark].max() <= 0.005
    with pytest.raises(objao.InvalidOptionError, match="adaptive_tolerance"):
        bake_ao_map(v, 16, faces=f, uv=uv, adaptive=True, adaptive_tolerance=-1.0)


# -- seams -------------------------------------------------------------------------

def valley_in_two_charts(cells=4):
    """A curved valley z = x^2 over [-1, 1]^2, split at x = 0 into two UV
    charts (its vertices doubled along the seam), with a box standing across
    the seam; the valley is coarse, so that normals computed on each half
    alone would tilt by several degrees at the seam."""
    halves, uvs = [], []
    # the seam at pixel x = 28.3 of the left chart and 35.7 of the right one
    # (64 texels wide): texel columns 28 and 35 touch it without holding their
    # centre, so both are border texels at the seam itself
    for side, u0 in ((-1, 28.3 / 64 - 0.4), (1, 35.7 / 64)):
        xs = np.linspace(min(0, side), max(0, side), cells + 1)
        ys = np.linspace(-1, 1, 2 * cells + 1)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        v = np.column_stack([gx.ravel(), gy.ravel(), gx.ravel() ** 2])
        nx, ny = len(xs), len(ys)
        idx = np.arange(nx * ny).reshape(nx, ny)
        a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
        f = np.vstack([np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
                       np.column_stack([a.ravel(), c.ravel(), d.ravel()])])
        # u grows with x, v with y; both charts span the same v, so texel rows
        # align across the seam
        uv = np.column_stack([u0 + 0.4 * (gx.ravel() - xs[0]), 0.05 + 0.45 * (gy.ravel() + 1)])
        halves.append((v, f))
        uvs.append(uv)
    (v0, f0), (v1, f1) = halves
    vertices = np.vstack([v0, v1])
    faces = np.vstack([f0, f1 + len(v0)])
    box = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    box.apply_translation((0.1, 0.3, 0.3))
    return vertices, faces, np.vstack(uvs), box


def _seam_pairs(rec):
    """Texel pairs of the two charts whose receivers are one 3D point."""
    on_seam = np.flatnonzero(np.abs(rec.points[:, 0]) < 1e-12)
    left = on_seam[rec.cols[on_seam] < 32]
    right = on_seam[rec.cols[on_seam] >= 32]
    pairs = []
    for k in left:
        same = right[np.linalg.norm(rec.points[right] - rec.points[k], axis=1) < 1e-9]
        pairs += [(k, r) for r in same]
    return np.array(pairs)


def test_texels_on_both_sides_of_a_seam_agree():
    vertices, faces, uv, box = valley_in_two_charts()
    image, rec, values = bake_ao_map(vertices, 64, faces=faces, uv=uv, occluders=box,
                                     return_receivers=True)
    pairs = _seam_pairs(rec)
    assert len(pairs) >= 20
    a, b = values[pairs[:, 0]], values[pairs[:, 1]]
    assert a.min() < 0.8           # the box's shadow crosses the seam
    assert np.abs(a - b).max() <= 0.01   # measured: 0 (one point, one normal, one frame)
    # the check can fail: the normals of each half alone (the vertex normals of
    # the split mesh, 14 degrees either way at the seam) put its texels up to
    # 0.021 apart
    split = objao.vertex_normals(vertices, faces)
    _, rec2, values2 = bake_ao_map(vertices, 64, faces=faces, uv=uv, occluders=box,
                                   normals=split, return_receivers=True)
    pairs2 = _seam_pairs(rec2)
    assert np.abs(values2[pairs2[:, 0]] - values2[pairs2[:, 1]]).max() > 0.01


# -- padding -----------------------------------------------------------------------

def test_padding_fills_exactly_padding_texels():
    from scipy.ndimage import binary_dilation

    rng = np.random.default_rng(3)
    image = np.full((60, 70), np.nan)
    yy, xx = np.mgrid[:60, :70]
    chart = ((yy - 25) ** 2 + (xx - 30) ** 2 < 150) | ((yy > 40) & (yy < 44) & (xx > 5))
    image[chart] = rng.uniform(0.2, 0.9, chart.sum())
    for padding in (0, 1, 3, 6):
        padded = pad_map(image, padding)
        expect = binary_dilation(chart, np.ones((3, 3), bool), iterations=padding) \
            if padding else chart
        assert np.array_equal(np.isfinite(padded), expect)
        assert np.array_equal(padded[chart], image[chart].astype(np.float32))
        ring = expect & ~chart
        if ring.any():  # means of neighbours: within the chart's range
            assert padded[ring].min() >= image[chart].min() - 1e-6
            assert padded[ring].max() <= image[chart].max() + 1e-6
    # a padded texel beside a single filled texel takes its value
    one = np.full((5, 5), np.nan)
    one[2, 2] = 0.25
    assert np.allclose(pad_map(one, 1)[1:4, 1:4], 0.25)


def test_bake_padding_grows_the_charts_by_padding_texels():
    from scipy.ndimage import binary_dilation

    mesh = planar_unwrap(prop_scene(), 128, padding=4)
    bare = bake_ao_map(mesh, 128, padding=0)
    padded = bake_ao_map(mesh, 128, padding=4)
    covered = np.isfinite(bare)
    assert np.array_equal(np.isfinite(padded), binary_dilation(covered, np.ones((3, 3), bool),
                                                               iterations=4))
    assert np.array_equal(padded[covered], bare[covered])


# -- orientation -------------------------------------------------------------------

def roofed_quad():
    """The quad with a roof over its y > 0 half (0.3 above it): the top half
    of the quad (v > 0.5 in trimesh's convention) is in shadow."""
    v, f, uv = quad()
    roof = trimesh.creation.box(extents=(2.4, 1.2, 0.05))
    roof.apply_translation((0, 0.6, 0.3))
    return v, f, uv, roof


def test_image_rows_run_from_v_one_at_the_top(tmp_path):
    from PIL import Image

    v, f, uv, roof = roofed_quad()
    image = bake_ao_map(v, 32, faces=f, uv=uv, occluders=roof)
    assert np.nanmean(image[:16]) < 0.5 < np.nanmean(image[16:])
    # the written PNG has those rows (read by Pillow, not by objao), and
    # trimesh shows it as baked: its texture lookup at the roofed corners
    # (y = 1) is dark, at the open ones bright
    objao.save_ao_map(tmp_path / "map.png", image)
    picture = Image.open(tmp_path / "map.png")
    assert np.array_equal(np.asarray(picture), np.round(image * 255).astype(np.uint8))
    colors = trimesh.visual.uv_to_color(uv, picture)[:, 0] / 255.0
    assert (colors[v[:, 1] > 0] < 0.5).all() and (colors[v[:, 1] < 0] > 0.8).all()


def test_random_surface_points_match_rays_through_the_bilinear_map():
    # the measure on a small scene: random triangles, random
    # barycentrics, the map sampled bilinearly at their UVs, against 256
    # cosine rays at the same points and normals (the rays' own noise is about
    # 0.008 MAE at 256; measured: 0.008-0.009)
    mesh = planar_unwrap(prop_scene(), 256, padding=4)
    image = bake_ao_map(mesh, 256)
    v, f, uv = np.asarray(mesh.vertices), np.asarray(mesh.faces), mesh.visual.uv
    rng = np.random.default_rng(7)
    area = trimesh.triangles.area(v[f])
    tri = rng.choice(len(f), 2000, p=area / area.sum())
    r1, r2 = rng.random((2, 2000))
    s = np.sqrt(r1)
    w = np.column_stack([1 - s, s * (1 - r2), s * r2])
    points = np.einsum("tk,tkd->td", w, v[f[tri]])
    normals = np.einsum("tk,tkd->td", w, corner_normals(v, f)[tri])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    sampled = sample_bilinear(image, np.einsum("tk,tkd->td", w, uv[f[tri]]))
    assert np.isfinite(sampled).all()
    rays = objao.ambient_occlusion_at(mesh, points, normals, method="raytrace", rays=256,
                                      seed=11)
    live = rays > 0.02          # not the buried feet of the boxes
    assert np.abs(sampled[live] - rays[live]).mean() < 0.012


# -- what the map needs -------------------------------------------------------------

def test_a_mesh_without_uvs_is_told_so():
    with pytest.raises(objao.InvalidMeshError, match="no UVs"):
        bake_ao_map(trimesh.creation.icosphere(), 32)


def test_unwrap_with_xatlas_when_asked():
    pytest.importorskip("xatlas")
    floor = trimesh.creation.box(extents=(3, 3, 0.2))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    ball.apply_translation((0, 0, 0.6))
    mesh = trimesh.util.concatenate([floor, ball])
    image, unwrapped = bake_ao_map(mesh, 128, unwrap=True)
    keep = unwrapped.metadata["vertex_map"]
    assert np.array_equal(unwrapped.vertices, mesh.vertices[keep])
    # the ball's bottom (contact with the floor) is dark where its UVs say
    uv = unwrapped.visual.uv
    bottom = np.argmin(unwrapped.vertices[:, 2] + 10 * (unwrapped.vertices[:, 2] < 0.05))
    top = np.argmax(unwrapped.vertices[:, 2])
    at = sample_bilinear(image, uv[[bottom, top]])
    assert at[0] < 0.6 < at[1]


def test_texel_receivers_refuse_bad_uvs():
    v, f, uv = quad()
    with pytest.raises(objao.InvalidMeshError, match="uv"):
        texel_receivers(v, f, uv[:3], np.tile((0, 0, 1.0), (4, 1)), (8, 8))
    with pytest.raises(objao.InvalidMeshError, match="NaN"):
        texel_receivers(v, f, np.where(uv > 0.5, np.nan, uv), np.tile((0, 0, 1.0), (4, 1)),
                        (8, 8))
    with pytest.raises(objao.InvalidOptionError, match="padding"):
        bake_ao_map(v, 8, faces=f, uv=uv, padding=-1)
    with pytest.raises(objao.InvalidOptionError, match="size"):
        bake_ao_map(v, (8, 8, 8), faces=f, uv=uv)


def test_overlapping_uvs_are_counted():
    # a quad drawn twice, 0.5 apart, on the same UVs: every centre texel is
    # claimed twice; the first (lower) quad keeps it
    v, f, uv = quad()
    v2 = np.vstack([v, v + (0, 0, 0.5)])
    f2 = np.vstack([f, f + 4])
    rec = texel_receivers(v2, f2, np.vstack([uv, uv]), np.tile((0, 0, 1.0), (8, 1)), (16, 16))
    assert rec.overlaps == (rec.inside & (rec.weights > 1e-6).all(axis=1)).sum() > 200
    assert np.allclose(rec.points[rec.inside, 2], 0.0)


def test_planar_charts_keep_their_gutters():
    # one chart per flat face, none overlapping, and each chart's texels
    # dilated by the padding never reach another chart's
    from scipy.ndimage import binary_dilation

    mesh = planar_unwrap(prop_scene(), 128, padding=3)
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    rec = texel_receivers(v, f, mesh.visual.uv, corner_normals(v, f), (128, 128))
    assert rec.overlaps == 0
    # a chart: faces sharing vertices (the layout splits vertices at every chart's rim)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    rows = np.repeat(np.arange(len(f)), 3)
    graph = coo_matrix((np.ones(rows.size), (rows, f.ravel())), shape=(len(f), len(v)))
    n, label = connected_components(graph @ graph.T, directed=False)
    assert n == 3 * 6        # the slab and two boxes, six flat faces each
    chart = label[rec.faces]
    taken = np.full((128, 128), -1)
    taken[rec.rows, rec.cols] = chart
    for c in range(n):
        grown = binary_dilation(taken == c, np.ones((3, 3), bool), iterations=3)
        assert not ((taken >= 0) & (taken != c) & grown).any()


def test_render_texture_shows_the_map_as_baked():
    from objao.render import Camera, render_texture

    v, f, uv, roof = roofed_quad()
    image = np.ones((16, 16))
    image[:8] = 0.0                  # the top rows: v > 0.5, y > 0 on the quad
    rgb = render_texture(v, f, uv, image, Camera(azimuth=0, elevation=89.9, up="z"), 64, 64)
    grey = rgb[..., 0]
    # seen from above with y up on screen, the dark half is the upper one
    assert grey[8:28, 16:48].mean() < 0.1 and grey[36:56, 16:48].mean() > 0.9


def test_knight_map_at_random_points_unwrapped_by_xatlas():
    # a real mesh unwrapped by xatlas (the bundled knight, 1000 triangles, a
    # 256 map): at random surface points the bilinear map agrees with the
    # hierarchy at the points themselves (measured: MAE 0.0074; the rest is
    # the map's resolution at the knight's creases) and with 1024 rays there
    # (0.014, of which 0.010 is the hierarchy's own error on this coarse
    # mesh); the map read upside down is far off (0.2)
    pytest.importorskip("xatlas")
    from objao.bench.aomap import random_surface_points

    knight = objao.load_mesh(objao.bundled_file("knight.off"))
    mesh = objao.unwrap_mesh(knight, 256, padding=4)
    v, f, uv = np.asarray(mesh.vertices), np.asarray(mesh.faces), mesh.visual.uv
    image = bake_ao_map(mesh, 256)
    points, normals, at_uv = random_surface_points(v, f, uv, corner_normals(v, f), 2000, 0)
    sampled = sample_bilinear(image, at_uv)
    assert np.isfinite(sampled).all()
    solver = objao.ambient_occlusion_at(mesh, points, normals)
    rays = objao.ambient_occlusion_at(mesh, points, normals, method="raytrace", rays=1024,
                                      seed=3)
    assert np.abs(sampled - solver).mean() < 0.012
    assert np.abs(sampled - rays).mean() < 0.02
    assert np.nanmean(np.abs(sample_bilinear(image, at_uv, flip_v=False) - rays)) > 0.1
