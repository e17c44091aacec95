"""ambient_occlusion(): methods against analytic values, each other, and properties."""

import numpy as np
import pytest
import trimesh

import objao
from objao.raytrace import hemisphere_directions
from objao.solver import exact_occlusion_sum

import scenes
from reference import parallel_rectangle_form_factor


def test_returns_float32_in_caller_order():
    v, f = scenes.sphere_above_plane(cells=8, subdivisions=1)
    perm = np.random.default_rng(0).permutation(len(v))
    inv = np.argsort(perm)
    ao = objao.ambient_occlusion(v, f, method="exact")
    ao_perm = objao.ambient_occlusion(v[perm], inv[f], method="exact")
    assert ao.dtype == np.float32 and ao.shape == (len(v),)
    np.testing.assert_allclose(ao_perm, ao[perm], atol=1e-6)


def test_trimesh_input_equals_arrays():
    m = trimesh.creation.icosphere(subdivisions=2)
    a = objao.ambient_occlusion(m, method="exact")
    b = objao.ambient_occlusion(np.asarray(m.vertices), np.asarray(m.faces), method="exact")
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("method", ["exact", "raytrace"])
def test_convex_closed_mesh_is_open(method):
    # every triangle of a convex mesh lies below each vertex's tangent plane
    m = trimesh.creation.icosphere(subdivisions=3)
    ao = objao.ambient_occlusion(m, method=method)
    assert ao.min() >= 1 - 1e-6


@pytest.mark.parametrize("method", ["exact", "raytrace"])
def test_flat_open_plane_is_exactly_one(method):
    v, f = scenes.grid(cells=10)
    assert np.all(objao.ambient_occlusion(v, f, method=method) == 1.0)


def test_inside_closed_box_is_zero():
    # a room of inward faces with a small box-shaped receiver object inside it
    # (AO is clamped at 0, so this holds with occlusion counted twice too: the
    # unclamped sum is checked below and in the window test that follows)
    room_v, room_f = scenes.room(2.0)
    inner = trimesh.creation.box(extents=[0.2, 0.2, 0.2])
    v, f = scenes.combine((room_v, room_f), (inner.vertices, inner.faces))
    for method in ("exact", "raytrace"):
        ao = objao.ambient_occlusion(v, f, method=method)
        assert np.all(ao[len(room_v):] == 0.0), method
    n = objao.vertex_normals(v, f)[len(room_v):]
    occlusion = exact_occlusion_sum(room_v[room_f], inner.vertices + 1e-3 * n, n)
    np.testing.assert_allclose(occlusion, 1.0, atol=1e-9)  # each direction once


# mean AO error allowed at the window room's floor: the exact sum computes the
# closed form's quantity (its error: the receiver offset, 3e-4 of the height);
# 256 rays: noise (measured 0.0046 MAE, mean 0.0014); the 48 hemisphere cells
# lose cover in the cells that the window's edge cuts (measured: exact cells
# +0.025, hierarchy +0.036, with culling +0.038)
WINDOW_BAND = {"exact-sum": (-0.002, 0.002), "rays": (-0.01, 0.01),
               "exact-cells": (-0.01, 0.05), "hierarchy": (-0.01, 0.05),
               "hierarchy-cull": (-0.01, 0.05)}


@pytest.mark.parametrize("name,kw", [
    ("exact-sum", dict(method="exact")), ("rays", dict(method="raytrace", rays=256)),
    ("exact-cells", dict(method="exact", visibility="cells")),
    ("hierarchy", dict()), ("hierarchy-cull", dict(cull_hidden=True))])
def test_room_with_a_window(name, kw):
    # inside a room whose walls and ceiling cover each floor receiver's sky
    # once, except through a window in the ceiling: AO there is the window's
    # form factor, a closed form for a parallel rectangle (0.10 to 0.31 over
    # the floor). Occlusion counted 0.85 or 1.15 times is off by about 0.12.
    v, f = scenes.room_with_window()
    ao = objao.ambient_occlusion(v, f, **kw).astype(float)
    inner = np.arange(121).reshape(11, 11)[1:10, 1:10].ravel()
    p = v[inner]
    offset = 1e-4 * np.linalg.norm(np.ptp(v, axis=0))
    window = parallel_rectangle_form_factor(p[:, 0], p[:, 1], 1.0 - offset, -0.6, 0.6, -0.6, 0.6)
    err = ao[inner] - window
    lo, hi = WINDOW_BAND[name]
    assert lo <= err.mean() <= hi, err.mean()
    assert np.abs(err).max() < max(hi, 0.02) + 0.03


def test_disc_on_axis_through_the_api():
    # receiver: a tiny upward triangle under a downward disc; offset 0 keeps h exact
    dv, df = scenes.disc(1.0, 0.5)
    rv = np.array([[0.0, 0, 0], [1e-4, 0, 0], [0, 1e-4, 0]])
    v, f = scenes.combine((rv, [[0, 1, 2]]), (dv, df))
    ao = objao.ambient_occlusion(v, f, method="exact", offset=0.0)
    assert ao[0] == pytest.approx(1 - 1 / (0.25 + 1), abs=1e-4)


def test_exact_agrees_with_raytrace_where_nothing_hides_anything():
    # A sphere floating over a plane: no occluder hides another, so the
    # single-pass exact sum is the true AO. 1024 stratified rays have a per-
    # vertex noise well under 0.01; the mean error must be within 0.002 and
    # the bias within 0.001, far below the AO variation (up to 0.3).
    v, f = scenes.sphere_above_plane(cells=30, subdivisions=3)
    ex = objao.ambient_occlusion(v, f, method="exact").astype(float)
    rt = objao.ambient_occlusion(v, f, method="raytrace", rays=1024, seed=3).astype(float)
    err = rt - ex
    assert ex.min() < 0.75  # the scene really is occluded somewhere
    assert np.abs(err).mean() < 0.002
    assert abs(err.mean()) < 0.001
    assert np.abs(err).max() < 0.03


@pytest.mark.parametrize("falloff", ["step", "quadratic"])
def test_max_distance_agrees_between_methods(falloff):
    # the exact method weights each clipped triangle at its centre: with
    # triangles about 1/8 of max_distance the two agree to within 0.005 MAE
    v, f = scenes.sphere_above_plane(radius=0.3, height=0.45, cells=40, subdivisions=4)
    r = 0.5
    ex = objao.ambient_occlusion(v, f, method="exact", max_distance=r, falloff=falloff)
    rt = objao.ambient_occlusion(v, f, method="raytrace", rays=1024, max_distance=r,
                                 falloff=falloff)
    full = objao.ambient_occlusion(v, f, method="exact")
    assert np.abs(ex.astype(float) - rt).mean() < 0.005
    assert np.all(ex >= full - 1e-6)  # a distance limit can only open things up
    assert (ex - full).max() > 0.02


def test_raytrace_is_deterministic_and_seeded():
    v, f = scenes.sphere_above_plane(cells=10, subdivisions=2)
    a = objao.ambient_occlusion(v, f, method="raytrace", rays=32, seed=7)
    b = objao.ambient_occlusion(v, f, method="raytrace", rays=32, seed=7, workers=1)
    c = objao.ambient_occlusion(v, f, method="raytrace", rays=32, seed=8)
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)


def test_ray_directions_are_cosine_weighted_and_stratified():
    n = np.array([[0.0, 0, 1], [0.6, 0.0, 0.8], [0, -1.0, 0]])
    k = 4096
    d = hemisphere_directions(n, k, seed=1)
    np.testing.assert_allclose(np.linalg.norm(d, axis=2), 1, atol=1e-6)
    cos = np.einsum("vkj,vj->vk", d, n)
    assert cos.min() >= -1e-6
    # E[cos] = 2/3 and E[cos^2] = 1/2 under p(w) = cos/pi; a stratified set of
    # 4096 hits both within 1e-3
    np.testing.assert_allclose(cos.mean(axis=1), 2 / 3, atol=1e-3)
    np.testing.assert_allclose((cos ** 2).mean(axis=1), 1 / 2, atol=1e-3)


def test_stratified_rays_beat_random_rays():
    # the error of 64 stratified rays on the disc case is well below the
    # sqrt(p (1 - p) / 64) = 0.06 of plain random rays
    dv, df = scenes.disc(1.0, 1.0, segments=256)
    rv = np.array([[0.0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0]])
    v, f = scenes.combine((rv, [[0, 1, 2]]), (dv, df))
    truth = 1 - 0.5
    errs = [objao.ambient_occlusion(v, f, method="raytrace", rays=64, seed=s, offset=1e-6)[0]
            - truth
            for s in range(40)]
    assert np.sqrt(np.mean(np.square(errs))) < 0.02


def test_rigid_motion_and_uniform_scale_invariance(rng):
    v, f = scenes.sphere_above_plane(cells=12, subdivisions=2)
    # the default receiver offset follows the axis-aligned bounding box (as
    # the shared references were made), which a rotation changes; fix it here
    base = objao.ambient_occlusion(v, f, method="exact", offset=1e-4)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    moved = (v @ q.T) * 37.5 + np.array([1e3, -2e3, 5e2])
    # float64 arithmetic at 1e3 offsets: 1e-5 covers rounding in the kernel
    np.testing.assert_allclose(objao.ambient_occlusion(moved, f, method="exact", offset=37.5e-4),
                               base, atol=1e-5)


def test_normals_override_and_weighting():
    m = trimesh.creation.icosphere(subdivisions=2)
    np.testing.assert_allclose(objao.vertex_normals(m.vertices, m.faces), m.vertex_normals,
                               atol=1e-5)
    # area weighting: face normals times face areas, summed at the corners
    box = trimesh.creation.box()
    box.vertices[0] *= 1.5  # faces of different areas meet at vertex 0
    summed = np.zeros((len(box.vertices), 3))
    np.add.at(summed, box.faces.ravel(),
              np.repeat(box.face_normals * box.area_faces[:, None], 3, axis=0))
    np.testing.assert_allclose(objao.vertex_normals(box.vertices, box.faces, weighting="area"),
                               summed / np.linalg.norm(summed, axis=1)[:, None], atol=1e-12)
    flipped = -np.asarray(m.vertex_normals)
    # receivers facing into a closed sphere from its surface see the whole inside
    ao = objao.ambient_occlusion(m, method="raytrace", normals=flipped, offset=0.0)
    assert ao.max() < 0.05


def test_ao_at_points_equals_the_vertices_own_ao_there():
    # ambient_occlusion_at at a mesh's own vertices, with their normals and
    # tangents, is ambient_occlusion, bit for bit, for every method
    from objao.geometry import vertex_tangents
    m = objao.load_mesh(objao.bundled_file("knight.off"))
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    n = objao.vertex_normals(v, f)
    t = vertex_tangents(v, f, n)
    for method, kw in (("hierarchy", {}), ("exact", {"visibility": "cells"}),
                       ("exact", {"visibility": "sum"}), ("raytrace", {"rays": 32})):
        own = objao.ambient_occlusion(m, method=method, **kw)
        at = objao.ambient_occlusion_at(m, v, n, method=method, tangents=t, **kw)
        assert np.array_equal(own, at), method
    # random points inside the triangles, with interpolated normals (as AO-map
    # texels are): against 2048 rays at the same points (noise about 0.01 per
    # point, 0.0004 in the mean), the hierarchy is as good as at the vertices.
    # Measured MAE 0.0092 (vertices 0.0084); occlusion scaled by 0.85 gives 0.022
    rng = np.random.default_rng(2)
    tri = rng.integers(0, len(f), 800)
    bary = rng.dirichlet([1.0, 1.0, 1.0], 800)
    points = np.einsum("ij,ijk->ik", bary, v[f[tri]])
    normals = np.einsum("ij,ijk->ik", bary, n[f[tri]])
    at = objao.ambient_occlusion_at(m, points, normals)
    rays = objao.ambient_occlusion_at(m, points, normals, method="raytrace", rays=2048, seed=3)
    assert np.abs(at - rays).mean() < 0.013
