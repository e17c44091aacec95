"""Form-factor kernels against analytic values and slow references.

Runs under NUMBA_DISABLE_JIT=1 too (CI does), so coverage sees the kernels.
"""
import math

import numpy as np
import pytest

from objao.kernels import (FALLOFF_NONE, FALLOFF_QUADRATIC, FALLOFF_STEP, atan2_branchless,
                           atan2_nonnegative, clip_triangle_to_hemisphere, disc_form_factor, falloff_weight,
                           point_form_factor, polygon_form_factor, triangle_form_factor)
from objao.solver import exact_occlusion_sum

from reference import exact_sum_loop, triangle_form_factor_quadrature
import scenes

UP = (0.0, 0.0, 1.0)


def ff(tri, p=(0, 0, 0), n=UP):
    f, _ = triangle_form_factor(np.asarray(tri, float) - np.asarray(p, float), *n, np.empty((4, 3)))
    return f


def random_triangle(rng):
    tri = rng.normal(size=(3, 3))
    tri[:, 2] += 1.0
    return tri


def test_branch_free_arctangent_matches_libm():
    # atan2_nonnegative (y >= 0) and atan2_branchless stand in for math.atan2
    # in the exact triangles' edge terms and the winding numbers: within a few
    # ulps of pi everywhere, including both sides of the 0.66 switch, the axes
    # and (0, 0)
    rng = np.random.default_rng(4)
    ys = np.concatenate([rng.exponential(size=3000), [0.0, 1.0, 0.66, 1e-300, 5e300]])
    xs = np.concatenate([rng.normal(size=3000) * rng.exponential(size=3000),
                         [0.0, 0.0, 1.0, -1.0, 3.0]])
    ratio = rng.uniform(0.6, 0.72, 2000)  # around the switch, both signs of x
    ys = np.concatenate([ys, ratio, np.ones(2000)])
    xs = np.concatenate([xs, np.ones(2000), -1.0 / ratio])
    for y, x in zip(ys, xs):
        assert abs(atan2_nonnegative(y, x) - math.atan2(y, x)) <= 4.5e-16
        assert abs(atan2_branchless(-y, x) - math.atan2(-y, x)) <= 4.5e-16


def test_triangle_matches_quadrature_on_random_triangles(rng):
    # Quadrature with 90k samples converges as O(1/m^2); triangles are kept at
    # least 0.3 from the receiver so the integrand is smooth: 2e-4 absolute.
    checked = 0
    while checked < 25:
        tri = random_triangle(rng)
        centroid = tri.mean(axis=0)
        if np.linalg.norm(tri, axis=1).min() < 0.3 or np.linalg.norm(centroid) < 0.3:
            continue
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        ref = triangle_form_factor_quadrature(np.zeros(3), n, tri)
        assert ff(tri, n=n) == pytest.approx(ref, abs=2e-4)
        checked += 1


def test_straddling_triangle_is_clipped():
    # A triangle that crosses the tangent plane: clipping is required, the
    # unclipped edge formula is measurably wrong (DESIGN.md: 0.5325 vs 0.5225
    # on its example; here a triangle of our own, checked by quadrature).
    tri = np.array([[-0.6, -0.5, 0.5], [0.9, -0.4, -0.3], [0.1, 0.8, 0.4]])
    tri = tri[::-1] if np.cross(tri[1] - tri[0], tri[2] - tri[0]) @ (-tri[0]) < 0 else tri
    ref = triangle_form_factor_quadrature(np.zeros(3), np.array(UP), tri, m=600)
    clipped = ff(tri)
    unclipped = polygon_form_factor(tri.copy(), 3, *UP)
    assert clipped == pytest.approx(ref, abs=3e-4)
    assert abs(unclipped - ref) > 0.004  # 13x the clipped kernel's tolerance


def same_polygon(got, want):
    """The same corners in the same cyclic order, up to where the cycle starts."""
    got, want = np.asarray(got), np.asarray(want, float)
    return any(np.allclose(np.roll(got, k, axis=0), want, atol=1e-12) for k in range(len(want)))


def test_clip_keeps_only_the_upper_part():
    # heights 2 and -1 put the crossing two thirds of the way from the corner
    # above (t = 2/3, not 1/2 as with heights +-1): clipping at 1 - t, or
    # keeping the lower part, gives other points
    poly = np.empty((4, 3))
    tri = np.array([[0.0, 0, 2], [1, 0, -1], [-1, 0, -1]])
    assert clip_triangle_to_hemisphere(tri, *UP, poly) == 3
    assert same_polygon(poly[:3], [[0, 0, 2], [2 / 3, 0, 0], [-2 / 3, 0, 0]])
    # one corner below: a quadrilateral through the crossings at 1/3 and 2/3
    tri = np.array([[0.0, 0, -1], [1, 0, 2], [-1, 1, 2]])
    assert clip_triangle_to_hemisphere(tri, *UP, poly) == 4
    assert same_polygon(poly[:4], [[1 / 3, 0, 0], [1, 0, 2], [-1, 1, 2], [-1 / 3, 1 / 3, 0]])
    # another normal: the heights along n are what count
    n = np.array([1.0, 2.0, 2.0]) / 3
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]) + 2 * n   # all above
    assert clip_triangle_to_hemisphere(tri, *n, poly) == 3
    assert same_polygon(poly[:3], tri)
    tri = np.array([[0.0, 0, -1], [1, 0, 2], [-1, 0, 2]])
    assert clip_triangle_to_hemisphere(-np.abs(tri), *UP, poly) == 0


def test_back_facing_and_edge_on_triangles_count_zero():
    tri = np.array([[0.0, 0, 1], [1, 0, 1], [0, 1, 1]])  # normal +z: its back faces the origin
    assert ff(tri) == 0.0
    assert ff(tri[::-1]) > 0
    assert ff(np.array([[0.0, 0, 0], [1, 0, 1], [0, 0, 2]])) == 0.0  # plane through the receiver
    assert ff(np.array([[0.0, 0, 1], [0, 0, 1], [1, 1, 1]])) == 0.0  # zero area


@pytest.mark.parametrize("h,r", [(1.0, 1.0), (0.2, 1.0), (3.0, 0.5)])
def test_facing_disc_on_axis(h, r):
    # occlusion r^2 / (h^2 + r^2); a regular 720-gon has relative area deficit
    # 1 - sin(2 pi/N) N / (2 pi) = 1.3e-5, so 5e-5 absolute is ample
    v, f = scenes.disc(r, h)
    got = exact_occlusion_sum(v[f], np.zeros((1, 3)), np.array([UP]))[0]
    assert got == pytest.approx(r * r / (h * h + r * r), abs=5e-5)


@pytest.mark.parametrize("theta", [0.0, 0.5, 1.0])
def test_sphere_above_horizon(theta):
    # occlusion (r/d)^2 cos(theta); a subdivision-4 icosphere's silhouette lies
    # inside the sphere by about 0.05 %: 1 % relative tolerance
    r, d = 0.2, 1.5
    centre = d * np.array([math.sin(theta), 0.0, math.cos(theta)])
    v, f = scenes.sphere(r, centre, subdivisions=4)
    got = exact_occlusion_sum(v[f], np.zeros((1, 3)), np.array([UP]))[0]
    assert got == pytest.approx((r / d) ** 2 * math.cos(theta), rel=0.01)


@pytest.mark.parametrize("H,d", [(1.0, 1.0), (0.3, 1.0), (4.0, 0.5)])
def test_wall_of_height_H(H, d):
    # 1/2 (1 - 1/sqrt(1 + (H/d)^2)) for an infinite wall; a wall 2e4 d wide
    # misses O(d/L) = 1e-4 of it
    v, f = scenes.wall(d, H, 1e4 * d)
    got = exact_occlusion_sum(v[f], np.zeros((1, 3)), np.array([UP]))[0]
    assert got == pytest.approx(0.5 * (1 - 1 / math.sqrt(1 + (H / d) ** 2)), abs=2e-4)


def test_inside_closed_room_sums_to_one(rng):
    # the six inward faces cover every hemisphere exactly once
    v, f = scenes.room(1.0)
    pts = rng.uniform(-0.4, 0.4, size=(20, 3))
    nrm = rng.normal(size=(20, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    np.testing.assert_allclose(exact_occlusion_sum(v[f], pts, nrm), 1.0, atol=1e-9)


def test_open_plane_is_exactly_open():
    v, f = scenes.grid(cells=6)
    nrm = np.tile(UP, (len(v), 1))
    assert np.all(exact_occlusion_sum(v[f], v, nrm) == 0.0)


def test_parallel_sum_equals_serial_loop(rng):
    v, f = scenes.sphere_above_plane(cells=6, subdivisions=1)
    tri = v[f]
    idx = rng.choice(len(v), 30, replace=False)
    nrm = rng.normal(size=(30, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    pts = v[idx] + 1e-3 * nrm
    fast = exact_occlusion_sum(tri, pts, nrm)
    slow = exact_sum_loop(tri, pts, nrm, triangle_form_factor)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-15)


def test_far_field_kernels_converge_to_exact():
    # a small square (two triangles) facing the receiver at distance 1: the
    # point kernel over-estimates by about A / (pi d^2) = 0.3 % on the axis
    # (the exact value is a / (d^2 + a) for a disc); the disc kernel is exact on the axis
    # of a disc and never exceeds 1
    s = 0.05
    tri = np.array([[[-s, -s, 1.0], [s, s, 1.0], [s, -s, 1.0]],
                    [[-s, -s, 1.0], [-s, s, 1.0], [s, s, 1.0]]])
    exact = ff(tri[0]) + ff(tri[1])
    area = (2 * s) ** 2
    point = point_form_factor(0.0, 0.0, 1.0, area, 0.0, 0.0, -1.0, *UP)
    assert point == pytest.approx(exact, rel=5e-3)
    assert point > exact
    for h in (1e-3, 0.1, 1.0):
        disc = disc_form_factor(0.0, 0.0, h, math.pi, 0.0, 0.0, -1.0, *UP)
        assert disc == pytest.approx(1 / (h * h + 1), rel=1e-12)
        assert disc <= 1.0
    assert point_form_factor(0.0, 0.0, 1.0, area, 0.0, 0.0, 1.0, *UP) == 0.0  # facing away


def test_falloff_weights():
    assert falloff_weight(5.0, 1.0, FALLOFF_NONE) == 1.0
    assert falloff_weight(0.5, 1.0, FALLOFF_STEP) == 1.0
    assert falloff_weight(1.0, 1.0, FALLOFF_STEP) == 0.0
    assert falloff_weight(0.5, 1.0, FALLOFF_QUADRATIC) == pytest.approx(0.75)
    assert falloff_weight(2.0, 1.0, FALLOFF_QUADRATIC) == 0.0


def test_hidden_means_a_narrow_element_in_front_of_a_full_cell():
    # the culling test of the walk, against the cell layout worked out by hand:
    # with 4 rings x 12 sectors, the direction (sin 20 deg, 0, cos 20 deg) in the
    # receiver's frame lands on the disc at rho^2 = sin^2 20 = 0.117 (ring 0)
    # and azimuth 0 (sector 0), so in cell 0
    from objao.kernels import cell_capacity
    from objao.solver import HIDDEN_RADIUS, _hidden
    capacity = np.asarray(cell_capacity(4, 12))
    cov = np.zeros((1, 48))  # one receiver's cells, row 0
    frame = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # tangent x, bitangent y, normal z
    d = (math.sin(math.radians(20)), 0.0, math.cos(math.radians(20)))
    assert not _hidden(cov, 0, capacity, *d, 0.1, *frame, 4, 12)
    cov[0, 0] = capacity[0]  # full, exactly
    assert _hidden(cov, 0, capacity, *d, 0.1, *frame, 4, 12)
    assert not _hidden(cov, 0, capacity, *d, HIDDEN_RADIUS, *frame, 4, 12)  # too wide to hide
    cov[0, 0] = 0.999 * capacity[0]
    assert not _hidden(cov, 0, capacity, *d, 0.1, *frame, 4, 12)
    cov[0, 1] = capacity[1]  # a neighbour full does not hide it
    assert not _hidden(cov, 0, capacity, *d, 0.1, *frame, 4, 12)


def test_angle_weighted_normal_sum_matches_plain_loops():
    # a mesh with a zero-area face, a needle and an unused vertex
    from objao.geometry import _angle_weighted_sum
    from reference import angle_weighted_normal_sum
    rng = np.random.default_rng(3)
    v = rng.normal(size=(40, 3))
    f = rng.integers(0, 39, size=(70, 3))
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    v[f[0, 2]] = 0.5 * (v[f[0, 0]] + v[f[0, 1]])  # collinear corners: zero area
    v[f[1, 2]] = v[f[1, 0]] + 1e-7 * (v[f[1, 1]] - v[f[1, 0]]) + [0, 0, 1e-9]  # a needle
    out = np.zeros_like(v)
    _angle_weighted_sum(v, f, out)
    # acos of a cosine rounded near 1 (the needle's small corner) is off by up
    # to ~sqrt(2 * 1e-16) = 1.5e-8 rad in the reference, hence the atol
    np.testing.assert_allclose(out, angle_weighted_normal_sum(v, f), rtol=1e-9, atol=5e-8)
    assert np.all(out[39] == 0.0)  # vertex 39 is used by no face
