"""Polygon nodes: flat convex regions found at build, taken whole as one
exact polygon by the walk (objao.hierarchy.planar).

Checked against the analytic form factor of a rectangle, against the exact
sum over every triangle, against the per-receiver reference walk, and for what
the refit must notice (a region bent out of its plane is walked as any other
subtree; rigid motion and scaling keep it a polygon).
"""
import math

import numpy as np
import pytest

from objao.hierarchy import build_hierarchy, refit
from objao.hierarchy.planar import MAX_CORNERS, MIN_REGION_FACES, planar_regions
from objao.geometry import mesh_parts
from objao.hierarchy.planar import _coplanar_pairs, _face_planes, _plane_candidates
from objao.procedural import _box, assembly, box_of_balls, gearbox, stacked_plates
from objao.solver import VIS_CELLS, VIS_SUM, hierarchy_occlusion
from objao.solver.exact import exact_occlusion_sum

from reference_planar import coplanar_pairs, plane_candidates, planar_regions_reference
from reference_walk import per_receiver_walk


def _grid(nx, ny, size=(1.0, 1.0), z=0.0, down=False, keep=None):
    """A flat grid of nx x ny squares (two triangles each) in the plane z,
    facing +z (or -z); ``keep(i, j)`` leaves squares out."""
    xs = np.linspace(-size[0] / 2, size[0] / 2, nx + 1)
    ys = np.linspace(-size[1] / 2, size[1] / 2, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    v = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)])
    faces = []
    for i in range(nx):
        for j in range(ny):
            if keep is not None and not keep(i, j):
                continue
            a, b = i * (ny + 1) + j, (i + 1) * (ny + 1) + j
            c, d = b + 1, a + 1
            faces += [[a, b, c], [a, c, d]]
    f = np.array(faces, dtype=np.int64)
    return v, (f[:, ::-1].copy() if down else f)


def _regions(v, f):
    unit = (v - 0.5 * (v.min(0) + v.max(0))) / np.linalg.norm(np.ptp(v, axis=0))
    return planar_regions(unit, f, np.zeros(len(f), dtype=np.int64))


def _corner_form_factor(a, b, h):
    """Form factor from a point to a parallel a x b rectangle at height h
    above it, the point under one corner (the classical closed form)."""
    x, y = a / h, b / h
    sx, sy = math.sqrt(1 + x * x), math.sqrt(1 + y * y)
    return (x / sx * math.atan(y / sx) + y / sy * math.atan(x / sy)) / (2 * math.pi)


def test_a_box_of_grid_faces_has_one_rectangle_per_side():
    v, f = _box([1.0, 0.6, 0.3], [0.0, 0.0, 0.0], max_edge=0.1)
    region, corners = _regions(v, f)
    assert len(corners) == 6
    assert (region >= 0).all()
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    for r in range(6):
        members = region == r
        assert np.allclose(n[members], n[members][0], atol=1e-12)
        c = v[corners[r][corners[r] >= 0]]
        assert len(c) == 4
        # the box's four corners of that side (each at the half extents),
        # counter-clockwise about its normal (the vector area along it)
        assert np.allclose(np.abs(c), [0.5, 0.3, 0.15])
        area = 0.5 * np.cross(c[1] - c[0], c[2] - c[0]) + 0.5 * np.cross(c[2] - c[0], c[3] - c[0])
        faces_area = 0.5 * np.linalg.norm(np.cross(v[f[members, 1]] - v[f[members, 0]],
                                                   v[f[members, 2]] - v[f[members, 0]]), axis=1)
        assert area @ n[members][0] == pytest.approx(faces_area.sum(), rel=1e-12)


def test_what_is_not_a_region():
    # an L (not convex), too few faces, too many corners, a fold
    ell = _grid(4, 4, keep=lambda i, j: not (i >= 2 and j >= 2))
    assert len(_regions(*ell)[1]) == 0
    few = _grid(2, 1)
    assert len(few[1]) < MIN_REGION_FACES and len(_regions(*few)[1]) == 0
    segments = MAX_CORNERS + 4
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    fan_v = np.vstack([[0, 0, 0], np.column_stack([np.cos(a), np.sin(a), np.zeros(segments)])])
    fan_f = np.array([[0, 1 + k, 1 + (k + 1) % segments] for k in range(segments)])
    assert len(_regions(fan_v, fan_f)[1]) == 0
    v, f = _grid(4, 4)
    v = v.copy()
    right = v[:, 0] > 0.0
    # half of it curved up a little (no two of its squares in one plane)
    v[right, 2] = 1e-3 * v[right, 0] ** 2 * (1.5 + v[right, 1])
    region, corners = _regions(v, f)
    assert len(corners) == 1  # the flat half alone (16 faces), not the bent one
    assert (region >= 0).sum() == 16
    # the two halves of a convex square with one orientation each are two regions
    v, f = _grid(4, 4)
    f = f.copy()
    flip = v[f].mean(axis=1)[:, 0] > 0.0
    f[flip] = f[flip][:, ::-1]
    assert len(_regions(v, f)[1]) == 2


def _unit_frame(v):
    return (v - 0.5 * (v.min(0) + v.max(0))) / np.linalg.norm(np.ptp(v, axis=0))


def _awkward_cases():
    """Meshes whose regions test the kernels' edges: the CAD scenes, the
    cases above, a plate with one corner nudged off its plane by
    0.5x and 2x the tolerance (grids: their edges' vertices lie on the hull,
    and a monotone chain must drop them), duplicated vertices and a
    non-manifold edge (three faces on it: none of them pairs across it)."""
    yield "plates", stacked_plates(plates=3)
    yield "balls", box_of_balls(balls=6)
    yield "assembly", assembly(parts=12)
    yield "gearbox", gearbox(detail=0.5)
    for scale in (0.5, 2.0):
        v, f = _grid(6, 6)
        v = v.copy()
        # the far corner (the heights are measured along the first face's normal)
        v[-1, 2] += scale * 1e-9 * np.linalg.norm(np.ptp(v, axis=0))
        yield f"nudged {scale}", (v, f)
    yield "ell", _grid(4, 4, keep=lambda i, j: not (i >= 2 and j >= 2))
    v, f = _grid(8, 8)
    dup = np.vstack([v, v[:5]])
    f2 = f.copy()
    at = np.flatnonzero((f == 3).any(axis=1))[0]
    f2[at][f2[at] == 3] = len(v) + 3  # one face takes a copy of vertex 3
    yield "duplicate", (dup, f2)
    v, f = _grid(4, 4)
    wing = np.vstack([v, [[0.0, 0.0, 0.5]]])
    # a wing on the diagonal of the first square: three faces on that edge
    yield "non-manifold", (wing, np.vstack([f, [[f[0, 0], f[0, 2], len(v)]]]))


@pytest.mark.parametrize("name, mesh", list(_awkward_cases()), ids=lambda x: x
                         if isinstance(x, str) else "")
def test_region_kernels_equal_the_plain_reference(name, mesh):
    # the numba kernels (face planes, the planes counted in a hash table, the
    # edge pairing by a counting sort, the monotone chain) against the plain
    # numpy / Qhull code they replaced: the same candidates and pairs, faces in
    # the same regions, the same corners in the same counter-clockwise order
    # (up to the corner a polygon starts at)
    v, f = (mesh.vertices, mesh.faces) if hasattr(mesh, "vertices") else mesh
    v = np.asarray(v, dtype=np.float64)
    f = np.asarray(f, dtype=np.int64)
    unit = _unit_frame(v)
    face_part, _ = mesh_parts(v, f)
    cross = np.cross(unit[f[:, 1]] - unit[f[:, 0]], unit[f[:, 2]] - unit[f[:, 0]])
    length = np.linalg.norm(cross, axis=1)
    good = length > 1e-14
    normal = np.where(good[:, None], cross / np.where(good, length, 1.0)[:, None], 0.0)
    got_length, got_normal, got_good = _face_planes(unit, f)
    np.testing.assert_array_equal(got_good, good)
    np.testing.assert_allclose(got_length, length, rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(got_normal, normal, rtol=0, atol=1e-14)
    candidate = _plane_candidates(unit, f, normal, good, MIN_REGION_FACES)
    np.testing.assert_array_equal(candidate, plane_candidates(unit, f, normal, good,
                                                              MIN_REGION_FACES))
    a, b = _coplanar_pairs(unit, f, normal, face_part, candidate)
    c, d = coplanar_pairs(unit, f, normal, face_part, candidate)
    assert (a < b).all()
    assert set(zip(a.tolist(), b.tolist())) == set(zip(np.minimum(c, d).tolist(),
                                                       np.maximum(c, d).tolist()))
    region, corners = planar_regions(unit, f, face_part)
    ref_region, ref_corners = planar_regions_reference(unit, f, face_part)
    np.testing.assert_array_equal(region, ref_region)
    assert len(corners) == len(ref_corners)
    for row, ref in zip(corners, ref_corners):
        got = list(row[row >= 0])
        ref = list(ref)
        assert len(got) == len(ref) and got[0] in ref
        k = ref.index(got[0])
        assert ref[k:] + ref[:k] == got
    if name.startswith("nudged"):
        assert (len(corners) == 1) == (name == "nudged 0.5")
    if name == "non-manifold":
        # the square's faces still join through their other edges; the wing does not
        assert len(corners) == 1 and region[-1] == -1 and (region[:-1] == 0).all()


def _plate_case(nx=16):
    v, f = _grid(nx, nx, size=(1.2, 0.8), z=0.3, down=True)
    h = build_hierarchy(v, f)
    return v, f, h, refit(h, v)


def test_a_plate_above_a_point_is_its_analytic_form_factor():
    v, f, h, d = _plate_case()
    assert len(h.polygon_node) == 1 and h.polygon_node[0] == 0
    # points under the plate: its centre, off centre, under a corner
    points = np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.0], [0.6, 0.4, 0.0]])
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))
    expected = []
    for x, y, _ in points:
        # four rectangles meeting under the point (signed widths)
        ff = 0.0
        for dx in (0.6 - x, 0.6 + x):
            for dy in (0.4 - y, 0.4 + y):
                ff += _corner_form_factor(dx, dy, 0.3) if dx > 0 and dy > 0 else 0.0
        expected.append(ff)
    for eps in (2.0, 8.0):
        occ, visits = hierarchy_occlusion(h, d, points, normals, opening_eps=eps,
                                          visibility=VIS_SUM)
        assert np.allclose(occ, expected, rtol=0, atol=1e-12)
        assert (visits <= 3).all()  # the root, then its polygon's two fan triangles
    # without the polygon the walk opens the plate into far-field nodes: the
    # same points then differ from the closed form by more than 1e-4
    h0 = build_hierarchy(v, f, polygons=False)
    occ0, visits0 = hierarchy_occlusion(h0, refit(h0, v), points, normals, opening_eps=8.0,
                                        visibility=VIS_SUM)
    assert np.abs(occ0 - expected).max() > 1e-4
    assert visits0.min() > 20


def test_a_clipped_plate_equals_the_exact_sum_of_its_triangles():
    # receivers whose tangent planes cut the plate, cells and sum
    v, f, h, d = _plate_case()
    rng = np.random.default_rng(4)
    points = np.column_stack([rng.uniform(-0.8, 0.8, 64), rng.uniform(-0.6, 0.6, 64),
                              rng.uniform(-0.2, 0.25, 64)])
    normals = rng.normal(size=(64, 3))
    normals[:, 2] = np.abs(normals[:, 2])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    tangents = np.cross(normals, [0.3, 0.5, 0.1])
    tangents /= np.linalg.norm(tangents, axis=1)[:, None]
    tri = v[f]
    occ, _ = hierarchy_occlusion(h, d, points, normals, opening_eps=8.0, visibility=VIS_SUM)
    exact = exact_occlusion_sum(tri, points, normals, visibility=VIS_SUM)
    # Lambert's sum over the clipped polygon against that over its triangles
    assert np.abs(occ - exact).max() <= 1e-12
    assert 0.02 < occ.mean() < 0.5
    # a lone flat plate fills no cell beyond its capacity, so the cells' result
    # is the sum; the polygon's cut gives each cell its cover to the split
    # grid's resolution (measured 0.012 at most, 0.0022 on average; the same
    # cells from the 512 triangles one by one: 0.036, 0.0064)
    occ, _ = hierarchy_occlusion(h, d, points, normals, opening_eps=8.0, visibility=VIS_CELLS,
                                 tangents=tangents)
    assert np.abs(occ - exact).max() <= 0.015
    assert np.abs(occ - exact).mean() <= 0.003


def test_the_walk_equals_the_per_receiver_walk_on_plates():
    v, f = stacked_plates(plates=4)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    assert len(h.polygon_node) == 24
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    rng = np.random.default_rng(0)
    pick = rng.choice(len(f), 200, replace=False)
    points = v[f[pick]].mean(axis=1)
    normals = n[pick] / np.linalg.norm(n[pick], axis=1)[:, None]
    points = points + 1e-4 * normals
    for vis in (VIS_SUM, VIS_CELLS):
        occ, visits = hierarchy_occlusion(h, d, points, normals, opening_eps=8.0,
                                          visibility=vis)
        ref, ref_visits = per_receiver_walk(h, d, points, normals, opening_eps=8.0,
                                            visibility=vis)
        assert np.abs(occ - ref).max() <= 1e-12
        assert np.array_equal(visits, ref_visits)


def test_the_refit_keeps_a_moved_polygon_and_drops_a_bent_one():
    v, f, h, d = _plate_case()
    assert d.fan_count[h.polygon_node[0]] == 2
    points = np.array([[0.1, 0.05, 0.0], [-0.3, 0.2, 0.05]])
    normals = np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 0.9539392014169456]])
    occ, _ = hierarchy_occlusion(h, d, points, normals, visibility=VIS_SUM)
    # rigid motion and uniform scale: still a polygon, the same occlusion
    angle = 0.7
    rot = np.array([[math.cos(angle), -math.sin(angle), 0], [math.sin(angle), math.cos(angle), 0],
                    [0, 0, 1.0]]) @ np.array([[1, 0, 0], [0, 0.6, -0.8], [0, 0.8, 0.6]])
    shift = np.array([3.0, -2.0, 7.0])
    moved = refit(h, 2.5 * v @ rot.T + shift)
    assert moved.fan_count[h.polygon_node[0]] == 2
    occ_moved, _ = hierarchy_occlusion(h, moved, 2.5 * points @ rot.T + shift, normals @ rot.T,
                                       visibility=VIS_SUM)
    assert np.abs(occ_moved - occ).max() <= 1e-9
    # one inner vertex lifted out of the plane: the region is walked node by node
    bent = v.copy()
    inner = np.flatnonzero((np.abs(v[:, 0]) < 0.5) & (np.abs(v[:, 1]) < 0.3))[0]
    bent[inner, 2] -= 0.05
    d_bent = refit(h, bent)
    assert d_bent.fan_count.max() == 0
    occ_bent, _ = hierarchy_occlusion(h, d_bent, points, normals, visibility=VIS_SUM)
    ref, _ = per_receiver_walk(h, d_bent, points, normals, visibility=VIS_SUM)
    assert np.abs(occ_bent - ref).max() <= 1e-12
