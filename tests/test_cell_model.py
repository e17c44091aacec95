"""objao bench cell-model: the per-part covers against "exact" with cells, and
each combination rule against a plain loop and its limits."""
import io

import numpy as np
import pytest

from objao.bench.cell_model import (cell_model_study, combine_layers, combine_sum, combine_union,
                                    part_covers, slot_occlusion)
from objao.geometry import mesh_parts, vertex_normals, vertex_tangents
from objao.kernels import cell_layout
from objao.procedural import _box, concatenate
from objao.solver import VIS_CELLS, exact_occlusion_sum

CAPACITY = np.asarray(cell_layout().capacity)


@pytest.fixture(scope="module")
def stacked():
    """Three thin boxes over a floor (four parts), receivers on the floor's top."""
    parts = [_box([2.0, 2.0, 0.05], [0.0, 0.0, -0.025], max_edge=0.25)]
    for k, (x, z) in enumerate(((0.0, 0.3), (0.2, 0.55), (-0.3, 0.8))):
        parts.append(_box([0.8, 0.8, 0.04], [x, 0.1 * k, z], max_edge=0.2))
    v, f = concatenate(parts)
    n = vertex_normals(v, f)
    top = np.flatnonzero((np.abs(v[:, 2]) < 1e-9) & (np.abs(v[:, 0]) < 0.9)
                         & (np.abs(v[:, 1]) < 0.9))
    points = v[top] + 1e-4 * n[top]
    face_part, _ = mesh_parts(v, f)
    return v[f], face_part, points, n[top], vertex_tangents(v, f, n)[top]


def test_the_sum_rule_is_exact_with_cells(stacked):
    """Summed over parts and capped, the covers are "exact"'s with cells: the
    same clipped polygons laid into the same cells (to rounding of the sums'
    order)."""
    tri, face_part, points, normals, tangents = stacked
    cover, _ = part_covers(tri, face_part, points, normals, tangents)
    exact = exact_occlusion_sum(tri, points, normals, visibility=VIS_CELLS, tangents=tangents)
    assert exact.max() > 0.2  # the stack occludes the floor: a test with something in it
    np.testing.assert_allclose(combine_sum(cover, CAPACITY), exact, atol=1e-12)


def test_depth_is_the_cover_weighted_distance(stacked):
    """A part's depth in a cell lies between its nearest and farthest triangle
    centre from the receiver."""
    tri, face_part, points, normals, tangents = stacked
    cover, depth = part_covers(tri, face_part, points, normals, tangents)
    centres = tri.mean(axis=1)
    for r in range(0, len(points), 7):
        dist = np.linalg.norm(centres - points[r], axis=1)
        for p in range(cover.shape[1]):
            held = cover[r, p] > 0
            if held.any():
                mean = depth[r, p, held] / cover[r, p, held]
                own = dist[face_part == p]
                assert own.min() - 1e-12 <= mean.min() and mean.max() <= own.max() + 1e-12


def _plain_layers(cover, depth, capacity, rho):
    out = np.zeros(cover.shape[0])
    for r in range(cover.shape[0]):
        for c in range(cover.shape[2]):
            held = [(depth[r, p, c] / cover[r, p, c], cover[r, p, c] / capacity[c])
                    for p in range(cover.shape[1]) if cover[r, p, c] > 0]
            held.sort()
            occ, layer, base = 0.0, 0.0, None
            for d, share in held:
                if base is not None and d > rho * base:
                    occ += min(layer, 1.0) * (1.0 - occ)
                    layer, base = 0.0, None
                if base is None:
                    base = d
                layer += share
            if held:
                occ += min(layer, 1.0) * (1.0 - occ)
            out[r] += capacity[c] * min(occ, 1.0)
    return out


def test_rules_equal_plain_loops():
    """Sum, union and layers against plain Python over random covers, with
    parts that hold nothing in some cells."""
    rng = np.random.default_rng(3)
    cover = rng.uniform(0.0, 0.03, size=(6, 5, 48)) * (rng.random((6, 5, 48)) < 0.6)
    depth = cover * rng.uniform(0.5, 4.0, size=cover.shape)
    plain_sum = np.array([sum(min(cover[r, :, c].sum(), CAPACITY[c]) for c in range(48))
                          for r in range(6)])
    plain_union = np.array([sum(CAPACITY[c] * (1 - np.prod([1 - min(a / CAPACITY[c], 1.0)
                                                            for a in cover[r, :, c]]))
                                for c in range(48)) for r in range(6)])
    np.testing.assert_allclose(combine_sum(cover, CAPACITY), plain_sum, rtol=1e-12)
    np.testing.assert_allclose(combine_union(cover, CAPACITY), plain_union, rtol=1e-12)
    for rho in (1.2, 1.5, 3.0):
        np.testing.assert_allclose(combine_layers(cover, depth, CAPACITY, rho),
                                   _plain_layers(cover, depth, CAPACITY, rho), rtol=1e-12)


def test_layers_reach_sum_and_union(stacked):
    """One layer for all (rho beyond every depth ratio) is the sum rule; a layer
    per part (rho below 1) is the union."""
    tri, face_part, points, normals, tangents = stacked
    cover, depth = part_covers(tri, face_part, points, normals, tangents)
    np.testing.assert_allclose(combine_layers(cover, depth, CAPACITY, 1e9),
                               combine_sum(cover, CAPACITY), atol=1e-12)
    np.testing.assert_allclose(combine_layers(cover, depth, CAPACITY, 0.5),
                               combine_union(cover, CAPACITY), atol=1e-12)
    # stacked plates over a floor: the union leaves more open than the sum
    assert (combine_union(cover, CAPACITY) < combine_sum(cover, CAPACITY) - 1e-3).any()


def test_slots_for_every_part_equal_layers(stacked):
    """With a slot for every part, the streaming slots hold each part's cover
    and depth whole, in any order of the triangles: the layers rule."""
    tri, face_part, points, normals, tangents = stacked
    cover, depth = part_covers(tri, face_part, points, normals, tangents)
    layers = combine_layers(cover, depth, CAPACITY, 1.5)
    order = np.random.default_rng(0).permutation(len(tri))
    for o in (None, order):
        np.testing.assert_allclose(slot_occlusion(tri, face_part, points, normals, tangents,
                                                  4, 1.5, order=o), layers, atol=1e-12)
    # fewer slots than parts: still occlusion in [0, 1]
    few = slot_occlusion(tri, face_part, points, normals, tangents, 1, 1.5)
    assert np.all((few >= 0) & (few <= 1))


def test_one_part_is_the_same_under_every_rule():
    """A single concave part (a V of two tessellated sheets): no rule has
    parts to set apart."""
    sheet = np.array([[x, y, 0.0] for y in np.linspace(0, 1, 6) for x in np.linspace(0, 1, 6)])
    quads = [(i + 6 * j, i + 1 + 6 * j, i + 7 + 6 * j, i + 6 + 6 * j)
             for j in range(5) for i in range(5)]
    f_half = np.array([(a, b, c) for a, b, c, d in quads] + [(a, c, d) for a, b, c, d in quads])
    wall = sheet[:, [0, 2, 1]] * [1, 1, 1]  # the x-z plane, y = 0
    v = np.vstack([sheet, wall])
    f = np.vstack([f_half, f_half[:, ::-1] + len(sheet)])
    n = vertex_normals(v, f)
    face_part, _ = mesh_parts(v, f)
    assert face_part.max() == 0  # welded along x: one part
    pick = np.flatnonzero(v[:len(sheet), 1] > 0.1)
    points = v[pick] + 1e-4 * n[pick]
    tangents = vertex_tangents(v, f, n)[pick]
    cover, depth = part_covers(v[f], face_part, points, n[pick], tangents)
    base = combine_sum(cover, CAPACITY)
    assert base.max() > 0.05
    for occ in (combine_union(cover, CAPACITY), combine_layers(cover, depth, CAPACITY, 1.5),
                slot_occlusion(v[f], face_part, points, n[pick], tangents, 2, 1.5)):
        np.testing.assert_allclose(occ, base, atol=1e-12)


def test_study_rows_on_a_hard_scene(tmp_path, monkeypatch):
    """The study end to end on a small receiver sample: a row per rule, MAE
    within reach of the reference (the stacked plates' default walk is about
    0.012 from it)."""
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    rows = cell_model_study(["stacked-plates"], ["sum", "part-union", "slots:2:1.5"],
                            receivers=60, out=out)
    assert [r["rule"] for r in rows] == ["sum", "part-union", "slots:2:1.5"]
    assert all(0.0 < r["mae"] < 0.05 for r in rows)
    assert "part-union" in out.getvalue()
