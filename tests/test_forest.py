"""A forest of several trees walked at once gives each tree's walk alone, bit for bit."""
import numpy as np
import pytest

from objao.geometry import vertex_normals, vertex_tangents
from objao.hierarchy import build_hierarchy, refit
from objao.kernels import FALLOFF_NONE, FALLOFF_QUADRATIC
from objao.procedural import assembly
from objao.solver import VIS_CELLS, hierarchy_occlusion
from objao.solver.forest import Forest, forest_pair_cells, placed_receivers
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


def _pose(rng):
    q, _r = np.linalg.qr(rng.normal(size=(3, 3)))
    return np.concatenate([q, rng.normal(size=(3, 1)) * 0.2], axis=1)


@pytest.mark.parametrize("falloff", [FALLOFF_NONE, FALLOFF_QUADRATIC])
def test_forest_pair_cells_are_each_tree_walked_alone(parts, falloff):
    # pairs of different receivers (parts' vertices, some a subset, one pair
    # of 1 receiver, one of none), each moved into its tree's frame by its own
    # rigid motion; a tree twice, in another order; under a distance falloff
    # (polygon nodes then opened as other nodes) too
    rng = np.random.default_rng(2)
    pairs = [(0, 3, None), (2, 0, None), (1, 5, slice(3, 40)), (0, 3, slice(0, 1)),
             (4, 1, slice(0, 0)), (6, 2, None)]
    forest = Forest([(h, d) for _, _, h, d in parts])
    max_distance = 0.0 if falloff == FALLOFF_NONE else 0.8
    seen, counts = [], []
    for receiving, _, rows in pairs:
        rv, rf = parts[receiving][0], parts[receiving][1]
        n = vertex_normals(rv, rf)
        t = vertex_tangents(rv, rf, n)
        order = morton_order(rv + 1e-3 * n)
        order = order if rows is None else order[rows]
        m = _pose(rng)
        p = rv[order] @ m[:, :3].T + m[:, 3] + 1e-3 * (n[order] @ m[:, :3].T)
        seen.append((p, n[order] @ m[:, :3].T, t[order] @ m[:, :3].T))
        counts.append(len(order))
    got = forest_pair_cells(forest, [tree for _, tree, _ in pairs],
                            *(np.concatenate([s[k] for s in seen]) for k in range(3)), counts,
                            opening_eps=4.0, rings=4, sectors=12, splat=False,
                            max_distance=max_distance, falloff_mode=falloff)
    assert got.shape == (sum(counts), 48)
    parts_of = np.split(got, np.cumsum(counts)[:-1])
    # most pairs cover some cells (within max_distance, where it is set)
    assert sum(c.sum() > 0 for c in parts_of) >= 3
    for (_, tree, _), (p, n, t), cells in zip(pairs, seen, parts_of):
        _, _, h, d = parts[tree]
        alone = np.zeros((len(p), 48), dtype=np.float32)
        if len(p):
            hierarchy_occlusion(h, d, p, n, opening_eps=4.0, visibility=VIS_CELLS, tangents=t,
                                cells_out=alone, rings=4, sectors=12, order=np.arange(len(p)),
                                splat=False, max_distance=max_distance, falloff_mode=falloff)
        np.testing.assert_array_equal(cells, alone)


def test_placed_receivers_are_the_pose_applied_row_by_row():
    # the pose, then the offset along the turned normal; a row's numbers are
    # the same placed alone, among others or in another order (bit for bit),
    # which a scene relies on when it walks only some receivers again
    rng = np.random.default_rng(4)
    x, nrm, tan = (rng.normal(size=(37, 3)) for _ in range(3))
    offsets = rng.uniform(0, 1e-3, size=37)
    poses = np.stack([_pose(rng), _pose(rng)])
    rows = np.arange(37)
    which = rows % 2
    p, n, t = placed_receivers(x, nrm, tan, offsets, rows, which, poses)
    r, s = poses[which, :, :3], poses[which, :, 3]
    np.testing.assert_allclose(n, np.einsum("kij,kj->ki", r, nrm), rtol=0, atol=1e-14)
    np.testing.assert_allclose(t, np.einsum("kij,kj->ki", r, tan), rtol=0, atol=1e-14)
    np.testing.assert_allclose(p, np.einsum("kij,kj->ki", r, x) + s + offsets[:, None] * n,
                               rtol=0, atol=1e-14)
    some = np.array([30, 2, 17])
    q = placed_receivers(x, nrm, tan, offsets, some, which[some], poses)
    for full, part in zip((p, n, t), q):
        np.testing.assert_array_equal(part, full[some])
