"""Property-based tests over random small scenes (hypothesis).

Each property runs 40 derandomised examples in CI (profile "ci"); run with
HYPOTHESIS_PROFILE=long for 500 random ones.
"""
import numpy as np
import trimesh
from hypothesis import given, strategies as st

import objao
from objao.solver import VIS_CELLS, exact_occlusion_sum, hierarchy_occlusion
from objao.hierarchy import build_hierarchy, refit


def part(kind, size, centre, angle):
    if kind == 0:
        m = trimesh.creation.box(extents=[size, size * 0.7, size * 1.3])
    elif kind == 1:
        m = trimesh.creation.icosphere(subdivisions=1, radius=size / 2)
    else:
        m = trimesh.creation.cylinder(radius=size / 3, height=size, sections=8)
    m.apply_transform(trimesh.transformations.rotation_matrix(angle, [0.3, 0.5, 0.8]))
    return np.asarray(m.vertices) + centre, np.asarray(m.faces)


parts = st.tuples(st.integers(0, 2), st.floats(0.2, 1.0),
                  st.tuples(*[st.floats(-1.0, 1.0)] * 3), st.floats(0, 6.3))
scenes_st = st.lists(parts, min_size=1, max_size=4)


def build(spec):
    vs, fs, base = [], [], 0
    for kind, size, centre, angle in spec:
        v, f = part(kind, size, np.asarray(centre), angle)
        vs.append(v)
        fs.append(f + base)
        base += len(v)
    return np.vstack(vs), np.vstack(fs)


def rigid(seed):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q)), rng.uniform(-50, 50, 3)


@given(scenes_st)
def test_outputs_are_finite_and_bounded(spec):
    v, f = build(spec)
    for kw in (dict(), dict(method="exact"), dict(method="raytrace", rays=16),
               dict(cull_hidden=True)):
        ao = objao.ambient_occlusion(v, f, **kw)
        assert np.isfinite(ao).all() and ao.min() >= 0 and ao.max() <= 1


@given(scenes_st, st.integers(0, 10**6), st.floats(0.01, 100.0))
def test_rigid_motion_and_uniform_scale(spec, seed, scale):
    # the hierarchy's tree is built in a normalised frame and the cells turn
    # with the surface; what remains is rounding at cell boundaries (mean
    # 1e-3), and a few vertices where a decision flips with rounding: an
    # offset clamp at its threshold, or coincident surfaces (two parts drawn
    # at the same place) seen as in plane or just in front (found by
    # hypothesis: 0.0106 at a duplicated pair)
    v, f = build(spec)
    q, t = rigid(seed)
    base = objao.ambient_occlusion(v, f).astype(float)
    moved = objao.ambient_occlusion((v @ q.T) * scale + t, f).astype(float)
    err = np.abs(moved - base)
    assert err.mean() < 1e-3 and np.sum(err > 1e-2) <= max(2, 0.02 * len(err))
    assert err.max() < 0.1


@given(scenes_st)
def test_most_accurate_hierarchy_equals_exact(spec):
    v, f = build(spec)
    n = objao.vertex_normals(v, f)
    t = objao.geometry.vertex_tangents(v, f, n)
    p = v + 1e-4 * n
    h = build_hierarchy(v, f)
    d = refit(h, v)
    hier, _ = hierarchy_occlusion(h, d, p, n, opening_eps=1e12, visibility=VIS_CELLS, tangents=t)
    exact = exact_occlusion_sum(v[f], p, n, visibility=VIS_CELLS, tangents=t)
    np.testing.assert_allclose(hier, exact, atol=1e-4)


@given(scenes_st, parts)
def test_adding_an_occluder_never_raises_exact_ao(spec, extra):
    # for receivers at fixed points: the API also clamps each receiver's offset
    # to the nearest surface above it, so a new occluder just above a vertex
    # moves that receiver, and the property is about occluders, not receivers
    v, f = build(spec)
    n = objao.vertex_normals(v, f)
    t = objao.geometry.vertex_tangents(v, f, n)
    p = v + 1e-3 * n
    ev, ef = part(*extra[:2], np.asarray(extra[2]), extra[3])
    more = np.vstack([v[f], ev[ef]])
    for vis in (0, 1):
        before = exact_occlusion_sum(v[f], p, n, visibility=vis, tangents=t)
        after = exact_occlusion_sum(more, p, n, visibility=vis, tangents=t)
        assert np.all(after >= before - 1e-12)


@given(scenes_st, st.integers(0, 10**6))
def test_cached_scene_frame_equals_full_recompute(spec, seed):
    scene = objao.Scene()
    objs = []
    for k, (kind, size, centre, angle) in enumerate(spec):
        v, f = part(kind, size, np.zeros(3), angle)
        t = np.eye(4)
        t[:3, 3] = centre
        motion = ("static", "rigid", "deforming")[k % 3]
        objs.append((scene.add(v, f, motion=motion, transform=None if motion == "deforming"
                               else t), v))
    scene.solve()
    q, tr = rigid(seed)
    for o, v in objs:
        if o.motion == "rigid":
            t = np.eye(4)
            t[:3, :3] = q
            t[:3, 3] = tr * 0.01
            scene.update(o, transform=t)
        elif o.motion == "deforming":
            scene.update(o, vertices=v * 1.1)
    cached = scene.solve()
    full = scene.solve(cache=False)
    for o, _ in objs:
        # reused terms are made from the same numbers as recomputed ones
        np.testing.assert_array_equal(cached[o], full[o])


@given(scenes_st, st.integers(0, 10**6))
def test_bent_normals_are_unit_above_the_surface_and_turn_with_it(spec, seed):
    # interpenetrating random parts: bent normals stay finite unit vectors on
    # the open side of each vertex's tangent plane (a moment of open cells,
    # all of them above it), and a rigid motion turns them with the mesh (a
    # fixed offset, since the default follows the axis-aligned box; the same
    # rounding at cell boundaries as for AO, so most within 1e-3, all but a
    # few flipped decisions within 0.1 radians)
    v, f = build(spec)
    n = objao.vertex_normals(v, f)
    for method in ("hierarchy", "raytrace"):
        ao, bent = objao.ambient_occlusion(v, f, method=method, rays=16, bent_normals=True,
                                           offset=1e-4)
        assert np.isfinite(bent).all()
        np.testing.assert_allclose(np.linalg.norm(bent, axis=1), 1.0, atol=1e-5)
        assert np.all((bent * n).sum(axis=1) >= -1e-5)
    q, t = rigid(seed)
    _, b0 = objao.ambient_occlusion(v, f, bent_normals=True, offset=1e-4)
    _, b1 = objao.ambient_occlusion(v @ q.T + t, f, bent_normals=True, offset=1e-4)
    err = np.linalg.norm(b1 - b0 @ q.T, axis=1)
    assert np.median(err) < 1e-3 and np.sum(err > 0.1) <= max(2, 0.02 * len(err))
