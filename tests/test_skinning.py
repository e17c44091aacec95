import numpy as np
import pytest

import objao
from conftest import SHARED_MESHES


def slow_skin(rest, weights, bones):
    out = np.zeros_like(rest)
    for i in range(len(rest)):
        h = np.append(rest[i], 1.0)
        for b in range(weights.shape[1]):
            out[i] += weights[i, b] * (bones[b, :3, :] @ h)
    return out


def test_skin_matches_plain_loop(rng):
    rest = rng.normal(size=(50, 3))
    w = rng.random((50, 4))
    w /= w.sum(axis=1, keepdims=True)
    bones = rng.normal(size=(4, 3, 4))
    np.testing.assert_allclose(objao.skin(rest, w, bones), slow_skin(rest, w, bones), atol=1e-12)
    bones4 = np.concatenate([bones, np.tile([[[0, 0, 0, 1.0]]], (4, 1, 1))], axis=1)
    np.testing.assert_allclose(objao.skin(rest, w, bones4), slow_skin(rest, w, bones), atol=1e-12)


def test_identity_bones_keep_the_rest_pose(rng):
    rest = rng.normal(size=(20, 3))
    w = rng.random((20, 3))
    w /= w.sum(axis=1, keepdims=True)
    eye = np.tile(np.eye(4)[:3], (3, 1, 1))
    np.testing.assert_allclose(objao.skin(rest, w, eye), rest, atol=1e-12)


@pytest.mark.parametrize("args,words", [
    (((5, 3), (4, 2), (2, 3, 4)), "one row per vertex"),
    (((5, 3), (5, 2), (3, 3, 4)), "bones"),
    (((5, 3), (5, 2), (2, 3, 3)), "(B, 3, 4)"),
    (((5, 2), (5, 2), (2, 3, 4)), "(V, 3)"),
])
def test_bad_shapes(args, words):
    a, b, c = (np.ones(s) for s in args)
    with pytest.raises(objao.InvalidMeshError, match=words.replace("(", r"\(").replace(")", r"\)")):
        objao.skin(a, b, c)


@pytest.mark.parametrize("frame", [0, 57])
def test_elephant_clip_frames(frame):
    # frame 0 and frame 57 (a posed one, among the shared references' frames)
    import os
    path = os.path.join(SHARED_MESHES, "elephant-anim.npz")
    if not os.path.exists(path):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available")
    clip = np.load(path)
    v = objao.skin(clip["rest_vertices"], clip["weights"], clip["bone_matrices"][frame])
    np.testing.assert_allclose(v, slow_skin(clip["rest_vertices"], clip["weights"],
                                            clip["bone_matrices"][frame]), atol=1e-9)
