"""The per-frame geometry of a deforming mesh (normals, tangents, bounds, the
packet order), compiled: each against a plain reference or numpy, and the
packet order shown not to matter to the searches that take it."""
import numpy as np
import pytest

from objao.geometry import (bounding_diagonal, box_corners, offset_floor, vertex_normals,
                            vertex_tangents)
from objao.hierarchy import build_hierarchy, refit
from objao.solver.packets import morton_order, order_of_subset
from objao.solver.segments import rays_escape, surface_above
from reference import first_edge_tangents, ray_hits_brute_force
from scenes import sphere


def _awkward_mesh():
    # a sphere, plus an unused vertex, a zero-area face and a vertex whose
    # first edge lies along its normal (its tangent falls back to the helper)
    v, f = sphere(subdivisions=3)
    v = np.vstack([v, [[3.0, 0.0, 0.0], [0.0, 0.0, 2.0], [0.0, 0.0, 2.5], [5.0, 5.0, 5.0]]])
    k = len(v) - 4
    f = np.vstack([f, [[k + 1, k + 2, k], [k, k, k + 1]]])
    return v, f


def test_tangents_match_the_plain_loops():
    v, f = _awkward_mesh()
    n = vertex_normals(v, f)
    n[-3] = (0.0, 0.0, 1.0)   # its first edge (to the next point up) along the normal
    t = vertex_tangents(v, f, n)
    # the same operations in another order of loops: to rounding (1e-15),
    # and orthogonal unit vectors
    np.testing.assert_allclose(t, first_edge_tangents(v, f, n), rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-14)
    assert np.abs(np.einsum("ij,ij->i", t, n)).max() < 1e-14


def test_tangents_turn_with_the_mesh():
    v, f = sphere(subdivisions=2)
    rot, _ = np.linalg.qr(np.random.default_rng(4).normal(size=(3, 3)))
    n = vertex_normals(v, f)
    moved = vertex_tangents(v @ rot.T + [1.0, -2.0, 0.5], f, n @ rot.T)
    np.testing.assert_allclose(moved, vertex_tangents(v, f, n) @ rot.T, atol=1e-12)


def test_bounds_match_numpy():
    rng = np.random.default_rng(5)
    for points in (rng.normal(size=(1, 3)), rng.normal(size=(97, 3)) * [1.0, 1e-8, 3e6]):
        lo, hi = box_corners(points)
        assert np.array_equal(lo, points.min(axis=0)) and np.array_equal(hi, points.max(axis=0))
        diagonal = float(np.linalg.norm(np.ptp(points, axis=0)))
        assert bounding_diagonal(points) == (diagonal if diagonal > 0 else 1.0)
        corners = points[::2] + 0.25
        centre = 0.5 * (corners.min(axis=0) + corners.max(axis=0))
        extent = np.abs(points - centre).max() + np.abs(corners - centre).max()
        assert offset_floor(points, corners) == 8 * float(np.finfo(np.float32).eps) * extent
    with pytest.raises(ValueError):
        box_corners(np.zeros((0, 3)))


def test_normals_unit_and_their_fallbacks():
    v, f = _awkward_mesh()
    n = vertex_normals(v, f)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert np.array_equal(n[-1], [0.0, 0.0, 1.0])   # used by no face
    # on the sphere the normals point outwards, to the discretisation (level 3)
    radial = v[:-4] / np.linalg.norm(v[:-4], axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", n[:-4], radial).min() > 0.99


def test_order_of_subset_keeps_the_sequence():
    rng = np.random.default_rng(6)
    points = rng.random((300, 3))
    order = morton_order(points)
    subset = np.sort(rng.choice(300, 120, replace=False))
    sub = order_of_subset(order, subset, 300)
    assert sorted(sub.tolist()) == list(range(120))
    assert np.array_equal(subset[sub], order[np.isin(order, subset)])


def test_searches_do_not_depend_on_the_packet_order():
    v, f = sphere(subdivisions=3)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    n = vertex_normals(v, f)
    # inwards, the sphere's far side lies about 2 radii away (a segment
    # through an antipodal vertex exactly may pass between its triangles)
    start, reach = 1e-3, np.full(len(v), 3.0)
    shuffled = np.random.default_rng(7).permutation(len(v))
    base = surface_above(h, d, v, -n, start, reach)
    assert np.isfinite(base).mean() > 0.9
    assert np.abs(base[np.isfinite(base)] - 2.0).max() < 0.01
    assert np.array_equal(base, surface_above(h, d, v, -n, start, reach, order=shuffled))
    out = v + 1e-3 * n
    assert rays_escape(h, d, out, n, 4.0).all()
    assert not rays_escape(h, d, out, -n, 4.0).any()
    assert np.array_equal(rays_escape(h, d, out, n, 4.0, order=shuffled),
                          rays_escape(h, d, out, n, 4.0))


def test_the_offset_search_casts_the_escape_rays_too():
    # the knight is one closed part with hollows: rays from some receivers meet
    # the knight again, the others leave it. The search's distances are the
    # same to the last bit with the rays cast beside it; a ray it says escapes
    # meets nothing from the receiver, lifted as the clamp lifts it (brute
    # force), and it says so of the same receivers as the inside test's own
    # rays but for grazing ones (the hit tests are widened the same way)
    from objao.geometry import clamp_offsets, offset_search_start
    from objao.io import bundled_file, load_mesh
    from objao.solver.winding import escape_reach, inside_factor, winding_numbers
    mesh = load_mesh(bundled_file("knight.off"))
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    n = vertex_normals(v, f)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    reach = escape_reach(h, d)
    assert reach == 4.0 * d.radius[0]
    offset = np.full(len(v), 2e-3 * bounding_diagonal(v))
    floor = offset_floor(v, v[f])
    start = offset_search_start(offset.max(), floor)
    order = morton_order(v)
    alone = surface_above(h, d, v, n, start, 2.0 * offset, order=order)
    found, escaped = surface_above(h, d, v, n, start, 2.0 * offset, order=order,
                                   escape_reach=reach)
    assert np.array_equal(found, alone)
    lifted = clamp_offsets(offset, found, floor)
    points = v + lifted[:, None] * n
    own = rays_escape(h, d, points, n, reach, order=order)
    assert 0.5 < escaped.mean() < 0.99  # both kinds are here
    assert np.array_equal(escaped, own) or (escaped != own).mean() < 0.005
    tri = v[f]
    left = np.flatnonzero(escaped)[::7]
    assert not ray_hits_brute_force(tri, points[left], n[left], reach, 0.0).any()
    # what stopped the others lies on the ray from the search's start on (but
    # for a ray that only grazes an edge, which the widened test stops)
    stopped = np.flatnonzero(~escaped)[::3]
    met = ray_hits_brute_force(tri, v[stopped] + start * n[stopped], n[stopped],
                               2.0 * offset[stopped].max() + reach - start, 0.0)
    assert (~met).sum() <= 0.01 * len(stopped), stopped[~met]
    # the inside test gives the same inside factors either way
    by_search = winding_numbers(h, d, points, order=order, escaped=escaped)
    by_rays = winding_numbers(h, d, points, order=order, directions=n)
    np.testing.assert_array_equal(inside_factor(by_search), inside_factor(by_rays))
