"""The occluder tree's structure on every kind of input: bounded bottom clusters,
parts as subtrees, decimation levels that partition, and occluder elements
(cut faces) that add up exactly to their faces."""
import os

import numpy as np
import pytest
import trimesh

import objao
from objao.geometry import mesh_parts
from objao.hierarchy import build_hierarchy, refit
from objao.hierarchy.build import CLUSTER_SIZE, LEAF_SIZE
from objao.hierarchy.elements import element_corners, occluder_elements
from objao.procedural import HARD_SCENES, gearbox
from objao.solver import (VIS_SUM, exact_occlusion_sum, exact_winding_numbers,
                          winding_numbers)

import scenes
from conftest import DATA, SHARED_MESHES
from reference import ray_hits_brute_force

BOUND = max(LEAF_SIZE, CLUSTER_SIZE)
SHARED = ["decimated-knight.off", "featuretype.ply", "fandisk.obj", "elephant.obj",
          "rocker-arm.obj", "stanford-bunny.obj", "igea.ply"]


def _tiny_objects():
    rng = np.random.default_rng(3)
    t = trimesh.creation.icosahedron()
    return scenes.combine(*[(np.asarray(t.vertices) * 0.01 + rng.uniform(0, 1, 3), t.faces)
                            for _ in range(300)])


PROCEDURAL = {
    **{name: make for name, make in HARD_SCENES.items()},
    # every fan triangle has the hub as its first corner: one decimated cluster
    # of 720 triangles before the bound
    "fan-disc": lambda: scenes.disc(1.0, 0.0, segments=720),
    "tiny-objects": _tiny_objects,
    "sphere-above-plane": lambda: scenes.sphere_above_plane(cells=10, subdivisions=2),
    "single-triangle": lambda: (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]),
                                np.array([[0, 1, 2]])),
}


def _load(name):
    if name in PROCEDURAL:
        return PROCEDURAL[name]()
    path = os.path.join(SHARED_MESHES, name)
    if not os.path.exists(path):
        pytest.skip(f"../shared/meshes/{name} is not available here")
    m = objao.load_mesh(path)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _element_areas(v, f, h):
    if h.tri_bary.shape[0] == 0:
        c = v[f[h.tri_order]]
    else:
        c = element_corners(v, f, h.tri_order, h.tri_bary)
    return 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)


def check_tree(v, f, h):
    """Every structural promise of a Hierarchy (plain numpy, node by node where
    it must be)."""
    n = h.node_count
    bottom = h.child_count == 0
    # bounded bottom clusters, and no empty one
    assert h.tri_count[bottom].max() <= BOUND
    assert h.tri_count[bottom].min() >= 1
    assert (h.tri_count[~bottom] == 0).all()
    # breadth-first, children contiguous, every node but the root a child once
    inner = np.flatnonzero(~bottom)
    assert (h.child_start[inner] > inner).all()
    kids = np.concatenate([np.arange(h.child_start[k], h.child_start[k] + h.child_count[k])
                           for k in inner]) if len(inner) else np.zeros(0, int)
    assert np.array_equal(np.sort(kids), np.arange(1, n))
    assert (np.diff(h.child_start[inner]) > 0).all()
    # every element in exactly one bottom cluster: the clusters' runs tile 0..E
    runs = np.zeros(h.element_count + 1, dtype=np.int64)
    np.add.at(runs, h.tri_start[bottom], 1)
    np.add.at(runs, h.tri_start[bottom] + h.tri_count[bottom], -1)
    assert (np.cumsum(runs)[:-1] == 1).all()
    # elements tile their faces: areas per face add up to the face's
    area = _element_areas(v, f, h)
    tri = v[f]
    face_area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                     axis=1)
    np.testing.assert_allclose(np.bincount(h.tri_order, weights=area, minlength=len(f)),
                               face_area, rtol=1e-9, atol=1e-12 * face_area.max())
    if h.tri_bary.shape[0] == 0:
        assert np.array_equal(np.sort(h.tri_order), np.arange(len(f)))
    # heights: bottom 0, a parent one above its highest child
    parent = np.full(n, -1)
    for k in inner:
        parent[h.child_start[k]:h.child_start[k] + h.child_count[k]] = k
    assert (h.level[bottom] == 0).all()
    for k in inner:
        assert h.level[k] == h.level[h.child_start[k]:h.child_start[k] + h.child_count[k]].max() + 1
    # parts: each part's subtree holds exactly its faces' elements
    face_part, closed = mesh_parts(v, f)
    assert len(h.part_root) == len(closed) and np.array_equal(h.part_closed, closed)
    seen = np.zeros(h.element_count, dtype=np.int64)
    for p, root in enumerate(h.part_root):
        stack, elements = [root], []
        while stack:
            k = stack.pop()
            if h.child_count[k]:
                stack += list(range(h.child_start[k], h.child_start[k] + h.child_count[k]))
            else:
                elements += list(range(h.tri_start[k], h.tri_start[k] + h.tri_count[k]))
        elements = np.asarray(elements)
        seen[elements] += 1
        inside = face_part[h.tri_order[elements]]
        assert (inside == p).all() and len(inside) == (face_part[h.tri_order] == p).sum()
        assert (h.node_part[root] == p)
        assert h.closed_part_root[root] == closed[p]
    assert h.closed_part_root.sum() == closed.sum()
    np.testing.assert_array_equal(h.tri_closed, closed[face_part[h.tri_order]])
    return face_part, closed


@pytest.mark.parametrize("name", list(PROCEDURAL) + SHARED)
def test_tree_promises_on_every_mesh(name):
    v, f = _load(name)
    h = build_hierarchy(v, f)
    face_part, _ = check_tree(v, f, h)
    # areas add up at every decimation level of every part, and at the parts'
    # roots and the root
    d = refit(h, v)
    tri = v[f]
    face_area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                     axis=1)
    part_area = np.bincount(face_part, weights=face_area)
    assert d.area[0] == pytest.approx(face_area.sum(), rel=1e-9)
    np.testing.assert_allclose(d.area[h.part_root], part_area, rtol=1e-9)
    assert d.area[h.child_count == 0].sum() == pytest.approx(face_area.sum(), rel=1e-9)
    # a part's flat convex regions have subtrees of their own beside its
    # decimation levels: the bottom clusters (level 0) cover the part, and each
    # level above with the regions' roots
    region_area = np.bincount(h.node_part[h.polygon_node], weights=d.area[h.polygon_node],
                              minlength=len(part_area))
    for p in np.flatnonzero(h.part_decimated_levels):
        for lvl in range(h.part_decimated_levels[p]):
            sel = (h.decimation_level == lvl) & (h.node_part == p)
            regions = region_area[p] if lvl > 0 else 0.0
            assert d.area[sel].sum() + regions == pytest.approx(part_area[p], rel=1e-9)
    # at the build's own positions every polygon node is one (flat, filling its polygon)
    assert (d.fan_count[h.polygon_node] > 0).all()
    assert d.fan_count.sum() == d.fan_corners.shape[0]


@pytest.mark.parametrize("kw", [dict(decimate=True), dict(decimate=False),
                                dict(together=False), dict(leaf_size=16, cluster_size=16),
                                dict(aspect=4.0), dict(aspect=2.0, min_piece=0.25,
                                                       split_edge=2.0),
                                dict(decimate=True, decimator="fast-simplification")],
                         ids=["decimate-all", "no-decimation", "one-by-one", "16", "cut",
                              "cut-fine", "fast-simplification"])
@pytest.mark.parametrize("name", ["assembly-60", "gearbox", "fan-disc", "decimated-knight.off"])
def test_tree_promises_under_every_setting(name, kw):
    v, f = _load(name)
    check_tree(v, f, build_hierarchy(v, f, **kw))


def test_old_pathology_is_bounded():
    # the fan's hub is every triangle's first corner: decimation put all 720
    # into one bottom cluster; the bound splits it (decimation forced: the
    # fan's slivers would otherwise take the median split)
    v, f = scenes.disc(1.0, 0.0, segments=720)
    h = build_hierarchy(v, f, decimate=True)
    assert h.decimated_levels >= 1
    assert h.tri_count.max() <= CLUSTER_SIZE


def _sliver_part():
    v, f = gearbox()
    face_part, _ = mesh_parts(v, f)
    # the pulley (its caps are fans of 718 slivers) and a gear
    keep = np.isin(face_part, [np.bincount(face_part).argmax(), face_part[-700]])
    return v, f[keep]


def test_cut_elements_are_compact_and_tile_their_faces():
    v, f = _sliver_part()
    face, bary = occluder_elements(v, f, aspect=4.0)
    assert len(face) > 3 * len(f)
    # corners inside their face, in its plane, with its winding
    assert (bary >= -1e-15).all()
    np.testing.assert_allclose(bary.sum(axis=2), 1.0, atol=1e-14)
    c = element_corners(v, f, face, bary)
    n_el = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    tri = v[f]
    n_face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert ((n_el * n_face[face]).sum(axis=1) > 0).all()
    # more compact: the slabs of equal length are as wide as the face there, so
    # those near a face's sharp corners stay thin (similar to the face), the
    # others are compact; the faces themselves are far worse
    edge2 = lambda t: (np.linalg.norm(t - np.roll(t, 1, axis=1), axis=2) ** 2).max(axis=1)
    q_el = edge2(c) / (0.5 * np.linalg.norm(n_el, axis=1))
    q_face = edge2(tri) / (0.5 * np.linalg.norm(n_face, axis=1))
    assert np.median(q_el) < 20 < np.median(q_face)
    assert np.percentile(q_el, 90) < np.percentile(q_face, 90) / 5


@pytest.mark.parametrize("two_sided", [False, True])
def test_exact_sums_over_elements_equal_sums_over_faces(two_sided):
    # the point-to-polygon form factor, clipped to the tangent plane, and the
    # solid angle are additive over a tiling: cut faces give the face's values
    # to rounding (relative 1e-9; the clipped sums have ~1e-15 terms each)
    v, f = _sliver_part()
    face, bary = occluder_elements(v, f, aspect=3.0)
    pieces = element_corners(v, f, face, bary)
    rng = np.random.default_rng(7)
    lo, hi = v[np.unique(f)].min(axis=0), v[np.unique(f)].max(axis=0)
    pts = rng.uniform(lo - 0.1, hi + 0.1, size=(80, 3))
    nrm = rng.normal(size=(80, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    whole = exact_occlusion_sum(v[f], pts, nrm, visibility=VIS_SUM, two_sided=two_sided)
    cut = exact_occlusion_sum(pieces, pts, nrm, visibility=VIS_SUM, two_sided=two_sided)
    assert whole.max() > 0.05
    np.testing.assert_allclose(cut, whole, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(exact_winding_numbers(pieces, pts),
                               exact_winding_numbers(v[f], pts), rtol=1e-9, atol=1e-12)


def test_refit_of_cut_elements_matches_a_slow_reference():
    v, f = _sliver_part()
    h = build_hierarchy(v, f, aspect=4.0)
    assert h.tri_bary.shape == (h.element_count, 3, 3)
    moved = v + np.random.default_rng(1).normal(scale=0.01, size=v.shape)  # a new frame
    d = refit(h, moved)
    want = (h.tri_bary[:, :, :, None] * moved[f[h.tri_order]][:, None, :, :]).sum(axis=2)
    np.testing.assert_allclose(d.tri, want, rtol=0, atol=1e-15)
    # corners shared by pieces are bit for bit the same from either piece
    key = np.round(h.tri_bary.reshape(-1, 3), 12)
    owner = np.repeat(h.tri_order, 3)
    pts = d.tri.reshape(-1, 3)
    rows = np.column_stack([owner, key])
    _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    assert np.array_equal(pts, pts[first[inverse.reshape(-1)]])
    # the tree's node areas are the mesh's
    tri = moved[f]
    assert d.area[0] == pytest.approx(
        0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                             axis=1).sum(), rel=1e-12)


def test_winding_walk_skips_closed_parts_whose_bound_a_point_is_outside():
    # outside a closed part's bounding sphere its winding number is 0: the walk
    # takes it as exactly 0. Points between 1 and sqrt(2) bounds from a part's
    # root, where the opening rule would open the part and sum solid angles
    # and dipoles (an error of about 1e-3 here), get exactly 0.
    a = trimesh.creation.icosphere(subdivisions=3)
    v, f = scenes.combine((a.vertices, a.faces), (np.asarray(a.vertices) + [9.0, 0, 0], a.faces))
    h = build_hierarchy(v, f)
    d = refit(h, v)
    root = h.part_root[0]
    rng = np.random.default_rng(5)
    u = rng.normal(size=(20, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    far = d.centre[root] + 1.2 * d.radius[root] * u
    assert (np.linalg.norm(far - d.centre[h.part_root[1]], axis=1) > d.radius[h.part_root[1]]).all()
    np.testing.assert_array_equal(winding_numbers(h, d, far, opening_eps=2.0), 0.0)
    inside = np.array([[0.1, 0.2, 0.0], [9.2, 0.0, -0.3]])
    np.testing.assert_allclose(winding_numbers(h, d, inside), 1.0, atol=0.03)


def test_winding_walk_skips_closed_parts_whose_box_a_point_is_outside():
    # a stack of flat plates: a point just above a plate lies inside the
    # bounding spheres of it and of its neighbours, but outside their boxes,
    # where the winding number is exactly 0 (before: the walk summed solid
    # angles and dipoles there, off by up to 0.06 from the exact sum)
    v, f = scenes.box_stack()
    h = build_hierarchy(v, f)
    d = refit(h, v)
    rng = np.random.default_rng(3)
    above = np.column_stack([rng.uniform(-4.9, 4.9, (50, 2)),
                             0.5 * rng.integers(0, 4, 50) + 0.1 + rng.uniform(1e-4, 0.3, 50)])
    for root in h.part_root:
        assert (np.linalg.norm(above - d.centre[root], axis=1) < d.radius[root]).any()
    np.testing.assert_array_equal(winding_numbers(h, d, above, opening_eps=2.0), 0.0)
    inside = np.array([[1.0, 2.0, 0.05], [-3.0, 4.0, 1.45]])
    np.testing.assert_allclose(winding_numbers(h, d, inside), 1.0, atol=0.03)
    np.testing.assert_allclose(exact_winding_numbers(v[f], above), 0.0, atol=1e-9)


def test_rays_escape_equals_a_brute_force_ray_cast():
    # the escape test's packet walk against every triangle: the same answer for
    # rays that miss or hit clearly, and rays aimed exactly at a grid's
    # vertices and edge midpoints (between two or more triangles) hit
    from objao.solver.segments import ESCAPE_MARGIN, rays_escape

    ball = trimesh.creation.icosphere(subdivisions=3)
    plane = scenes.grid(size=3.0, cells=12, height=-1.5)
    v, f = scenes.combine((ball.vertices, ball.faces), plane)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    rng = np.random.default_rng(7)
    pts = rng.uniform(-2.0, 2.0, size=(300, 3))
    dirs = rng.normal(size=(300, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    # from above the plane straight at its vertices and edge midpoints
    gv = plane[0][plane[0][:, 0] < 1.4]
    mid = 0.5 * (plane[0][plane[1][:, 0]] + plane[0][plane[1][:, 1]])
    targets = np.vstack([gv[np.abs(gv[:, :2]).max(axis=1) > 1.05], mid[np.abs(mid[:, :2]).max(1) > 1.05]])
    at = targets + [0.0, 0.0, 0.7]
    pts = np.vstack([pts, at])
    dirs = np.vstack([dirs, np.tile([0.0, 0.0, -1.0], (len(at), 1))])
    reach = 4.0 * d.radius[0]
    escaped = rays_escape(h, d, pts, dirs, reach)
    assert not escaped[300:].any()
    strict = ray_hits_brute_force(v[f], pts, dirs, reach, 0.0)
    wide = ray_hits_brute_force(v[f], pts, dirs, reach, ESCAPE_MARGIN)
    # conservative: no escape where an exact test hits; the same as the
    # widened brute force everywhere
    assert not (escaped & strict).any()
    np.testing.assert_array_equal(escaped, ~wide)
    assert 0.2 < escaped.mean() < 0.8


def test_winding_numbers_with_escaping_rays_equal_the_walk():
    # one closed part that passes through itself (a small ball inside a big
    # one, touching it at one vertex, welded there into one part): the small
    # ball's receivers must stay buried when rays along the normals spare the
    # walk elsewhere; every spared point's number is the walk's (0 within the
    # dipoles' error)
    ball = trimesh.creation.icosphere(subdivisions=3)
    vb, fb = np.asarray(ball.vertices), np.asarray(ball.faces)
    small = 0.4 * vb + 0.6 * vb[0]
    small[0] = vb[0]
    v, f = scenes.combine((vb, fb), (small, fb))
    part, closed = mesh_parts(v, f)
    assert part.max() == 0 and closed.all()
    h = build_hierarchy(v, f)
    d = refit(h, v)
    n = objao.vertex_normals(v, f)
    pts = v + 1e-3 * n
    walked = winding_numbers(h, d, pts, opening_eps=2.0)
    with_rays = winding_numbers(h, d, pts, opening_eps=2.0, directions=n)
    want = exact_winding_numbers(v[f], pts)
    buried = want > 0.5
    assert buried.sum() >= 10 and (~buried).sum() > 100
    assert (with_rays[buried] > 0.75).all()
    spared = with_rays != walked
    assert spared.sum() >= 0.9 * (~buried).sum()  # the big ball's receivers, all but a few
    np.testing.assert_array_equal(with_rays[spared], 0.0)
    assert np.abs(walked[spared]).max() < 0.1
    np.testing.assert_array_equal(with_rays[~spared], walked[~spared])


def test_winding_numbers_on_an_assembly_match_the_exact_sum():
    # receivers pushed slightly in and out of the gearbox's parts: the
    # culled walk's winding numbers against the exact sum over closed parts'
    # triangles. 0.1: the node dipoles' error at the inside test's opening
    # (eps 2) on these slivers, measured 0.057 with or without the cull, well
    # inside the inside test's 0.25-0.75 ramp
    v, f = gearbox(detail=0.5)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    n = objao.vertex_normals(v, f)
    idx = np.random.default_rng(2).choice(len(v), 400, replace=False)
    pts = np.vstack([v[idx] + 2e-3 * n[idx], v[idx] - 2e-3 * n[idx]])
    got = winding_numbers(h, d, pts, opening_eps=2.0)
    want = exact_winding_numbers(v[f], pts)
    assert np.abs(got - want).max() < 0.1
    assert (want > 0.5).sum() >= 300  # half the points are inside some part


def test_mesh_parts_weld_touching_parts_and_number_by_first_face():
    box = trimesh.creation.box()
    ball = trimesh.creation.icosphere(subdivisions=1)
    plane = scenes.grid(cells=2)
    # a second box sharing a face's positions with the first: welded into one part
    other = np.asarray(box.vertices) + [1.0, 0, 0]
    v, f = scenes.combine((ball.vertices + [9, 0, 0], ball.faces), (box.vertices, box.faces),
                          (other, box.faces), (plane[0] + [0, 0, -5], plane[1]))
    part, closed = mesh_parts(v, f)
    nb, nx = len(ball.faces), len(box.faces)
    assert np.array_equal(part, np.repeat([0, 1, 1, 2], [nb, nx, nx, len(plane[1])]))
    assert closed.tolist() == [True, True, False]


@pytest.mark.parametrize("seed", range(4))
def test_vertex_components_equal_scipys(seed):
    # the union-find behind mesh_parts against scipy's connected components of
    # the faces' edges: the same partition of the vertices (unreferenced
    # vertices alone), on random faces over few or many vertices and on the
    # gearbox's 117 parts
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from objao.geometry import _vertex_components

    rng = np.random.default_rng(seed)
    cases = [(rng.integers(0, n, size=(m, 3)), n) for n, m in ((50, 10), (400, 150), (3000, 900))]
    gv, gf = gearbox(detail=0.5)
    cases.append((np.asarray(gf, dtype=np.int64), len(gv)))
    for faces, n in cases:
        faces = np.ascontiguousarray(faces, dtype=np.int64)
        edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
        graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
        _, want = connected_components(graph, directed=False)
        got = _vertex_components(faces, n)
        # one label of ours per label of scipy's, and back
        pairs = np.unique(np.column_stack([got, want]), axis=0)
        assert len(pairs) == len(np.unique(got)) == len(np.unique(want))


def test_gearbox_is_a_cad_assembly():
    v, f = gearbox()
    v2, f2 = gearbox()
    assert np.array_equal(v, v2) and np.array_equal(f, f2)   # deterministic
    m = trimesh.Trimesh(v, f, process=False)
    bodies = m.split(only_watertight=False)
    assert len(bodies) >= 100
    assert all(b.is_watertight and b.volume > 0 for b in bodies)
    # CAD tessellation: slivers, long fans and strips
    tri = v[f]
    edge = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    diag = np.linalg.norm(v.max(axis=0) - v.min(axis=0))
    assert (edge ** 2 > 20 * area).mean() > 1 / 3
    assert area[edge > 0.05 * diag].sum() > 0.6 * area.sum()
    assert edge.max() > 0.2 * diag
    # touching and interpenetrating: some parts' vertices lie inside others
    face_part, closed = mesh_parts(v, f)
    assert closed.all()
    wn = exact_winding_numbers(tri, v[np.random.default_rng(0).choice(len(v), 3000, False)])
    # a vertex on a part's surface sees 1/2 of its own part, 1 of one it is in
    assert (wn > 1.25).sum() > 20


@pytest.mark.parametrize("name", ["gearbox", "decimated-knight.off"])
def test_walk_counts_reproduce_the_kernels_visits(name):
    # the numpy replay of the walk's opening rule (used to count exact
    # elements per receiver) visits exactly what the kernel visits
    from objao.solver import hierarchy_occlusion
    from walk_counts import walk_counts
    v, f = _load(name)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    n = objao.vertex_normals(v, f)
    p = v + 1e-4 * np.linalg.norm(v.max(axis=0) - v.min(axis=0)) * n
    idx = np.random.default_rng(0).choice(len(v), 150, replace=False)
    stats = {}
    _, visits = hierarchy_occlusion(h, d, p[idx], n[idx], opening_eps=8.0, stats=stats)
    counts = walk_counts(h, d, p[idx], n[idx], opening_eps=8.0)
    np.testing.assert_array_equal(counts["visits"], visits)
    # the kernel's own count of exact triangles, as the bench reports it
    np.testing.assert_array_equal(counts["exact_calls"] + counts["polygon_triangles"],
                                  stats["walk"].exact)
    assert stats["walk"].exact.sum() > 0
    assert (counts["exact_elements"] <= counts["exact_calls"]).all()
    # every element visited with an area goes to the point kernel, the exact
    # kernel or both (across the blend zone)
    assert (counts["exact_calls"] + counts["point_elements"] + counts["behind"]
            >= counts["elements"] - counts["zero_area"]).all()
    # closed parts around a receiver: many of their triangles face away from it
    behind = counts["behind"] + counts["fans_behind"]
    assert behind.sum() > 0.2 * stats["walk"].exact.sum()


def test_thin_faced_parts_take_the_median_split():
    """decimate="auto": a big part decimates unless most of it is slivers (a CAD
    part's fans and strips), whose decimated clusters are as long as they."""
    from objao.hierarchy.build import (DECIMATE_MAX_THIN_AREA, THIN_FACE, _face_geometry,
                                       _thin_area)
    smooth = trimesh.creation.icosphere(subdivisions=3)            # 1280 faces
    # a cylinder of 400 sections: 1600 faces, strips and fans, all thin
    thin = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=400)
    for mesh, decimates in ((smooth, True), (thin, False)):
        v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        h = build_hierarchy(v, f, polygons=False)
        assert (h.decimated_levels > 0) == decimates
        # each part's thin area against a plain loop over the faces
        face_part, _ = mesh_parts(v, f)
        area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]),
                                    axis=1)
        expected = np.zeros(face_part.max() + 1)
        plain_longest = np.zeros(len(f))
        for i, (a, b, c) in enumerate(f):
            plain_longest[i] = max(np.sum((v[b] - v[a]) ** 2), np.sum((v[c] - v[b]) ** 2),
                                   np.sum((v[a] - v[c]) ** 2))
            if plain_longest[i] > THIN_FACE * area[i]:
                expected[face_part[i]] += area[i]
        n = len(f)
        longest = np.empty(n)
        _face_geometry(v, f, np.empty((n, 3)), np.empty(n), np.empty((n, 3)), longest)
        np.testing.assert_allclose(longest, plain_longest, rtol=1e-12)
        got = _thin_area(longest, area, face_part, len(expected))
        np.testing.assert_allclose(got, expected, rtol=1e-12)
        share = got.sum() / area.sum()
        assert (share <= DECIMATE_MAX_THIN_AREA) == decimates
