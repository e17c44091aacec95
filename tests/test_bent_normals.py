"""Bent normals (the opt-in effect): analytic directions, the ray-traced
reference, rigid motion, and that asking for nothing costs nothing."""
import os

import numpy as np
import pytest
import trimesh

import objao
from objao.kernels import cell_capacity, cell_directions
from objao.raytrace import raytraced_accessibility
from objao.solver import VIS_CELLS, VIS_SUM, bent_normals, exact_occlusion_sum
from conftest import DATA

import scenes


def degrees(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip((a * b).sum(-1), -1.0, 1.0)))


def test_cell_directions_integrate_to_the_open_hemisphere():
    # the moments add up to the open hemisphere's, (0, 0, 2/3), sideways parts
    # cancelling to rounding; each cell's moment over its analytic share is
    # its mean direction, inside the unit ball (to the 1 % that the sampled
    # share of a narrow cell differs from the analytic one) and above the
    # tangent plane (midpoint rule on 512 x 4096 samples: the z part within 1e-5)
    for rings, sectors in ((4, 12), (3, 8), (6, 16)):
        d = cell_directions(rings, sectors)
        cap = cell_capacity(rings, sectors)
        total = d.sum(axis=0)
        assert abs(total[0]) < 1e-12 and abs(total[1]) < 1e-12
        assert abs(total[2] - 2.0 / 3.0) < 1e-5
        mean = d / cap[:, None]
        assert np.all(np.linalg.norm(mean, axis=1) < 1.01) and np.all(mean[:, 2] > 0)


def _wall_scene():
    """A floor z = 0 (x > 0) and a wall x = 0 facing +x, both 200 wide: from a
    receiver at its foot the wall is a half-space."""
    w = 200.0
    v = np.array([[0, -w, 0], [w, -w, 0], [w, w, 0], [0, w, 0],
                  [0, -w, 0], [0, w, 0], [0, w, w], [0, -w, w]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    return v, f


def test_foot_of_a_wall_analytic():
    # open directions: the quarter sphere x > 0, z > 0. Under the Nusselt
    # projection that is the half disc x > 0, whose mean is x = 4 / (3 pi),
    # z = E[sqrt(1 - rho^2)] = 2/3: the bent normal leans 32.5 degrees off the wall.
    expected = np.array([4 / (3 * np.pi), 0.0, 2.0 / 3.0])
    v, f = _wall_scene()
    pts = np.array([[1e-3, y, 1e-4] for y in (-3.0, 0.0, 4.0)])
    n = np.tile([0.0, 0.0, 1.0], (3, 1))
    # rays: 4096 stratified rays, the mean direction's sampling error is well
    # under a degree; 1 degree asked
    bent = np.empty((3, 3))
    raytraced_accessibility(v[f], pts, n, rays=4096, offset=0.0, bent=bent)
    assert degrees(bent, expected).max() < 1.0
    # cells: with the cell frame along the wall the half disc is a union of
    # whole cells (0.5 degree asked); turned, the wall's edge cuts cells of 30
    # degrees of azimuth and their partial cover is spread over each: 5 degrees
    for tangent, tolerance in (([1.0, 0.0, 0.0], 0.5), ([0.6, 0.8, 0.0], 5.0),
                               ([np.cos(0.3), np.sin(0.3), 0.0], 5.0)):
        moments = np.empty((3, 3))
        tangents = np.tile(tangent, (3, 1))
        occ = exact_occlusion_sum(v[f], pts, n, visibility=VIS_CELLS, bent=moments,
                                  tangents=tangents)
        np.testing.assert_allclose(1.0 - occ, 0.5, atol=0.01)
        bent = bent_normals(moments, n, tangents)
        assert degrees(bent, expected).max() < tolerance, tangent


def test_open_receivers_keep_their_normal():
    # a convex sphere: nothing occludes any vertex, so every bent normal is the
    # vertex normal (to float32 rounding)
    v, f = scenes.sphere(subdivisions=3)
    n = objao.vertex_normals(v, f)
    # cells: AO is 1 to float32, but nodes grazing the horizon leave a trace of
    # cover in a few cells (measured 0.012 degrees; 0.05 asked); rays: 64 stratified
    # rays per vertex leave a sampling error in the mean direction (measured
    # 1.4 degrees at most on this sphere; 3 asked)
    for method, tolerance in (("hierarchy", 0.05), ("exact", 0.05), ("raytrace", 3.0)):
        ao, bent = objao.ambient_occlusion(v, f, method=method, bent_normals=True)
        assert bent.dtype == np.float32 and bent.shape == v.shape
        assert degrees(bent, n).max() < tolerance, method


def test_fully_covered_receiver_falls_back_to_the_normal():
    # a receiver under a plate 1e-3 above it, 10 wide: every cell is full
    v, f = scenes.grid(size=10.0, cells=4, height=1e-3, up=False)
    pts = np.zeros((1, 3))
    n = np.array([[0.0, 0.0, 1.0]])
    moments = np.full((1, 3), np.nan)
    occ = exact_occlusion_sum(v[f], pts, n, visibility=VIS_CELLS, bent=moments)
    assert occ[0] > 0.999
    # what is left open is float rounding in nearly full cells
    np.testing.assert_allclose(moments[0], 0.0, atol=1e-6)
    np.testing.assert_allclose(bent_normals(moments, n)[0], [0.0, 0.0, 1.0], atol=1e-6)
    # nothing open at all: the normal itself, not a NaN
    np.testing.assert_array_equal(bent_normals(np.zeros((1, 3)), n), n)
    bent = np.full((1, 3), np.nan)
    raytraced_accessibility(v[f], pts, n, rays=64, bent=bent)
    np.testing.assert_allclose(bent[0], [0.0, 0.0, 1.0])


def test_hierarchy_against_rays_on_the_knight():
    # 2048 rays as the reference; measured: hierarchy 0.75 deg mean, p95 2.4,
    # while the plain normals are 7.7 deg off. Asked: mean < 1.5, p95 < 4, and
    # at least 4x closer than the normals.
    mesh = objao.load_mesh(os.path.join(DATA, "knight.off"))
    _, ref = objao.ambient_occlusion(mesh, method="raytrace", rays=2048, bent_normals=True)
    _, got = objao.ambient_occlusion(mesh, bent_normals=True)
    err = degrees(got, ref)
    plain = degrees(objao.vertex_normals(mesh.vertices, mesh.faces), ref)
    assert err.mean() < 1.5 and np.percentile(err, 95) < 4.0
    assert err.mean() * 4 < plain.mean()


def test_bent_normals_turn_with_the_mesh():
    mesh = objao.load_mesh(os.path.join(DATA, "knight.off"))
    v = np.asarray(mesh.vertices)
    rot = trimesh.transformations.rotation_matrix(0.7, [0.3, -0.5, 0.8])[:3, :3]
    # a fixed offset: the default follows the axis-aligned box, which turns
    solver = objao.HierarchicalAO(v, mesh.faces, offset=1e-4)
    ao0, b0 = solver.solve(bent_normals=True)
    ao1, b1 = solver.solve(v @ rot.T + [3.0, -1.0, 2.0], bent_normals=True)
    # the same 1e-5 as AO's own rigid-motion test (float32 output, the tangent
    # frame moves with the surface)
    np.testing.assert_allclose(ao1, ao0, atol=1e-5)
    np.testing.assert_allclose(b1, b0 @ rot.T, atol=1e-4)


def test_not_asking_costs_nothing_and_bad_requests_fail():
    v, f = scenes.sphere_above_plane()
    plain = objao.ambient_occlusion(v, f)
    assert isinstance(plain, np.ndarray)
    ao, _ = objao.ambient_occlusion(v, f, bent_normals=True)
    np.testing.assert_array_equal(ao, plain)  # the same AO, bit for bit
    with pytest.raises(objao.InvalidOptionError, match="visibility='cells'"):
        objao.ambient_occlusion(v, f, visibility="sum", bent_normals=True)
    with pytest.raises(objao.InvalidOptionError, match="visibility='cells'"):
        objao.HierarchicalAO(v, f, visibility="bunnell").solve(bent_normals=True)
    with pytest.raises(objao.InvalidOptionError, match="True or False"):
        objao.ambient_occlusion(v, f, bent_normals="yes")
    # the exact method takes the cells when bent normals are asked without a visibility
    ao_e, b_e = objao.ambient_occlusion(v, f, method="exact", bent_normals=True)
    assert np.isfinite(b_e).all() and np.all((ao_e >= 0) & (ao_e <= 1))
    with pytest.raises(ValueError, match="VIS_CELLS"):
        exact_occlusion_sum(v[f], v[:2], np.tile([0, 0, 1.0], (2, 1)), visibility=VIS_SUM,
                            bent=np.empty((2, 3)))


def test_a_vertex_inside_another_part_has_its_normal_as_bent_normal():
    # a vertex inside another closed part has AO 0 and nothing open: every
    # cell-based method gives its normal as its bent normal (the cells alone,
    # which see only front faces, would point it into the part around it),
    # and the vertices outside keep their cells' bent normals
    from objao.procedural import assembly
    v, f = assembly(parts=12, seed=3)
    normals = objao.vertex_normals(v, f)
    for method in ("exact", "hierarchy"):
        ao, bent = objao.ambient_occlusion(v, f, method=method, bent_normals=True)
        buried = ao == 0
        assert buried.sum() > 20, method
        np.testing.assert_allclose(bent[buried], normals[buried], atol=1e-6)
        lean = (bent[~buried] * normals[~buried]).sum(axis=1)
        assert np.mean(lean < 0.999) > 0.2, method  # the open ones do lean
