"""A forest of several trees walked at once gives each tree's walk alone, bit for bit."""
import numpy as np
import pytest

from objao.geometry import vertex_normals, vertex_tangents
from objao.hierarchy import build_hierarchy, refit
from objao.kernels import FALLOFF_NONE, FALLOFF_QUADRATIC
from objao.procedural import assembly
from objao.solver import VIS_CELLS, hierarchy_occlusion
from objao.solver.forest import Forest, forest_cells
from objao.solver.packets import morton_order
from objao.bench.rigid_scene import split_parts


@pytest.fixture(scope="module")
def parts():
    # boxes (flat faces: polygon nodes) and cylinders that touch and interpenetrate
    v, f = assembly(parts=7, seed=5)
    out = []
    for pv, pf, _ in split_parts(v, f):
        h = build_hierarchy(pv, pf)
        out.append((pv, pf, h, refit(h, pv)))
    return out


@pytest.mark.parametrize("falloff", [FALLOFF_NONE, FALLOFF_QUADRATIC])
def test_forest_cells_are_each_tree_walked_alone(parts, falloff):
    # receivers of one part, each tree seeing them moved by its own rigid
    # motion; a subset of the trees, one twice, in another order; under a
    # distance falloff (polygon nodes then opened as other nodes) too
    rng = np.random.default_rng(2)
    rv, rf = parts[0][0], parts[0][1]
    n = vertex_normals(rv, rf)
    t = vertex_tangents(rv, rf, n)
    p = rv + 1e-3 * n
    order = morton_order(p)
    trees = [3, 0, 5, 3, 1]
    moved = []
    for _ in trees:
        q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
        shift = rng.normal(size=3) * 0.2
        moved.append((p @ q.T + shift, n @ q.T, t @ q.T))
    forest = Forest([(h, d) for _, _, h, d in parts])
    max_distance = 0.0 if falloff == FALLOFF_NONE else 0.8
    got = forest_cells(forest, trees, np.stack([m[0] for m in moved]),
                       np.stack([m[1] for m in moved]), np.stack([m[2] for m in moved]), order,
                       opening_eps=4.0, rings=4, sectors=12, splat=False,
                       max_distance=max_distance, falloff_mode=falloff)
    assert got.shape == (len(trees), len(p), 48)
    # most trees cover some cells (within max_distance, where it is set)
    assert (got.sum(axis=(1, 2)) > 0).sum() >= 3
    for k, tree in enumerate(trees):
        _, _, h, d = parts[tree]
        alone = np.empty((len(p), 48), dtype=np.float32)
        hierarchy_occlusion(h, d, moved[k][0], moved[k][1], opening_eps=4.0, visibility=VIS_CELLS,
                            tangents=moved[k][2], cells_out=alone, rings=4, sectors=12,
                            order=order, splat=False, max_distance=max_distance,
                            falloff_mode=falloff)
        np.testing.assert_array_equal(got[k], alone)
