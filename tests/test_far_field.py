"""The far-field node term: a flat part taken exactly plus the SH of the rest.

References: the projected area summed directly over a node's triangles, and the
exact sum of clipped triangle form factors (``exact_occlusion_sum``).
"""
import math

import numpy as np
import pytest
import trimesh

import objao
from objao.hierarchy import build_hierarchy, refit
from objao.kernels import node_projected_area, sh_projected_area
from objao.solver import VIS_SUM, exact_occlusion_sum, hierarchy_occlusion

from conftest import shared_mesh


def _directions(count, seed=0):
    w = np.random.default_rng(seed).normal(size=(count, 3))
    return w / np.linalg.norm(w, axis=1, keepdims=True)


def _subtree_triangles(h, node):
    if h.child_count[node] == 0:
        return list(range(h.tri_start[node], h.tri_start[node] + h.tri_count[node]))
    out = []
    for c in range(h.child_start[node], h.child_start[node] + h.child_count[node]):
        out += _subtree_triangles(h, c)
    return out


def _direct_projected_area(area, normal, w, two_sided=False):
    """sum_i A_i max(0, -n_i . w) (two-sided: |n_i . w|), one row per direction."""
    dots = -(w @ normal.T)
    return (area[None, :] * (np.abs(dots) if two_sided else np.maximum(dots, 0.0))).sum(axis=1)


def _flat_plate():
    """A planar grid, its vertices jittered within the plane z = 0.3 x - 0.2 y."""
    xs, ys = np.meshgrid(np.linspace(-1, 1, 17), np.linspace(-1, 1, 13), indexing="ij")
    rng = np.random.default_rng(4)
    x = xs.ravel() + rng.uniform(-0.03, 0.03, xs.size)
    y = ys.ravel() + rng.uniform(-0.03, 0.03, xs.size)
    v = np.column_stack([x, y, 0.3 * x - 0.2 * y])
    idx = np.arange(xs.size).reshape(xs.shape)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    f = np.vstack([np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
                   np.column_stack([a.ravel(), c.ravel(), d.ravel()])])
    return v, f


@pytest.mark.parametrize("two_sided", [False, True])
def test_flat_cluster_is_exact_in_every_direction(two_sided):
    # a flat cluster's projected area is |N| max(0, t), t = -N.w / |N|: zero at
    # grazing and behind, where nine SH terms alone give 0.094 |N| and 0.0625 |N|
    v, f = _flat_plate()
    h = build_hierarchy(v, f)
    d = refit(h, v)
    unit = d.normal_sum[0] / np.linalg.norm(d.normal_sum[0])
    # random directions, and exactly grazing and exactly behind ones
    helper = np.cross(unit, [1.0, 0.0, 0.0])
    helper /= np.linalg.norm(helper)
    grazing = [math.cos(a) * helper + math.sin(a) * np.cross(unit, helper)
               for a in np.linspace(0, 2 * math.pi, 16, endpoint=False)]
    w = np.vstack([_directions(300), grazing, [unit, -unit]])
    for node in range(h.node_count):
        tris = _subtree_triangles(h, node)
        true = _direct_projected_area(d.tri_area[tris], d.tri_normal[tris], w, two_sided)
        ours = np.array([node_projected_area(d.sh_residual, d.flat_normal, node, *x, two_sided)
                         for x in w])
        # rounding only: the residual of an exactly flat cluster is zero
        np.testing.assert_allclose(ours, true, atol=1e-9 * d.area[node])
    # the nine SH terms alone are not exact there (so this test can tell them apart)
    sh_only = np.array([sh_projected_area(d.sh, 0, *x, two_sided) for x in grazing])
    assert sh_only.min() > 0.05 * np.linalg.norm(d.normal_sum[0])


def _cap(half_angle_deg):
    m = trimesh.creation.icosphere(subdivisions=4)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    f = f[v[f].mean(axis=1)[:, 2] > math.cos(math.radians(half_angle_deg))]
    used = np.unique(f)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    return v[used], remap[f]


# worst case over 4000 directions, measured: 20 degrees 0.033 A (mean 0.0048 A),
# 45 degrees 0.019 A (0.0048 A), 90 degrees 0.0014 A (0.0002 A); the bounds are
# about 1.25x those. The error left is the residual's bands 3 and up: the kink
# smeared over the cone of normals, largest where that cone is 10-30 degrees.
@pytest.mark.parametrize("half_angle, max_error, mean_error",
                         [(20, 0.042, 0.006), (45, 0.024, 0.006), (90, 0.002, 0.0003)])
def test_curved_cluster_against_the_direct_sum(half_angle, max_error, mean_error):
    v, f = _cap(half_angle)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    w = _directions(4000, seed=1)
    tris = _subtree_triangles(h, 0)
    true = _direct_projected_area(d.tri_area[tris], d.tri_normal[tris], w)
    ours = np.array([node_projected_area(d.sh_residual, d.flat_normal, 0, *x) for x in w])
    err = np.abs(ours - true) / d.area[0]
    assert err.max() <= max_error
    assert err.mean() <= mean_error


def _walk_against_exact_sum(name, eps_values, receivers=1000):
    path, _ = shared_mesh(name)
    m = objao.load_mesh(path)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    n = objao.vertex_normals(v, f)
    pick = np.sort(np.random.default_rng(0).choice(len(v), receivers, replace=False))
    p = v[pick] + 1e-4 * np.linalg.norm(np.ptp(v, axis=0)) * n[pick]
    exact = exact_occlusion_sum(v[f], p, n[pick], visibility=VIS_SUM)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    out = {}
    for eps in eps_values:
        occ, _ = hierarchy_occlusion(h, d, p, n[pick], opening_eps=eps, visibility=VIS_SUM)
        out[eps] = (float(np.abs(occ - exact).mean()), float((occ - exact).mean()))
    return out


# The plain sum (no cells) on both sides, so that the far field alone is
# compared. Measured on 2000 receivers at eps 8, MAE (bias): igea 0.00042
# (-0.00029), rocker-arm 0.00146 (+0.00059); before the flat part was taken
# out, 0.0038 (+0.0035) and 0.0026 (+0.0007), always too much occlusion.
@pytest.mark.parametrize("name, mae_at_8", [("igea.ply", 0.001), ("rocker-arm.obj", 0.002)])
def test_walk_converges_to_the_exact_sum(name, mae_at_8):
    err = _walk_against_exact_sum(name, (8.0, 32.0, 128.0))
    assert err[8.0][0] <= mae_at_8
    assert abs(err[8.0][1]) <= 0.001
    # converging: each 4x of the knob at least halves the error
    assert err[32.0][0] <= 0.5 * err[8.0][0]
    assert err[128.0][0] <= 0.5 * err[32.0][0]
