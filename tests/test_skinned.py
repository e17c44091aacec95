"""Rigid pieces inside a skinned mesh: their own terms kept, the rest walked."""
import numpy as np
import pytest
import trimesh

import objao
from objao.errors import InvalidMeshError, InvalidOptionError

from conftest import elephant_clip


def _two_rigid_boxes_and_a_strap():
    """Two rigid pieces (a box with a smaller one on it riding bone 0, so that
    the piece shadows itself; a box riding bone 1, all with weight 1), joined
    by a strap whose vertices blend the two bones."""
    a = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    lid = trimesh.creation.box(extents=(0.5, 0.5, 0.4))
    lid.apply_translation((0.0, 0.0, 0.7))
    b = trimesh.creation.box(extents=(0.8, 0.8, 0.8))
    b.apply_translation((1.6, 0.0, 0.3))
    strap = trimesh.creation.box(extents=(0.9, 0.2, 0.2))
    strap.apply_translation((0.8, 0.0, 0.7))
    parts = [a, lid, b, strap]
    v = np.vstack([p.vertices for p in parts])
    f = np.vstack([p.faces + off for p, off in zip(parts, np.cumsum([0, 8, 8, 8]))])
    w = np.zeros((len(v), 2))
    w[:16, 0] = 1.0
    w[16:24, 1] = 1.0
    w[24:, 0] = np.linspace(0.2, 0.8, 8)
    w[24:, 1] = 1.0 - w[24:, 0]
    return v, f, w


def _pose(angle, shift):
    c, s = np.cos(angle), np.sin(angle)
    first = np.array([[c, -s, 0.0, 0.1], [s, c, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    second = np.array([[1.0, 0.0, 0.0, shift], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.05]])
    return np.stack([first, second])


def test_kept_terms_equal_a_full_walk_where_pieces_are_rigid():
    # weights of 1 make the pieces exactly rigid: at the most accurate knob
    # (every triangle exact) a kept term is what a walk computes again, so the
    # skinned solve equals a plain solve of the posed vertices up to the
    # float32 of the kept covers (the offset fixed, so that both use one)
    v, f, w = _two_rigid_boxes_and_a_strap()
    kw = dict(opening_eps=1e9, offset=1e-3)
    skinned = objao.HierarchicalAO(v, f, weights=w, rigid_weight=1.0, **kw)
    plain = objao.HierarchicalAO(v, f, **kw)
    for angle, shift in ((0.0, 0.0), (0.3, -0.2), (-0.5, 0.1)):
        bones = _pose(angle, shift)
        ao = skinned.solve(bone_matrices=bones)
        assert skinned.last_reuse == pytest.approx(24 / 32)  # the boxes' vertices
        ref = plain.solve(objao.skin(v, w, bones))
        # the lid shadows its box: the kept term is far from nothing
        assert ref[:8].min() < 0.96 and ref.min() < 0.8
        np.testing.assert_allclose(ao, ref, atol=2e-6)


def test_bent_normals_and_bad_input():
    v, f, w = _two_rigid_boxes_and_a_strap()
    skinned = objao.HierarchicalAO(v, f, weights=w)
    ao, bent = skinned.solve(bone_matrices=_pose(0.2, 0.0), bent_normals=True)
    np.testing.assert_allclose(np.linalg.norm(bent, axis=1), 1.0, atol=1e-5)
    with pytest.raises(InvalidOptionError, match="weights"):
        objao.HierarchicalAO(v, f).solve(bone_matrices=_pose(0.2, 0.0))
    with pytest.raises(InvalidMeshError, match="bones"):
        skinned.solve(bone_matrices=np.zeros((3, 3, 4)))
    with pytest.raises(InvalidOptionError, match="not both"):
        skinned.solve(v, bone_matrices=_pose(0.2, 0.0))
    with pytest.raises(InvalidOptionError, match="rigid_weight"):
        objao.HierarchicalAO(v, f, weights=w, rigid_weight=1.5)
    with pytest.raises(InvalidOptionError, match="cells"):
        objao.HierarchicalAO(v, f, weights=w, visibility="sum")
    with pytest.raises(InvalidMeshError, match="one row per vertex"):
        objao.HierarchicalAO(v, f, weights=w[:-1])


def test_elephant_clip_with_kept_terms():
    # the shared clip's reference frames: the kept own-piece terms (dominant
    # weight 0.99: 53 % of the vertices) change AO by 0.0003 on average from a
    # full walk (measured) and keep it within the reference's 0.008
    rest, f, w, bones, gt = elephant_clip()
    skinned = objao.HierarchicalAO(rest, f, weights=w)
    plain = objao.HierarchicalAO(rest, f)
    for key in ("frame_000", "frame_228", "frame_456"):
        frame = int(key.split("_")[1])
        ao = skinned.solve(bone_matrices=bones[frame])
        assert 0.45 < skinned.last_reuse < 0.6
        assert np.abs(ao - gt[key]).mean() <= 0.008
        assert np.abs(ao - plain.solve(objao.skin(rest, w, bones[frame]))).mean() < 0.001
