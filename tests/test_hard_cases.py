"""Hard but legal geometry: every method gives finite AO in [0, 1], and the known values.

Methods are run at settings that keep the suite fast: hierarchy (default knob),
exact with cells, and 128 rays.
"""
import os

import numpy as np
import pytest
import trimesh

import objao

import scenes
from conftest import SHARED_MESHES

METHODS = [dict(method="hierarchy"), dict(method="exact", visibility="cells"),
           dict(method="exact", visibility="sum"), dict(method="raytrace", rays=128),
           dict(method="hierarchy", cull_hidden=True)]
IDS = ["hierarchy", "exact-cells", "exact-sum", "rays", "hierarchy-cull"]


def check(ao, n):
    assert ao.shape == (n,) and ao.dtype == np.float32
    assert np.isfinite(ao).all()
    assert ao.min() >= 0.0 and ao.max() <= 1.0
    return ao


@pytest.mark.parametrize("gap", [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1])
@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_parallel_plates(gap, kw):
    # two facing unit squares; between them AO tends to 0 with the gap
    # (rays escape only sideways: about the gap over the distance to the rim)
    a = scenes.grid(size=1.0, cells=10)
    b = scenes.grid(size=1.0, cells=10, height=gap, up=False)
    v, f = scenes.combine(a, b)
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    inner = ao[:121].reshape(11, 11)[3:8, 3:8]
    assert inner.mean() <= max(3 * gap / 0.3, 0.002) + 0.02


def slab_and_box():
    from trimesh.remesh import subdivide_to_size
    slab = trimesh.creation.box(extents=[2, 2, 0.2])
    sv, sf = subdivide_to_size(slab.vertices, slab.faces, max_edge=0.2)
    box = trimesh.creation.box(extents=[0.6, 0.6, 0.6])
    bv, bf = subdivide_to_size(box.vertices, box.faces, max_edge=0.2)
    return (sv - [0, 0, 0.1], sf), (bv, bf)


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_touching_coplanar_faces_and_shared_vertices(kw):
    # a box standing on a slab: its bottom face lies in the slab's top face,
    # sharing vertex positions along the way
    (sv, sf), (bv, bf) = slab_and_box()
    v, f = scenes.combine((sv, sf), (bv + [0, 0, 0.3], bf))
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    top = np.abs(sv[:, 2]) < 1e-9
    under = top & (np.abs(sv[:, 0]) < 0.25) & (np.abs(sv[:, 1]) < 0.25)
    if kw.get("visibility", "cells") == "cells" or kw["method"] == "raytrace":
        # slab vertices covered by the box are buried in it
        assert ao[:len(sv)][under].max() < 0.1


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_interpenetrating_objects_and_buried_vertices(kw):
    (sv, sf), (bv, bf) = slab_and_box()
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    v, f = scenes.combine((bv, bf), (np.asarray(ball.vertices) + [0.3, 0, 0], ball.faces))
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    inside_ball = np.linalg.norm(bv - [0.3, 0, 0], axis=1) < 0.45
    if kw.get("visibility", "cells") == "cells" or kw["method"] == "raytrace":
        assert ao[:len(bv)][inside_ball].max() < 0.1


def degenerate_soup():
    m = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    extra_v = np.array([[2.0, 0, 0], [2.0, 0, 0], [2.0, 1, 0],      # zero area
                        [3.0, 0, 0], [3.0, 1e-9, 0], [3.0, 0, 1],    # needle
                        [9.0, 9, 9]])                                # unreferenced
    n = len(v)
    extra_f = np.array([[n, n + 1, n + 2], [n + 3, n + 4, n + 5]])
    dup_f = f[:10]                                                   # duplicate faces
    flipped = f[10:40, ::-1]                                         # inconsistent winding
    # a non-manifold fin: three triangles on one edge
    fin_v = np.array([[0, 0, 2.0], [1, 0, 2.0], [0.5, 1, 2.0], [0.5, -1, 2.0], [0.5, 0, 3.0]])
    m0 = n + len(extra_v)
    fin_f = np.array([[m0, m0 + 1, m0 + 2], [m0 + 1, m0, m0 + 3], [m0, m0 + 1, m0 + 4]])
    dup_v = v[:5] + 0.0                                              # duplicate vertices
    m1 = m0 + len(fin_v)
    dup_vf = np.array([[m1, m1 + 1, m1 + 2]])
    vv = np.vstack([v, extra_v, fin_v, dup_v])
    ff = np.vstack([f[:10], f[40:], extra_f, dup_f, flipped, fin_f, dup_vf])
    return vv, ff


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_degenerate_and_non_manifold_soup(kw):
    v, f = degenerate_soup()
    check(objao.ambient_occlusion(v, f, **kw), len(v))


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_open_boundary_and_flipped_caller_normals(kw):
    v, f = scenes.sphere_above_plane(cells=8, subdivisions=1)
    n = -objao.vertex_normals(v, f)
    check(objao.ambient_occlusion(v, f, normals=n, **kw), len(v))
    half = trimesh.creation.icosphere(subdivisions=2)
    keep = half.vertices[half.faces].mean(axis=1)[:, 2] > 0
    check(objao.ambient_occlusion(half.vertices, half.faces[keep], **kw), len(half.vertices))


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1.0, 1e3, 1e6])
@pytest.mark.parametrize("kw", [METHODS[0], METHODS[3]], ids=["hierarchy", "rays"])
def test_scale_and_translation_invariance(scale, kw):
    # Uniform scale and a 1e6 translation leave AO unchanged. The hierarchy is
    # built in a normalised frame and walked in float64; what remains is
    # rounding at hemisphere-cell boundaries, which this axis-aligned grid hits
    # exactly (measured up to 5e-4): 1e-3. The rays run in float32 relative to the scene's
    # centre: the same seed gives the same rays, and only a few grazing rays
    # may flip (1e-3 mean, 0.05 max).
    v, f = scenes.sphere_above_plane(cells=10, subdivisions=2)
    base = objao.ambient_occlusion(v, f, **kw).astype(float)
    moved = v * scale + np.array([1e6, -1e6, 5e5]) * scale
    got = objao.ambient_occlusion(moved, f, **kw).astype(float)
    if kw["method"] == "hierarchy":
        np.testing.assert_allclose(got, base, atol=1e-3)
    else:
        assert np.abs(got - base).mean() < 1e-3 and np.abs(got - base).max() < 0.05
    got32 = objao.ambient_occlusion((v * scale).astype(np.float32), f, **kw).astype(float)
    assert np.abs(got32 - base).mean() < 2e-3


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_single_triangle_and_far_object(kw):
    ao = check(objao.ambient_occlusion([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]], [[0, 1, 2]], **kw), 3)
    assert np.all(ao == 1.0)
    m = trimesh.creation.icosphere(subdivisions=2)
    v, f = scenes.combine((m.vertices, m.faces), (np.asarray(m.vertices) + [1e5, 0, 0], m.faces))
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    assert ao.min() >= 1 - 1e-6  # convex spheres, far apart


def test_a_thousand_tiny_objects():
    rng = np.random.default_rng(3)
    parts = []
    for k in range(1000):
        t = trimesh.creation.icosahedron()
        parts.append((np.asarray(t.vertices) * 0.01 + rng.uniform(0, 1, 3), t.faces))
    v, f = scenes.combine(*parts)
    for kw in (METHODS[0], METHODS[3]):
        check(objao.ambient_occlusion(v, f, **kw), len(v))


def test_collapsed_joints_of_the_elephant_clip():
    clip = os.path.join(SHARED_MESHES, "elephant-anim.npz")
    if not os.path.exists(clip):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available")
    c = np.load(clip)
    solver = objao.HierarchicalAO(c["rest_vertices"], c["faces"])
    # every 19th frame: the clip's collapsing joints come and go
    for fr in range(0, len(c["bone_matrices"]), 19):
        v = objao.skin(c["rest_vertices"], c["weights"], c["bone_matrices"][fr])
        check(solver.solve(v), len(v))


def test_gearbox_assembly_against_rays():
    # 117 closed CAD parts (objao.procedural.gearbox): gears meshing, shafts in
    # bearings, bolts in holes, a shaft's end buried in a pulley; fans and
    # slivers. Reference: 512 stratified rays (noise: MAE 0.0024 from 2048
    # rays). Measured: hierarchy 0.019, plain sum 0.16 (it counts every layer
    # and sees out of buried vertices).
    from objao.procedural import gearbox
    from objao.solver import exact_winding_numbers
    v, f = gearbox()
    ref = objao.ambient_occlusion(v, f, method="raytrace", rays=512, seed=11).astype(float)
    ao = check(objao.ambient_occlusion(v, f), len(v)).astype(float)
    plain = check(objao.ambient_occlusion(v, f, visibility="sum"), len(v)).astype(float)
    assert np.abs(ao - ref).mean() <= 0.025
    assert np.abs(plain - ref).mean() >= 4 * np.abs(ao - ref).mean()
    # vertices inside another part (winding number of all faces 1/2 from their
    # own part plus 1): every ray is blocked; the inside test must see it
    # (every third vertex: the exact sum is O(V F))
    some = np.arange(0, len(v), 3)
    buried = some[exact_winding_numbers(v[f], v[some]) > 1.25]
    assert len(buried) > 100
    assert ao[buried].mean() < 0.01 and ref[buried].mean() < 0.01
