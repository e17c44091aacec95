"""Hard but legal geometry: every method gives finite AO in [0, 1], and the values
that an independent reference gives there (closed forms, many Embree rays, the
shared elephant references).

Methods are run at settings that keep the suite fast: hierarchy (default knob),
exact with cells, and 128 rays.
"""
import functools
import os

import numpy as np
import pytest
import trimesh

import objao

import scenes
from conftest import SHARED_MESHES
from reference import parallel_rectangle_form_factor

METHODS = [dict(method="hierarchy"), dict(method="exact", visibility="cells"),
           dict(method="exact", visibility="sum"), dict(method="raytrace", rays=128),
           dict(method="hierarchy", cull_hidden=True)]
IDS = ["hierarchy", "exact-cells", "exact-sum", "rays", "hierarchy-cull"]


def check(ao, n):
    assert ao.shape == (n,) and ao.dtype == np.float32
    assert np.isfinite(ao).all()
    assert ao.min() >= 0.0 and ao.max() <= 1.0
    return ao


# How far above the closed form each method may be between the plates: what
# the exact sum and the rays compute is that quantity (their error: the
# receiver offset, and 128 rays' noise over 25 receivers); the 48 hemisphere
# cells lose cover where the far plate is seen near the horizon, in partly
# covered cells (measured at gap 0.1: exact cells +0.021, hierarchy +0.045,
# its far-field nodes there spread over the outer ring; at 0.01: +0.009).
PLATES_ABOVE = {"hierarchy": 0.06, "exact-cells": 0.03, "exact-sum": 0.002, "rays": 0.015,
                "hierarchy-cull": 0.06}


@pytest.mark.parametrize("gap", [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1])
@pytest.mark.parametrize("kw,above", [(m, PLATES_ABOVE[i]) for m, i in zip(METHODS, IDS)],
                         ids=IDS)
def test_parallel_plates(gap, kw, above):
    # two facing unit squares; between them AO tends to 0 with the gap (rays
    # escape only sideways). At the inner receivers nothing hides the top plate,
    # so AO = 1 - its form factor, a closed form, at height gap - offset (the
    # offset clamped to half the gap). Below it by no more than 0.01 (a
    # method that returns 0, or overcounts by 15 %, is caught at gaps 0.01-0.1).
    a = scenes.grid(size=1.0, cells=10)
    b = scenes.grid(size=1.0, cells=10, height=gap, up=False)
    v, f = scenes.combine(a, b)
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    inner = ao[:121].reshape(11, 11)[3:8, 3:8].ravel().astype(float)
    p = v[:121].reshape(11, 11, 3)[3:8, 3:8].reshape(-1, 3)
    offset = min(1e-4 * np.linalg.norm(np.ptp(v, axis=0)), gap / 2)
    expected = 1 - parallel_rectangle_form_factor(p[:, 0], p[:, 1], gap - offset,
                                                  -0.5, 0.5, -0.5, 0.5)
    assert expected.mean() - 0.01 <= inner.mean() <= expected.mean() + above
    assert inner.mean() <= max(3 * gap / 0.3, 0.002) + 0.02


def slab_and_box():
    from trimesh.remesh import subdivide_to_size
    slab = trimesh.creation.box(extents=[2, 2, 0.2])
    sv, sf = subdivide_to_size(slab.vertices, slab.faces, max_edge=0.2)
    box = trimesh.creation.box(extents=[0.6, 0.6, 0.6])
    bv, bf = subdivide_to_size(box.vertices, box.faces, max_edge=0.2)
    return (sv - [0, 0, 0.1], sf), (bv, bf)


@functools.lru_cache(maxsize=4)
def rays_reference(scene):
    """1024 stratified rays per vertex (noise about 0.01 per vertex, far less in
    a mean), computed once per scene for all the methods compared with it."""
    v, f = SCENES[scene]()
    return objao.ambient_occlusion(v, f, method="raytrace", rays=1024, seed=5).astype(float)


def agrees_with_rays(ao, ref, sel):
    # on the receivers that every method treats alike: MAE (measured 0.0004 to
    # 0.0052) and the summed occlusion (measured 0.979 to 0.999 of the rays';
    # scaled by 0.85 or 1.15 it falls outside)
    ao = ao.astype(float)
    assert np.abs(ao - ref)[sel].mean() < 0.012
    ratio = (1 - ao)[sel].sum() / (1 - ref)[sel].sum()
    assert 0.93 <= ratio <= 1.07, ratio


def box_on_slab():
    (sv, sf), (bv, bf) = slab_and_box()
    return scenes.combine((sv, sf), (bv + [0, 0, 0.3], bf))


def box_and_ball():
    _, (bv, bf) = slab_and_box()
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    return scenes.combine((bv, bf), (np.asarray(ball.vertices) + [0.3, 0, 0], ball.faces))


SCENES = {"box on slab": box_on_slab, "box and ball": box_and_ball}
# the single-pass sum counts front faces only and has no inside test: from the
# box's bottom (lying in the slab's top) and from buried vertices it looks
# into closed parts and sees their back faces, i.e. nothing (measured MAE
# 0.12 and 0.10 against rays there); it is compared where it is defined
WITH_VISIBILITY = [m for m in METHODS if m.get("visibility", "cells") == "cells"
                   or m["method"] == "raytrace"]
VIS_IDS = [i for m, i in zip(METHODS, IDS) if m in WITH_VISIBILITY]


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_touching_coplanar_faces_and_shared_vertices(kw):
    # a box standing on a slab: its bottom face lies in the slab's top face,
    # sharing vertex positions along the way
    (sv, sf), (bv, bf) = slab_and_box()
    v, f = box_on_slab()
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    top = np.abs(sv[:, 2]) < 1e-9
    under = top & (np.abs(sv[:, 0]) < 0.25) & (np.abs(sv[:, 1]) < 0.25)
    if kw in WITH_VISIBILITY:
        # slab vertices covered by the box are buried in it
        assert ao[:len(sv)][under].max() < 0.1
        # the slab's top around the box (the foot of its walls) and the box
        agrees_with_rays(ao, rays_reference("box on slab"),
                         np.r_[top & ~under, np.ones(len(bv), bool)])
    else:
        # where nothing looks into a closed part, the sum is the rays' AO too
        # (the slab's top beyond 0.35 from the box's axis: the box's walls
        # hide nothing else there)
        far = top & (np.abs(sv[:, :2]).max(axis=1) > 0.35)
        ref = rays_reference("box on slab")[:len(sv)]
        assert np.abs(ao[:len(sv)][far] - ref[far]).mean() < 0.012


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_interpenetrating_objects_and_buried_vertices(kw):
    _, (bv, bf) = slab_and_box()
    ball = np.asarray(trimesh.creation.icosphere(subdivisions=2, radius=0.5).vertices)
    v, f = box_and_ball()
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    inside_ball = np.linalg.norm(bv - [0.3, 0, 0], axis=1) < 0.45
    inside_box = np.all(np.abs(ball + [0.3, 0, 0]) < 0.29, axis=1)
    if kw in WITH_VISIBILITY:
        assert ao[:len(bv)][inside_ball].max() < 0.1
        assert ao[len(bv):][inside_box].max() < 0.1
        agrees_with_rays(ao, rays_reference("box and ball"), np.r_[~inside_ball, ~inside_box])
    else:
        # buried receivers look at back faces (nothing, to the sum); clear of
        # the other part by 0.05, receivers see no layers: the rays' AO
        clear = np.r_[np.linalg.norm(bv - [0.3, 0, 0], axis=1) > 0.55,
                      np.abs(ball + [0.3, 0, 0]).max(axis=1) > 0.35]
        ref = rays_reference("box and ball")
        assert np.abs(ao.astype(float) - ref)[clear].mean() < 0.012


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
    # The soup's sphere is convex: a vertex clear of the flipped faces (whose
    # normals they turn) with every other piece of the soup below its tangent
    # plane sees nothing, by any method: AO 1 (none of the degenerate pieces
    # may add occlusion of its own). The rest: finite, in [0, 1].
    v, f = degenerate_soup()
    ao = check(objao.ambient_occlusion(v, f, **kw), len(v))
    sphere = trimesh.creation.icosphere(subdivisions=2)
    k = len(sphere.vertices)
    n = objao.vertex_normals(v, f)
    others = v[np.unique(f[(f >= k).any(axis=1)])]      # every corner not on the sphere
    below = ((others[None, :, :] - v[:k, None, :]) * n[:k, None, :]).sum(axis=2).max(axis=1) < 0
    clear = below.copy()
    clear[np.unique(np.asarray(sphere.faces)[10:40])] = False
    assert clear.sum() > 40  # 56 of the 162
    assert ao[:k][clear].min() >= 1 - 1e-6


@pytest.mark.parametrize("kw", METHODS, ids=IDS)
def test_open_boundary_and_flipped_caller_normals(kw):
    # flipped: the plane's receivers look down, where nothing is: AO 1 exactly;
    # the sphere's look into the closed sphere: AO 0 wherever visibility is
    # modelled (the inside test, or rays that hit the inside; the single-pass
    # sum counts front faces only and sees none there). The open half sphere's
    # receivers face out of a convex shell: AO 1.
    v, f = scenes.sphere_above_plane(cells=8, subdivisions=1)
    n = -objao.vertex_normals(v, f)
    ao = check(objao.ambient_occlusion(v, f, normals=n, **kw), len(v))
    plane = 81
    assert np.all(ao[:plane] == 1.0)
    if kw.get("visibility", "cells") == "cells" or kw["method"] == "raytrace":
        assert ao[plane:].max() < 0.05
    half = trimesh.creation.icosphere(subdivisions=2)
    keep = half.vertices[half.faces].mean(axis=1)[:, 2] > 0
    ao = check(objao.ambient_occlusion(half.vertices, half.faces[keep], **kw),
               len(half.vertices))
    assert ao[np.unique(half.faces[keep])].min() >= 1 - 1e-6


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
    # each vertex sees hundreds of tiny far icosahedra (mean occlusion 0.10):
    # against 512 rays the hierarchy's summed occlusion is measured 6 % high,
    # 128 rays within 1 %; asked: 0.95-1.12 and 0.97-1.03, MAE 0.012 and 0.03
    rng = np.random.default_rng(3)
    parts = []
    for k in range(1000):
        t = trimesh.creation.icosahedron()
        parts.append((np.asarray(t.vertices) * 0.01 + rng.uniform(0, 1, 3), t.faces))
    v, f = scenes.combine(*parts)
    ref = objao.ambient_occlusion(v, f, method="raytrace", rays=512, seed=5).astype(float)
    assert 0.05 < (1 - ref).mean() < 0.2
    for kw, (lo, hi), mae in ((METHODS[0], (0.95, 1.12), 0.012),
                              (METHODS[3], (0.97, 1.03), 0.03)):
        ao = check(objao.ambient_occlusion(v, f, **kw), len(v)).astype(float)
        ratio = (1 - ao).sum() / (1 - ref).sum()
        assert lo <= ratio <= hi, (kw, ratio)
        assert np.abs(ao - ref).mean() < mae


def test_collapsed_joints_of_the_elephant_clip():
    clip = os.path.join(SHARED_MESHES, "elephant-anim.npz")
    if not os.path.exists(clip):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available")
    c = np.load(clip)
    gt_path = os.path.join(SHARED_MESHES, "gt", "elephant-anim.cos.npz")
    gt = np.load(gt_path) if os.path.exists(gt_path) else {}
    solver = objao.HierarchicalAO(c["rest_vertices"], c["faces"])
    # every 19th frame: the clip's collapsing joints come and go. Every 57th
    # has a shared reference (2 x 2048 rays): measured MAE 0.0061-0.0081,
    # bias -0.0035 to -0.0063, summed occlusion 2-3 % above the rays'; asked:
    # MAE 0.011, occlusion within 0.95-1.08 (scaled by 0.85 or 1.15: outside)
    compared = 0
    for fr in range(0, len(c["bone_matrices"]), 19):
        v = objao.skin(c["rest_vertices"], c["weights"], c["bone_matrices"][fr])
        ao = check(solver.solve(v), len(v)).astype(float)
        key = f"frame_{fr:03d}"
        if key in gt:
            ref = gt[key].astype(float)
            assert np.abs(ao - ref).mean() < 0.011, key
            ratio = (1 - ao).sum() / (1 - ref).sum()
            assert 0.95 <= ratio <= 1.08, (key, ratio)
            compared += 1
    assert compared in (0, 9)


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
