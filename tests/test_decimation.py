"""The decimation levels: the matching kernel against a plain reference, its
quadrics against their definition, and the clusters' promises (connected,
bounded, inside one part, the same wherever the mesh lies)."""
import os

import numpy as np
import pytest
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import objao
from objao.hierarchy import build_hierarchy
from objao.hierarchy.decimation import (LENGTH_WEIGHT, MAX_ROUNDS, cluster_quadrics,
                                        decimation_levels, matching_clusters, vertex_quadrics)

import reference_decimation as ref
import scenes


def _knight():
    from conftest import DATA
    m = objao.load_mesh(os.path.join(DATA, "knight.off"))
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _sphere():
    m = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)


def _two_parts():
    # a box beside a sphere: two parts that no cluster may join
    a = trimesh.creation.box(extents=(1.0, 0.6, 0.3)).subdivide().subdivide()
    b = trimesh.creation.icosphere(subdivisions=2)
    b.apply_translation([2.0, 0.0, 0.0])
    m = trimesh.util.concatenate([a, b])
    return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)


def _fan():
    # every face's first corner the hub, all rim costs tied: the passes of
    # mutual choices stall on it (one pair a pass) and the sweep ends the round
    v, f = scenes.disc(1.0, 0.0, segments=120)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


MESHES = {"knight": _knight, "sphere": _sphere, "two-parts": _two_parts, "fan": _fan}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_matching_equals_the_plain_reference(name):
    v, f = MESHES[name]()
    q = vertex_quadrics(v, f)
    target = len(v) // 4
    rep, centres, rounds, _ = matching_clusters(v, f, q, target, LENGTH_WEIGHT)
    want_rep, want_centres = ref.matching_clusters(v, f, q, target, LENGTH_WEIGHT)
    # the same arithmetic in the same order: the same clusters and centres
    np.testing.assert_array_equal(rep, want_rep)
    keep = np.unique(rep)
    np.testing.assert_array_equal(centres[keep], want_centres[keep])
    assert 1 <= rounds <= MAX_ROUNDS


def test_quadrics_measure_the_squared_distance_to_the_planes():
    v, f = _knight()
    q = vertex_quadrics(v, f)
    np.testing.assert_allclose(q, ref.vertex_quadrics(v, f), rtol=1e-12, atol=1e-15)
    # Q_v(x) = sum over v's faces of area * (distance of x to the face's plane)^2
    rng = np.random.default_rng(5)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    area = 0.5 * np.linalg.norm(n, axis=1)
    unit = n / np.linalg.norm(n, axis=1, keepdims=True)
    for vertex in rng.choice(len(v), 20, replace=False):
        faces = np.flatnonzero((f == vertex).any(axis=1))
        x = v[vertex] + rng.normal(scale=0.1, size=3)
        dist = ((x - v[f[faces, 0]]) * unit[faces]).sum(axis=1)
        a, b, c, d, e, g, h, i, j, k = q[vertex, :10]
        value = (a * x[0] ** 2 + 2 * b * x[0] * x[1] + 2 * c * x[0] * x[2] + 2 * d * x[0]
                 + e * x[1] ** 2 + 2 * g * x[1] * x[2] + 2 * h * x[1] + i * x[2] ** 2
                 + 2 * j * x[2] + k)
        assert value == pytest.approx((area[faces] * dist ** 2).sum(), rel=1e-9, abs=1e-15)
        assert q[vertex, 10] == pytest.approx(area[faces].sum() / 3.0, rel=1e-12)


def _edge_graph(f):
    return np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])


@pytest.mark.parametrize("name", ["knight", "sphere", "two-parts", "fan", "bunny"])
def test_clusters_are_connected_bounded_and_inside_one_part(name):
    if name == "bunny":
        from conftest import shared_mesh
        m = objao.load_mesh(shared_mesh("stanford-bunny.obj")[0])
        v, f = np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)
    else:
        v, f = MESHES[name]()
    q = vertex_quadrics(v, f)
    target = len(v) // 4
    rep, _, rounds, _ = matching_clusters(v, f, q, target, LENGTH_WEIGHT)
    e = _edge_graph(f)
    # the mesh's edges inside a cluster join all of its vertices: a cluster
    # is one connected patch of the surface, never two
    inside = rep[e[:, 0]] == rep[e[:, 1]]
    graph = coo_matrix((np.ones(inside.sum()), (e[inside, 0], e[inside, 1])),
                       shape=(len(v), len(v)))
    n_patches, patch = connected_components(graph, directed=False)
    assert n_patches == len(np.unique(rep))
    for p in range(n_patches):
        assert len(np.unique(rep[patch == p])) == 1
    # rounds of pairs: at most 2^rounds vertices a cluster; the target reached
    assert np.bincount(rep).max() <= 2 ** rounds
    assert len(np.unique(rep)) <= target
    # and clusters stay inside the mesh's parts
    _, part = connected_components(coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])),
                                              shape=(len(v), len(v))), directed=False)
    for r in np.unique(rep):
        assert len(np.unique(part[rep == r])) == 1


def test_cluster_quadrics_keep_the_sum():
    v, f = _sphere()
    q = vertex_quadrics(v, f)
    rep, _, _, _ = matching_clusters(v, f, q, len(v) // 4, LENGTH_WEIGHT)
    keep, label = np.unique(rep, return_inverse=True)
    summed = cluster_quadrics(q, label, len(keep))
    # cancelling terms (the sphere's off-diagonal sums are 0): the tolerance
    # is the rounding of the largest term's sum
    scale = 1e-13 * np.abs(q).sum()
    np.testing.assert_allclose(summed.sum(axis=0), q.sum(axis=0), rtol=1e-12, atol=scale)
    for c in (0, len(keep) // 2, len(keep) - 1):
        np.testing.assert_allclose(summed[c], q[label == c].sum(axis=0), rtol=1e-12,
                                   atol=scale)


def test_levels_are_the_same_wherever_the_mesh_lies():
    # the build works in a unit frame and rounds the costs to float32, so that
    # a move and a uniform scale (and a quarter turn, exact in floating point)
    # leave the clusters as they were
    v, f = _knight()
    lo, hi = v.min(axis=0), v.max(axis=0)
    unit = (v - 0.5 * (lo + hi)) / np.linalg.norm(hi - lo)
    want = decimation_levels(unit, f, 0.75, 16)
    moved = v * 7.25 + np.array([1e3, -2e3, 5e2])
    turned = np.column_stack([-moved[:, 1], moved[:, 0], moved[:, 2]])
    for w in (moved, turned):
        lo, hi = w.min(axis=0), w.max(axis=0)
        got = decimation_levels((w - 0.5 * (lo + hi)) / np.linalg.norm(hi - lo), f, 0.75, 16)
        assert len(got) == len(want) >= 2
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)


def test_both_decimators_build_trees_of_the_same_size():
    v, f = _knight()
    a = build_hierarchy(v, f, decimator="matching")
    b = build_hierarchy(v, f, decimator="fast-simplification")
    assert a.decimated_levels >= 2 and b.decimated_levels >= 2
    assert 0.8 < a.node_count / b.node_count < 1.25
    with pytest.raises(ValueError, match="decimator"):
        build_hierarchy(v, f, decimator="clustering")
