"""Rigid pieces found from frames given as positions, and the terms they keep."""
import numpy as np
import pytest
import trimesh

import objao
from objao.cli import main
from objao.errors import InvalidMeshError, InvalidOptionError
from objao.rigid_motion import MAX_RIGID_PIECES, find_rigid_pieces, fit_pieces
from objao.solver.pieces import MAX_PIECES

from conftest import elephant_clip


def _rotation(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _plain_kabsch(p, q):
    """The least-squares rotation and translation of points p onto q, written
    out (Arun, Huang and Blostein 1987): one piece, one frame."""
    cp, cq = p.mean(axis=0), q.mean(axis=0)
    h = np.zeros((3, 3))
    for a, b in zip(p - cp, q - cq):
        h += np.outer(a, b)
    u, _, vt = np.linalg.svd(h)
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])
    rot = vt.T @ d @ u.T
    return rot, cq - rot @ cp


def _boxes_and_a_strap(subdivisions=0):
    """Two rigid bodies (a box with a smaller one on it; a box beside them),
    joined by a strap that stretches: 16, 8 and 8 vertices, or more with each
    face cut in four ``subdivisions`` times (then the sizes by ``_sizes``)."""
    a = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    lid = trimesh.creation.box(extents=(0.5, 0.5, 0.4))
    lid.apply_translation((0.0, 0.0, 0.7))
    b = trimesh.creation.box(extents=(0.8, 0.8, 0.8))
    b.apply_translation((1.6, 0.0, 0.3))
    strap = trimesh.creation.box(extents=(0.9, 0.2, 0.2))
    strap.apply_translation((0.8, 0.0, 0.7))
    parts = [a, lid, b, strap]
    for _ in range(subdivisions):
        parts = [p.subdivide() for p in parts]
    v = np.vstack([p.vertices for p in parts])
    sizes = [len(p.vertices) for p in parts]
    f = np.vstack([p.faces + off for p, off in zip(parts, np.cumsum([0] + sizes[:-1]))])
    return v, f


def _sizes(v):
    """Vertices of the first body, the second and the strap."""
    quarter = len(v) // 4
    return 2 * quarter, quarter, quarter


def _frame(v, angle, shift, stretch=0.0):
    """The first body turned about z by ``angle``, the second moved by
    ``shift`` along x, the strap stretched between them (and along y by
    ``stretch``, so that it never moves rigidly)."""
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    a, b, _ = _sizes(v)
    first, second, strap = slice(0, a), slice(a, a + b), slice(a + b, None)
    out = v.copy()
    out[first] = v[first] @ rot.T + [0.1, 0.0, 0.0]
    out[second] = v[second] + [shift, 0.0, 0.05]
    t = (v[strap, 0] - v[strap, 0].min()) / np.ptp(v[strap, 0])
    out[strap] = v[strap] + np.outer(t, [shift, 0.0, 0.05]) + np.outer(1 - t, [0.1, 0.0, 0.0])
    # about a line beside the strap, so that none of its vertices keeps still
    out[strap, 1] = (out[strap, 1] - 0.5) * (1.0 + stretch) + 0.5
    return out


POSES = ((0.3, -0.2, 0.1), (-0.5, 0.1, 0.3), (0.2, 0.15, -0.2))


def test_fit_pieces_equals_the_plain_fit(rng):
    # three pieces moved by random rigid motions, then jittered: each piece's
    # rotation and translation as the written-out fit gives them (to 1e-10,
    # rounding of two SVDs), and its largest stray as a plain loop measures it
    rest = rng.normal(size=(60, 3))
    piece = np.repeat([0, 1, 2, -1], 15)
    frame = rest.copy()
    for k in range(3):
        rot = _rotation(rng)
        frame[piece == k] = rest[piece == k] @ rot.T + rng.normal(size=3)
    frame += 1e-3 * rng.normal(size=frame.shape)
    rot, t, stray = fit_pieces(rest, frame, piece, 4)
    for k in range(3):
        p, q = rest[piece == k], frame[piece == k]
        ref_rot, ref_t = _plain_kabsch(p, q)
        np.testing.assert_allclose(rot[k], ref_rot, atol=1e-10)
        np.testing.assert_allclose(t[k], ref_t, atol=1e-10)
        far = max(np.linalg.norm(ref_rot @ a + ref_t - b) for a, b in zip(p, q))
        assert stray[k] == pytest.approx(far, rel=1e-9)
        assert 1e-3 < stray[k] < 1e-2  # the jitter, not the motion
    # a piece with no vertices: the identity, nothing astray
    np.testing.assert_array_equal(rot[3], np.eye(3))
    assert stray[3] == 0.0 and np.all(t[3] == 0.0)


def test_kept_covers_add_and_saturate_as_the_plain_expression(rng):
    # the piece frame's one-pass sum against the numpy it replaced: the kept
    # rows added (float32) where a receiver reuses them, every cell capped at
    # its capacity, summed (to the rounding of the sum's order)
    from objao.kernels import cell_capacity
    from objao.solver.pieces import occlusion_with_kept
    capacity = cell_capacity(6, 12)
    cover = (rng.random((50, 72)) * 2.0 * capacity).astype(np.float32)
    kept = (rng.random((50, 72)) * capacity).astype(np.float32)
    reused = rng.random(50) < 0.5
    plain = cover.copy()
    plain[reused] += kept[reused]
    want = np.minimum(plain, capacity).sum(axis=1)
    before = cover.copy()
    got = occlusion_with_kept(cover, kept, reused, capacity)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    assert np.array_equal(cover, before)  # the walk's covers left as they were
    # the kept rows count, and only where reused
    alone = np.minimum(cover, capacity).sum(axis=1)
    assert np.all(got[reused] > alone[reused])
    np.testing.assert_allclose(got[~reused], alone[~reused], rtol=1e-12, atol=0)
    assert len(occlusion_with_kept(cover[:0], kept[:0], reused[:0], capacity)) == 0


def test_a_mirror_image_is_not_a_motion(rng):
    # points mirrored through a plane: the fit stays a rotation (det +1) and
    # says how far the mirror image lies from it
    rest = rng.normal(size=(40, 3))
    mirrored = rest * [1.0, 1.0, -1.0]
    rot, _, stray = fit_pieces(rest, mirrored, np.zeros(40, dtype=np.int64), 1)
    assert np.linalg.det(rot[0]) == pytest.approx(1.0)
    assert stray[0] > 0.1


def test_find_rigid_pieces_finds_the_bodies():
    v, _ = _boxes_and_a_strap(subdivisions=2)
    a, b, c = _sizes(v)
    assert (a, b, c) == (196, 98, 98)
    frames = np.stack([_frame(v, *pose) for pose in POSES])
    labels = find_rigid_pieces(v, frames)
    # the larger body first, the strap on no piece
    np.testing.assert_array_equal(labels, np.repeat([0, 1, -1], [a, b, c]))
    # too few vertices for a piece: the smaller body rides none
    np.testing.assert_array_equal(find_rigid_pieces(v, frames, min_vertices=b + 1),
                                  np.repeat([0, -1], [a, b + c]))
    # frames that do not move at all: everything rides one piece
    assert np.all(find_rigid_pieces(v, np.stack([v, v])) == 0)
    # invariant under a rigid motion and uniform scale of the whole clip
    rng = np.random.default_rng(3)
    rot = _rotation(rng)
    moved = find_rigid_pieces(2.5 * v @ rot.T + 1.0, 2.5 * frames @ rot.T + 1.0)
    np.testing.assert_array_equal(moved, labels)


def test_find_rigid_pieces_keeps_at_most_63():
    # 70 separate specks, each moved its own way: only the largest 63 are pieces
    rng = np.random.default_rng(5)
    assert MAX_RIGID_PIECES == MAX_PIECES  # the solver's node masks hold that many
    sizes = 40 + 5 * (np.arange(70) % 3)
    rest = np.vstack([rng.normal(size=(n, 3)) * 0.01 + 10 * rng.normal(size=3) for n in sizes])
    owner = np.repeat(np.arange(70), sizes)
    frame = rest.copy()
    for k in range(70):
        frame[owner == k] = rest[owner == k] @ _rotation(rng).T + rng.normal(size=3)
    labels = find_rigid_pieces(rest, frame[None], tolerance=1e-6)
    assert labels.max() == MAX_PIECES - 1
    counts = np.bincount(labels[labels >= 0])
    assert np.all(np.diff(counts) <= 0)  # the largest first
    # the specks left out are among the smallest
    left = np.unique(owner[labels < 0])
    assert len(left) == 70 - MAX_PIECES and np.all(sizes[left] == sizes.min())


def test_kept_terms_equal_a_full_walk_where_pieces_are_rigid():
    # exactly rigid bodies at the most accurate knob (every triangle exact):
    # a kept term is what a walk computes again, so the fitted solve equals a
    # plain solve up to the float32 of the kept covers (offset fixed, as in
    # test_skinned.py)
    v, f = _boxes_and_a_strap()
    kw = dict(opening_eps=1e9, offset=1e-3)
    pieces = np.repeat([0, 1, -1], [16, 8, 8])
    fitted = objao.HierarchicalAO(v, f, pieces=pieces, **kw)
    plain = objao.HierarchicalAO(v, f, **kw)
    for pose in POSES:
        frame = _frame(v, *pose)
        ao = fitted.solve(frame)
        assert fitted.last_reuse == pytest.approx(24 / 32)
        assert fitted.last_rigid_pieces == 2
        ref = plain.solve(frame)
        assert ref[:8].min() < 0.96 and ref.min() < 0.8  # the lid shadows its box
        np.testing.assert_allclose(ao, ref, atol=2e-6)
    # the second body bent past the tolerance: its receivers walk everything
    frame = _frame(v, 0.3, -0.2)
    frame[16:24, 2] *= 1.01
    ao = fitted.solve(frame)
    assert fitted.last_reuse == pytest.approx(16 / 32) and fitted.last_rigid_pieces == 1
    np.testing.assert_allclose(ao, plain.solve(frame), atol=2e-6)
    # normals given: a plain walk, bit for bit
    normals = objao.vertex_normals(frame, f)
    np.testing.assert_array_equal(fitted.solve(frame, normals), plain.solve(frame, normals))


def test_bent_normals_and_bad_input():
    v, f = _boxes_and_a_strap()
    pieces = np.repeat([0, 1, -1], [16, 8, 8])
    fitted = objao.HierarchicalAO(v, f, pieces=pieces)
    ao, bent = fitted.solve(_frame(v, 0.2, 0.0), bent_normals=True)
    assert ao.dtype == np.float32 and np.all((ao >= 0) & (ao <= 1))
    np.testing.assert_allclose(np.linalg.norm(bent, axis=1), 1.0, atol=1e-5)
    with pytest.raises(InvalidOptionError, match="not both"):
        objao.HierarchicalAO(v, f, pieces=pieces, weights=np.ones((32, 1)))
    with pytest.raises(InvalidMeshError, match="one piece per vertex"):
        objao.HierarchicalAO(v, f, pieces=pieces[:-1])
    with pytest.raises(InvalidMeshError, match="integers"):
        objao.HierarchicalAO(v, f, pieces=pieces.astype(float))
    with pytest.raises(InvalidMeshError, match="-1 .. 62"):
        objao.HierarchicalAO(v, f, pieces=pieces * 40)
    with pytest.raises(InvalidOptionError, match="rigid_tolerance"):
        objao.HierarchicalAO(v, f, pieces=pieces, rigid_tolerance=-1.0)
    with pytest.raises(InvalidOptionError, match="cells"):
        objao.HierarchicalAO(v, f, pieces=pieces, visibility="sum")
    with pytest.raises(InvalidMeshError, match="frames must have shape"):
        find_rigid_pieces(v, np.zeros((2, 31, 3)))
    bad = np.stack([v, v])
    bad[1, 3, 0] = np.nan
    with pytest.raises(InvalidMeshError, match="NaN"):
        find_rigid_pieces(v, bad)
    with pytest.raises(InvalidMeshError, match="tolerance"):
        find_rigid_pieces(v, bad[:1], tolerance=-1.0)


def test_animate_cli_with_rigid_pieces(tmp_path, capsys):
    # frames through a point cache: the CLI finds the pieces from the frames
    # and gives what the API gives with the pieces found the same way
    v, f = _boxes_and_a_strap(subdivisions=1)
    mesh_path = tmp_path / "boxes.ply"
    trimesh.Trimesh(v, f, process=False).export(mesh_path)
    frames = np.stack([_frame(v, *pose) for pose in POSES])
    objao.write_pc2(tmp_path / "boxes.pc2", frames)
    frames = objao.read_pc2(tmp_path / "boxes.pc2")  # as the CLI reads them: float32
    out = tmp_path / "ao.npz"
    assert main(["animate", str(mesh_path), str(tmp_path / "boxes.pc2"), "-o", str(out),
                 "--rigid-pieces"]) == 0
    assert "kept rigid-piece terms for" in capsys.readouterr().out
    mesh = objao.load_mesh(str(mesh_path))
    pieces = find_rigid_pieces(mesh.vertices, frames)
    assert pieces.max() == 1  # both bodies (the PLY kept the vertices' order)
    solver = objao.HierarchicalAO(mesh.vertices, mesh.faces, pieces=pieces)
    got = np.load(out)["ao"]
    for k in range(len(frames)):
        np.testing.assert_array_equal(got[k], solver.solve(frames[k]))
    assert main(["animate", str(mesh_path), str(tmp_path / "boxes.pc2"), "-o", str(out),
                 "--rigid-pieces", "-1"]) != 0
    assert "tolerance >= 0" in capsys.readouterr().err


def test_elephant_clip_as_positions():
    # the shared clip's reference frames given as positions: the pieces found
    # from its frames (the body: 45 % of the vertices, measured) change AO by
    # 0.0004 on average from a full walk (measured) and keep it within the
    # reference's 0.008
    rest, f, w, bones, gt = elephant_clip()
    frames = np.stack([objao.skin(rest, w, b) for b in bones[::8]])
    pieces = find_rigid_pieces(rest, frames)
    assert 0.4 < (pieces >= 0).mean() < 0.55
    fitted = objao.HierarchicalAO(rest, f, pieces=pieces)
    plain = objao.HierarchicalAO(rest, f)
    for key in ("frame_057", "frame_228", "frame_456"):
        v = objao.skin(rest, w, bones[int(key.split("_")[1])])
        ao = fitted.solve(v)
        assert fitted.last_reuse == pytest.approx((pieces >= 0).mean(), abs=0.02)
        assert np.abs(ao - gt[key]).mean() <= 0.008
        assert np.abs(ao - plain.solve(v)).mean() < 0.001
