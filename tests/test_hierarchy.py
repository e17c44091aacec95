"""The hierarchy: build, refit against slow references, and the solver's properties."""
import math

import numpy as np
import pytest
import trimesh

import objao
from objao.geometry import vertex_normals
from objao.hierarchy import build_hierarchy, collapse_map, refit
from objao.procedural import assembly
from objao.solver import (VIS_CELLS, VIS_SUM, exact_occlusion_sum, exact_winding_numbers,
                          hierarchy_occlusion, winding_numbers)

import scenes


@pytest.fixture(scope="module")
def knight():
    from conftest import DATA
    import os
    m = objao.load_mesh(os.path.join(DATA, "knight.off"))
    return np.asarray(m.vertices), np.asarray(m.faces)


def subtree_triangles(h, node):
    if h.child_count[node] == 0:
        return list(h.tri_order[h.tri_start[node]:h.tri_start[node] + h.tri_count[node]])
    out = []
    for c in range(h.child_start[node], h.child_start[node] + h.child_count[node]):
        out += subtree_triangles(h, c)
    return out


def test_tree_partitions_the_triangles(knight):
    v, f = knight
    h = build_hierarchy(v, f)
    assert sorted(subtree_triangles(h, 0)) == list(range(len(f)))
    assert h.decimated_levels >= 2
    # breadth-first: every child comes after its parent
    for k in range(h.node_count):
        if h.child_count[k]:
            assert h.child_start[k] > k


def test_node_areas_sum_to_mesh_area_at_every_level(knight):
    v, f = knight
    h = build_hierarchy(v, f)
    d = refit(h, v)
    total = trimesh.Trimesh(v, f, process=False).area
    for lvl in range(h.decimated_levels):
        sel = h.decimation_level == lvl
        assert d.area[sel].sum() == pytest.approx(total, rel=1e-12)
    assert d.area[0] == pytest.approx(total, rel=1e-12)


def test_refit_matches_a_slow_reference(knight):
    # per node: area, area-weighted centre, bounding radius, normal sum and SH
    # coefficients recomputed by brute force from the node's triangles
    v, f = knight
    v = v + np.random.default_rng(3).normal(scale=0.01, size=v.shape)  # a new "frame"
    h = build_hierarchy(knight[0], f)
    d = refit(h, v)
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    band = np.array([math.pi] + [2 * math.pi / 3] * 3 + [math.pi / 4] * 5)

    def basis(n):
        x, y, z = n
        return np.array([0.28209479177387814, 0.4886025119029199 * y, 0.4886025119029199 * z,
                         0.4886025119029199 * x, 1.0925484305920792 * x * y,
                         1.0925484305920792 * y * z, 0.31539156525252005 * (3 * z * z - 1),
                         1.0925484305920792 * x * z, 0.5462742152960396 * (x * x - y * y)])
    for node in range(0, h.node_count, max(1, h.node_count // 40)):
        t = np.array(subtree_triangles(h, node))
        a = area[t].sum()
        c = (area[t, None] * tri[t].mean(axis=1)).sum(axis=0) / a
        assert d.area[node] == pytest.approx(a, rel=1e-12)
        np.testing.assert_allclose(d.centre[node], c, atol=1e-12)
        assert np.linalg.norm(tri[t] - c, axis=2).max() <= d.radius[node] + 1e-12
        np.testing.assert_allclose(d.normal_sum[node], (area[t, None] * normal[t]).sum(axis=0),
                                   atol=1e-12)
        sh = sum(area[i] * band * basis(-normal[i]) for i in t)
        np.testing.assert_allclose(d.sh[node], sh, atol=1e-12)


def test_build_is_deterministic(knight):
    a, b = build_hierarchy(*knight), build_hierarchy(*knight)
    for name in ("tri_order", "child_start", "child_count", "tri_start", "tri_count"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_collapse_map_agrees_with_replay_simplification(knight):
    import fast_simplification
    v, f = knight
    _, _, collapses = fast_simplification.simplify(v, f, target_reduction=0.75,
                                                   return_collapses=True)
    ours = collapse_map(len(v), collapses)
    _, _, theirs = fast_simplification.replay_simplification(v, f.astype(np.int32), collapses)
    # the same partition of vertices, up to the names of the clusters
    pairs = set(zip(ours.tolist(), theirs.tolist()))
    assert len(pairs) == len(set(ours.tolist())) == len(set(theirs.tolist()))


def test_sh_of_a_sphere_is_isotropic():
    # a closed sphere presents pi r^2 in every direction: 9 SH terms hold it
    m = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    h = build_hierarchy(m.vertices, m.faces)
    d = refit(h, m.vertices)
    from objao.kernels import sh_projected_area
    for w in np.random.default_rng(0).normal(size=(10, 3)):
        w /= np.linalg.norm(w)
        assert sh_projected_area(d.sh, 0, *w) == pytest.approx(m.area / 4, rel=2e-3)


@pytest.mark.parametrize("vis", [VIS_SUM, VIS_CELLS])
def test_most_accurate_knob_equals_exact(knight, vis):
    # with a huge opening_eps every node is opened down to exact triangles:
    # the result equals the brute-force sum with the same visibility
    v, f = knight
    h = build_hierarchy(v, f)
    d = refit(h, v)
    n = objao.vertex_normals(v, f)
    p = v + 1e-4 * n
    t = objao.geometry.vertex_tangents(v, f, n)
    hier, _ = hierarchy_occlusion(h, d, p, n, opening_eps=1e12, visibility=vis, tangents=t)
    exact = exact_occlusion_sum(v[f], p, n, visibility=vis, tangents=t)
    np.testing.assert_allclose(hier, exact, atol=1e-4)
    np.testing.assert_allclose(hier, exact, atol=1e-9)  # in fact: to rounding


@pytest.mark.parametrize("cull_hidden", [False, True])
def test_api_at_most_accurate_knob_equals_exact(knight, cull_hidden):
    # hidden-node culling touches far-field deposits only: with every triangle
    # exact there are none, and the result is exact's either way
    v, f = knight
    a = objao.ambient_occlusion(v, f, method="hierarchy", opening_eps=1e12,
                                cull_hidden=cull_hidden)
    b = objao.ambient_occlusion(v, f, method="exact", visibility="cells")
    np.testing.assert_allclose(a, b, atol=1e-4)


def test_accuracy_improves_with_the_knob(knight):
    v, f = knight
    ref = objao.ambient_occlusion(v, f, method="exact", visibility="cells").astype(float)
    errs = [np.abs(objao.ambient_occlusion(v, f, opening_eps=e) - ref).mean()
            for e in (1, 4, 16, 64)]
    assert errs[-1] < errs[0] / 3
    assert errs[-1] < 0.002


def _walk(receiver_x, zone):
    # a lit receiver beside a small box; moving it along x carries it through
    # the opening thresholds of the box's nodes
    box = trimesh.creation.box(extents=[0.4, 0.4, 0.4])
    from trimesh.remesh import subdivide_to_size
    v, f = subdivide_to_size(box.vertices, box.faces, max_edge=0.1)
    v = v + [0, 0, 0.3]
    h = build_hierarchy(v, f, top_nodes=2)
    d = refit(h, v)
    pts = np.column_stack([receiver_x, np.zeros_like(receiver_x), np.zeros_like(receiver_x)])
    nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    occ, _ = hierarchy_occlusion(h, d, pts, nrm, opening_eps=4.0, zone=zone, visibility=VIS_SUM)
    return occ


def test_moving_receiver_sees_no_jumps():
    # With blending, every step changes AO by about as much as its neighbours;
    # without it (zone 0) a switch between levels shows as a jump: the test
    # can tell the two apart.
    x = np.linspace(0.35, 3.0, 600)

    def worst_jump(occ):
        step = np.abs(np.diff(occ))
        neighbours = np.convolve(step, np.ones(9) / 9, mode="same")
        return (step / np.maximum(neighbours, 1e-12)).max()
    assert worst_jump(_walk(x, 0.1)) < 3.0
    assert worst_jump(_walk(x, 0.0)) > 3.0


def test_winding_numbers_inside_and_outside():
    m = trimesh.creation.icosphere(subdivisions=3)
    h = build_hierarchy(m.vertices, m.faces)
    d = refit(h, m.vertices)
    pts = np.array([[0, 0, 0], [0.3, 0.2, -0.1], [2.0, 0, 0], [0, 5.0, 1.0]])
    # dipoles at opening_eps 4 are within a few percent (ample for the inside
    # test's 0.25-0.75 ramp); a large eps converges to the exact sum
    np.testing.assert_allclose(winding_numbers(h, d, pts), [1, 1, 0, 0], atol=0.03)
    np.testing.assert_allclose(winding_numbers(h, d, pts, opening_eps=1e4), [1, 1, 0, 0],
                               atol=1e-3)
    np.testing.assert_allclose(exact_winding_numbers(m.vertices[m.faces], pts), [1, 1, 0, 0],
                               atol=1e-9)


def test_stacked_assembly_within_002_and_sum_much_worse():
    # 50 touching and interpenetrating parts; reference: 512 stratified rays
    # (noise ~0.005 per vertex, MAE of the noise ~0.004)
    v, f = assembly(parts=50, seed=4)
    ref = objao.ambient_occlusion(v, f, method="raytrace", rays=512, seed=11).astype(float)
    default = np.abs(objao.ambient_occlusion(v, f) - ref).mean()
    plain = np.abs(objao.ambient_occlusion(v, f, visibility="sum") - ref).mean()
    assert default <= 0.02
    assert plain >= 3 * default
    # hidden far-field nodes culled: their spread no longer leaks beside the
    # full cells (measured on assembly-60 against 2048 rays: 0.0107 -> 0.0077;
    # both compared here with the same reference, so its noise cancels)
    culled = np.abs(objao.ambient_occlusion(v, f, cull_hidden=True) - ref).mean()
    assert culled < default


def test_cull_hidden_options():
    v, f = assembly(parts=3, seed=1)
    with pytest.raises(objao.InvalidOptionError, match="cull_hidden works"):
        objao.ambient_occlusion(v, f, method="raytrace", cull_hidden=True)
    with pytest.raises(objao.InvalidOptionError, match="cull_hidden works"):
        objao.HierarchicalAO(v, f, visibility="sum", cull_hidden=True)
    with pytest.raises(objao.InvalidOptionError, match="True or False"):
        objao.ambient_occlusion(v, f, cull_hidden="yes")


def test_frames_refit_without_rebuild(knight):
    v, f = knight
    solver = objao.HierarchicalAO(v, f, offset=1e-4)
    rest = solver.solve()
    q, _ = np.linalg.qr(np.random.default_rng(2).normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    moved = solver.solve(v @ q.T + [3.0, -1.0, 2.0])
    # the hemisphere cells turn with the surface: invariant to rounding
    np.testing.assert_allclose(moved, rest, atol=1e-5)
    with pytest.raises(objao.InvalidMeshError, match="frame has"):
        solver.solve(v[:-1])



def test_held_pose_gives_the_last_result_again(knight):
    """The same frame twice: the second call returns the first's result (a
    copy, so the caller may change it), and anything that could change the
    answer (positions, normals, settings, bent normals) makes a real walk."""
    v, f = knight
    solver = objao.HierarchicalAO(v, f)
    first = solver.solve(v)
    data = solver._data
    again = solver.solve(v.copy())
    assert solver._data is data  # no refit
    np.testing.assert_array_equal(again, first)
    again[:] = 0.0
    np.testing.assert_array_equal(solver.solve(v), first)
    fresh = objao.HierarchicalAO(v, f).solve(v)
    np.testing.assert_array_equal(first, fresh)
    moved = v.copy()
    moved[0, 0] += 1e-3
    assert not np.array_equal(solver.solve(moved), first)
    solver.solve(v)
    solver.opening_eps = 1.0
    coarse = solver.solve(v)
    np.testing.assert_array_equal(coarse, objao.HierarchicalAO(v, f, opening_eps=1.0).solve(v))
    assert not np.array_equal(coarse, first)
    tilted = objao.geometry.vertex_normals(v, f) * [1.0, 1.0, -1.0]
    assert not np.array_equal(solver.solve(v, normals=tilted), coarse)
    ao, bent = solver.solve(v, bent_normals=True)
    np.testing.assert_array_equal(ao, coarse)
    ao2, bent2 = solver.solve(v, bent_normals=True)
    np.testing.assert_array_equal(bent2, bent)


def test_bundled_scene_with_touching_objects():
    # objects resting on an open ground plane, boxes stacked face to face: the
    # inside test must ignore the open plane, and close wide polygons (the
    # ground under a downward-facing vertex) must fill the cells they cover.
    # 512 rays: noise MAE about 0.004.
    mesh = objao.load_mesh(objao.bundled_file("default_scene.ply"))
    ref = objao.ambient_occlusion(mesh, method="raytrace", rays=512, seed=5).astype(float)
    assert np.abs(objao.ambient_occlusion(mesh) - ref).mean() < 0.025
    assert np.abs(objao.ambient_occlusion(mesh, visibility="sum") - ref).mean() > 0.06


def test_closed_parts_are_told_from_open_ones():
    from objao.geometry import closed_triangle_mask
    from trimesh.remesh import subdivide_to_size
    box = trimesh.creation.box()
    bv, bf = subdivide_to_size(box.vertices, box.faces, max_edge=0.3)  # T-junctions
    gv, gf = scenes.grid(cells=4)
    v, f = scenes.combine((bv, bf), (gv + [0, 0, -2.0], gf))
    mask = closed_triangle_mask(v, f)
    assert mask[:len(bf)].all() and not mask[len(bf):].any()


def _segment_hits_brute(tri, points, normals, start, length):
    """Plain numpy: every triangle against every segment (both sides)."""
    out = np.full(len(points), np.inf)
    for r, (p, n) in enumerate(zip(points, normals)):
        o = p + start * n
        e1 = tri[:, 1] - tri[:, 0]
        e2 = tri[:, 2] - tri[:, 0]
        h = np.cross(n, e2)
        det = (e1 * h).sum(1)
        ok = det != 0
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        t0 = o - tri[:, 0]
        u = (t0 * h).sum(1) * inv
        k = np.cross(t0, e1)
        v = (k * n).sum(1) * inv
        t = (e2 * k).sum(1) * inv
        hit = ok & (u >= 0) & (u <= 1) & (v >= 0) & (u + v <= 1) & (t >= 0) & \
            (t <= length - start)
        if hit.any():
            out[r] = t[hit].min() + start
    return out


def test_surface_above_matches_brute_force_and_embree(rng):
    from objao.geometry import clamp_offsets, offset_floor
    from objao.raytrace import clamped_offsets
    from objao.solver import surface_above
    # two plates 1e-4 apart plus a sphere lying on them: receivers whose
    # short segments do and do not meet a surface
    a, fa = scenes.grid(size=1.0, cells=8)
    b, fb = scenes.grid(size=1.0, cells=8, height=1e-4, up=False)
    s, fs = scenes.sphere(radius=0.2, centre=(0.1, 0.0, 0.2), subdivisions=2)
    v, f = scenes.combine((a, fa), (b, fb), (s, fs))
    n = vertex_normals(v, f)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    for length in (3e-4, 0.05, 0.5):
        got = surface_above(h, d, v, n, 1e-7, length)
        want = _segment_hits_brute(v[f], v, n, 1e-7, length)
        assert np.array_equal(np.isinf(got), np.isinf(want))
        fin = np.isfinite(got)
        np.testing.assert_allclose(got[fin], want[fin], rtol=1e-12, atol=1e-15)
    # the clamp on the tree equals the one by Embree rays, to Embree's float32
    # rounding of the hit distance (a few steps at the scene's extent: the floor)
    offset = 2e-4
    floor = offset_floor(v, v[f])
    hit = surface_above(h, d, v, n, max(offset * 1e-3, floor), 2 * offset)
    ours = clamp_offsets(np.full(len(v), offset), hit, floor)
    np.testing.assert_allclose(ours, clamped_offsets(v[f], v, n, offset), rtol=0, atol=floor)
    assert (ours < offset).sum() >= 100  # the plates' receivers were clamped
