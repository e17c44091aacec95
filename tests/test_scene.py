"""Scenes: static, rigid and deforming objects; caching equals recomputing."""
import numpy as np
import pytest
import trimesh

import objao
from objao.errors import InvalidMeshError, InvalidOptionError


def translation(x, y=0.0, z=0.0):
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def rotation_z(angle, x=0.0, y=0.0, z=0.0):
    t = trimesh.transformations.rotation_matrix(angle, [0, 0, 1])
    t[:3, 3] = (x, y, z)
    return t


@pytest.fixture
def mixed_scene():
    scene = objao.Scene()
    floor = trimesh.creation.box(extents=[4, 4, 0.1])
    s = scene.add(floor.vertices - [0, 0, 0.05], floor.faces, name="floor")
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    r = scene.add(ball, motion="rigid", transform=translation(0.5, 0, 0.32), name="ball")
    tube = trimesh.creation.cylinder(radius=0.2, height=1.0, sections=16)
    d = scene.add(tube.vertices + [-0.6, 0, 0.5], tube.faces, motion="deforming", name="tube")
    return scene, s, r, d, np.asarray(tube.vertices) + [-0.6, 0, 0.5]


def test_cached_frames_equal_full_recompute(mixed_scene):
    scene, s, r, d, rest = mixed_scene
    scene.solve()
    for k in range(4):
        scene.update(r, transform=rotation_z(0.3 * k, 0.5 + 0.05 * k, 0, 0.32))
        bend = rest.copy()
        bend[:, 0] += 0.1 * np.sin(k) * (bend[:, 2] - 0.5)
        scene.update(d, vertices=bend)
        cached = scene.solve()
        stats = dict(scene.stats)
        full = scene.solve(cache=False)
        for o in (s, r, d):
            # bit for bit: reused terms were computed in their objects' own
            # frames, from the same inputs as the recomputed ones
            np.testing.assert_array_equal(cached[o], full[o])
        assert stats["reused"] >= 2  # floor and ball self terms at least
    assert cached["ball"] is cached[r]


def test_rigid_self_occlusion_is_computed_once(mixed_scene):
    scene, s, r, d, rest = mixed_scene
    scene.solve()
    assert scene.stats["self_computed"] == 3
    scene.update(r, transform=translation(0.7, 0.1, 0.32))
    scene.solve()
    # the ball moved: its self term is kept, floor<->ball and tube<->ball are redone
    assert scene.stats["self_computed"] == 0
    assert scene.stats["self_reused"] == 3
    scene.update(d, vertices=rest * [1.0, 1.0, 0.9])
    scene.solve()
    assert scene.stats["self_computed"] == 1  # the tube, whose shape changed


def joined_api(objs, offset):
    """The API's AO on all the objects joined into one mesh, at their poses now."""
    import scenes
    v, f = scenes.combine(*[(o.vertices, o.faces) for o in objs])
    return objao.ambient_occlusion(v, f, offset=offset).astype(float)


def test_objects_moving_together_reuse_their_pair():
    # a box and a ball 0.1 apart, moved together: nothing is computed again,
    # and the reused frame equals a full recompute, the first frame (a rigid
    # motion changes nothing), and the API on the joined mesh (the objects'
    # trees differ from the joined mesh's: mean 1e-3, max 0.02 asked)
    from trimesh.remesh import subdivide_to_size
    box = trimesh.creation.box()
    scene = objao.Scene(offset=1e-3)
    a = scene.add(*subdivide_to_size(box.vertices, box.faces, max_edge=0.25), motion="rigid",
                  transform=translation(0, 0, 0))
    b = scene.add(trimesh.creation.icosphere(radius=0.4), motion="rigid",
                  transform=translation(1.0, 0, 0))
    first = scene.solve()
    assert first[a].min() < 0.8 and first[b].min() < 0.8  # they do shade each other
    joined = joined_api((a, b), 1e-3)
    got = np.concatenate([first[a], first[b]])
    assert np.abs(got - joined).mean() < 1e-3 and np.abs(got - joined).max() < 0.02
    for k in range(1, 3):
        scene.update(a, transform=rotation_z(0.4 * k, 2.0 * k, 1.0, 0))
        scene.update(b, transform=rotation_z(0.4 * k, 2.0 * k, 1.0, 0) @ translation(1.0, 0, 0))
        res = scene.solve()
        assert scene.stats["computed"] == 0
        full = scene.solve(cache=False)
        assert scene.stats["computed"] == 4
        for o in (a, b):
            np.testing.assert_array_equal(res[o], full[o])
            np.testing.assert_allclose(res[o], first[o], atol=1e-5)
        moved = np.concatenate([res[a], res[b]])
        assert np.abs(moved - joined_api((a, b), 1e-3)).max() < 0.02


def torus():
    return trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)


def test_single_object_scene_equals_the_api():
    # a torus shades its own inner ring (a convex shape would give 1 both ways)
    m = torus()
    scene = objao.Scene(offset=1e-3)
    o = scene.add(m)
    api = objao.ambient_occlusion(m, offset=1e-3)
    assert api.min() < 0.8
    np.testing.assert_allclose(scene.solve()[o], api, atol=1e-6)


def fine_slab():
    from trimesh.remesh import subdivide_to_size
    box = trimesh.creation.box(extents=[2, 2, 0.1])
    return subdivide_to_size(box.vertices, box.faces, max_edge=0.15)


def test_far_objects_are_culled_and_near_ones_occlude():
    scene = objao.Scene()
    a = scene.add(*fine_slab())
    near = scene.add(trimesh.creation.icosphere(radius=0.3), motion="rigid",
                     transform=translation(0, 0, 0.4))
    assert near.index == 1
    far = scene.add(trimesh.creation.icosphere(radius=0.3), motion="rigid",
                    transform=translation(100, 0, 0))
    res = scene.solve()
    assert scene.stats["culled"] >= 4  # far <-> a, far <-> near, both ways
    assert res[a].min() < 0.8
    assert np.all(res[far] >= 1 - 1e-6)


def test_adding_an_occluder_never_raises_ao():
    scene = objao.Scene()
    a = scene.add(*fine_slab())
    before = scene.solve()[a].copy()
    scene.add(trimesh.creation.box(extents=[0.5, 0.5, 0.5]), transform=translation(0.3, 0, 0.5))
    after = scene.solve()[a]
    assert np.all(after <= before + 1e-6)
    assert (before - after).max() > 0.05


@pytest.mark.parametrize("call,exc,words", [
    (lambda s, o: s.add(trimesh.creation.box(), motion="wobbly"), InvalidOptionError, "motion"),
    (lambda s, o: s.update(o, transform=np.eye(3)), InvalidOptionError, "4 x 4"),
    (lambda s, o: s.update(o, transform=np.diag([2.0, 1, 1, 1])), InvalidOptionError, "rigid"),
    (lambda s, o: s.update(o, transform=np.zeros((4, 4))), InvalidOptionError, "last row"),
    (lambda s, o: s.update(o, transform=np.full((4, 4), np.nan)), InvalidOptionError, "NaN"),
    (lambda s, o: s.update(o, vertices=np.zeros((8, 3))), InvalidOptionError, "only deforming"),
    (lambda s, o: s.update(o), InvalidOptionError, "exactly one"),
    (lambda s, o: s.update("ball", transform=np.eye(4)), InvalidOptionError, "not an object"),
])
def test_bad_scene_input(call, exc, words):
    s = objao.Scene()
    o = s.add(trimesh.creation.box(), motion="rigid")
    with pytest.raises(exc, match=words):
        call(s, o)


def test_deforming_frame_with_another_vertex_count():
    s = objao.Scene()
    box = trimesh.creation.box()
    o = s.add(box, motion="deforming")
    with pytest.raises(InvalidMeshError, match="frame has 7 vertices"):
        s.update(o, vertices=np.zeros((7, 3)))
    with pytest.raises(InvalidMeshError, match="NaN"):
        s.update(o, vertices=np.full((8, 3), np.nan))


def test_scene_bent_normals(mixed_scene):
    scene, s, r, d, rest = mixed_scene
    plain = scene.solve()
    assert plain.bent_normals == {}  # not asked: none computed or kept
    res = scene.solve(bent_normals=True)
    # they come from the same kept cell covers: nothing computed again
    assert scene.stats["computed"] == 0
    for o in (s, r, d):
        np.testing.assert_array_equal(res[o], plain[o])  # the same AO
        b = res.bent_normals[o]
        assert b.shape == (len(o.vertices), 3) and b.dtype == np.float32
        np.testing.assert_allclose(np.linalg.norm(b, axis=1), 1.0, atol=1e-5)
        # never below the surface
        assert np.all((b * o.normals).sum(axis=1) > -1e-6)
    assert res.bent_normals["ball"] is res.bent_normals[r]
    # a single object equals the API's bent normals (covers kept as float32):
    # a torus, whose inner ring's bent normals lean away from the hole's far
    # side (a convex shape's would be its normals, both ways)
    m = torus()
    one = objao.Scene(offset=1e-3)
    o = one.add(m)
    api_ao, api_bent = objao.ambient_occlusion(m, offset=1e-3, bent_normals=True)
    lean = np.degrees(np.arccos(np.clip((api_bent * o.normals).sum(axis=1), -1, 1)))
    assert lean.max() > 5.0  # measured 9.2 degrees
    got = one.solve(bent_normals=True)
    np.testing.assert_allclose(got[o], api_ao, atol=1e-6)
    np.testing.assert_allclose(got.bent_normals[o], api_bent, atol=1e-6)


def test_scene_bent_normals_cached_equal_recomputed(mixed_scene):
    scene, s, r, d, rest = mixed_scene
    scene.solve(bent_normals=True)
    for k in range(3):
        scene.update(r, transform=rotation_z(0.4 * k, 0.5 + 0.05 * k, 0, 0.32))
        bend = rest.copy()
        bend[:, 0] += 0.1 * np.sin(k) * (bend[:, 2] - 0.5)
        scene.update(d, vertices=bend)
        cached = scene.solve(bent_normals=True)
        assert scene.stats["reused"] >= 2
        full = scene.solve(cache=False, bent_normals=True)
        for o in (s, r, d):
            np.testing.assert_allclose(cached.bent_normals[o], full.bent_normals[o], atol=1e-6)
    with pytest.raises(InvalidOptionError, match="True or False"):
        scene.solve(bent_normals=1)


def test_scene_bent_normals_near_a_wall():
    # a wide floor and a tall wall as two objects: floor receivers at the wall's
    # foot lean away from it, as the single-mesh analytic case says (32.5 degrees
    # for a half-space; this wall is finite, so a little less), within 5 degrees
    # (the cell-frame discretisation, see test_bent_normals)
    from trimesh.remesh import subdivide_to_size
    floor = trimesh.creation.box(extents=[6, 6, 0.02])
    fv, ff = subdivide_to_size(floor.vertices - [0, 0, 0.01], floor.faces, max_edge=0.25)
    wall = trimesh.creation.box(extents=[0.02, 6, 6])
    wv, wf = subdivide_to_size(wall.vertices + [-0.01, 0, 3.0], wall.faces, max_edge=0.25)
    scene = objao.Scene()
    a = scene.add(fv, ff)
    scene.add(wv, wf)
    res = scene.solve(bent_normals=True)
    pick = (np.abs(fv[:, 2]) < 1e-9) & (fv[:, 0] > 0.1) & (fv[:, 0] < 0.3) & \
        (np.abs(fv[:, 1]) < 1.0)
    assert pick.sum() >= 3
    b = res.bent_normals[a][pick]
    tilt = np.degrees(np.arctan2(b[:, 0], b[:, 2]))  # measured 27.6-29.8 degrees
    assert np.all(tilt > 22.0) and np.all(tilt < 33.0), tilt
    assert np.all(np.abs(b[:, 1]) < 0.1)


def test_objects_closer_than_the_offset_still_see_each_other():
    # two plates 1e-5 apart as separate objects, the default offset (1.4e-4)
    # far larger: unclamped, every receiver would be pushed through the other
    # plate and see the open sky (AO 1). Clamped as within one mesh, the scene
    # equals the API on the joined mesh (float32 rounding).
    import scenes
    a, fa = scenes.grid(size=1, cells=10)
    b, fb = scenes.grid(size=1, cells=10, height=1e-5, up=False)
    scene = objao.Scene()
    oa, ob = scene.add(a, fa), scene.add(b, fb, motion="rigid", transform=np.eye(4))
    res = scene.solve()
    v, f = scenes.combine((a, fa), (b, fb))
    joined = objao.ambient_occlusion(v, f)
    np.testing.assert_allclose(res[oa], joined[:len(a)], atol=1e-6)
    np.testing.assert_allclose(res[ob], joined[len(a):], atol=1e-6)
    assert res[oa].mean() < 0.3
    # lifting the top plate away makes the offsets unclamped again; the terms
    # that depended on them are recomputed, and cached equals full
    scene.update(ob, transform=translation(0, 0, 0.5))
    lifted = scene.solve()
    assert scene.stats["hits_computed"] >= 1
    full = scene.solve(cache=False)
    for o in (oa, ob):
        np.testing.assert_allclose(lifted[o], full[o], atol=1e-6)
    assert lifted[oa].mean() > 0.5


def test_stacked_objects_count_once():
    # four plates stacked as four objects: each cell of a vertex's hemisphere is
    # covered by several plates, and must count once, as in the joined mesh.
    # The objects' trees differ from the joined mesh's, so results differ a
    # little (measured: mean 2e-4, max 0.004). The product of per-object
    # accessibilities (the first release) counted each plate again: on the
    # 60-part assembly as 60 objects MAE 0.051 against 0.011 for the joined
    # mesh; now 0.0108.
    from trimesh.remesh import subdivide_to_size
    import scenes
    parts = []
    for k in range(4):
        b = trimesh.creation.box(extents=[2.0, 2.0, 0.05])
        parts.append(subdivide_to_size(b.vertices + [0.1 * k, 0, 0.3 * k], b.faces,
                                       max_edge=0.25))
    scene = objao.Scene(offset=1e-4)
    objs = [scene.add(v, f) for v, f in parts]
    res = scene.solve()
    got = np.concatenate([res[o] for o in objs])
    v, f = scenes.combine(*parts)
    joined = objao.ambient_occlusion(v, f, offset=1e-4)
    assert np.abs(got - joined).mean() < 1e-3 and np.abs(got - joined).max() < 0.02
    # and against rays (1024 per vertex: sampling error about 0.01 per vertex,
    # far less in the mean) the scene is as good as the joined mesh
    rays = objao.ambient_occlusion(v, f, method="raytrace", rays=1024, offset=1e-4)
    assert np.abs(got - rays).mean() < np.abs(joined - rays).mean() + 0.002


def test_objects_on_one_plane_cached_equals_full_bit_for_bit():
    # boxes and balls at one height on a floor, three moving per frame: a term
    # reused for a pair that moved together, had it been computed in world
    # space, differs from the term computed again by rounding, and covers at
    # exact cell boundaries (directions between objects at one height) then
    # land in the other cell: 0.0017 here, found by the scene benchmark. Terms
    # are computed in the receiver's own frame from the rounded relative pose:
    # bit for bit.
    from trimesh.remesh import subdivide_to_size
    rng = np.random.default_rng(0)
    scene = objao.Scene()
    slab = trimesh.creation.box(extents=[12, 12, 0.1])
    gv, gf = subdivide_to_size(slab.vertices, slab.faces, max_edge=0.5)
    scene.add(gv - [0, 0, 0.05], gf)
    objs = []
    for k in range(6):
        m = trimesh.creation.icosphere(subdivisions=2, radius=0.3) if k % 2 else \
            trimesh.creation.box(extents=[0.5, 0.5, 0.5])
        objs.append(scene.add(m, motion="rigid", transform=translation(
            rng.uniform(-5, 5), rng.uniform(-5, 5), 0.35)))
    scene.solve()
    for f in range(4):
        for k in range(3):
            o = objs[(f * 3 + k) % len(objs)]
            t = o.transform.copy()
            t[:3, 3] += [0.1, 0.05, 0.0]
            scene.update(o, transform=t)
        cached = scene.solve()
        assert scene.stats["reused"] > 0
        full = scene.solve(cache=False)
        for o in scene.objects:
            np.testing.assert_array_equal(cached[o], full[o])
        scene.solve()


def test_objects_that_hold_still_cost_nothing(mixed_scene):
    """A deforming object given the positions it already has, and a rigid one
    given its own pose again, keep every term: nothing is computed, and the
    frame equals a full recompute."""
    scene, s, r, d, rest = mixed_scene
    scene.update(r, transform=translation(0.6, 0, 0.32))
    bend = rest * [1.0, 1.0, 0.95]
    scene.update(d, vertices=bend)
    first = scene.solve()
    scene.update(r, transform=translation(0.6, 0, 0.32))
    scene.update(d, vertices=bend.copy())
    again = scene.solve()
    assert scene.stats["computed"] == 0 and scene.stats["reused"] >= 3
    full = scene.solve(cache=False)
    for o in (s, r, d):
        np.testing.assert_array_equal(again[o], first[o])
        np.testing.assert_array_equal(again[o], full[o])
    # the smallest change is still seen
    nudged = bend.copy()
    nudged[0, 2] += 1e-9
    scene.update(d, vertices=nudged)
    scene.solve()
    assert scene.stats["self_computed"] == 1


def test_scene_with_hidden_culling_caches_exactly_and_matches_one_mesh():
    """cull_hidden in a scene: a single object equals the API with the same
    option, and cached frames still equal full recomputes bit for bit."""
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    one = objao.Scene(cull_hidden=True)
    o = one.add(ball)
    np.testing.assert_allclose(one.solve()[o], objao.ambient_occlusion(ball, cull_hidden=True),
                               atol=1e-6)
    scene = objao.Scene(cull_hidden=True)
    floor = trimesh.creation.box(extents=[3, 3, 0.1])
    s = scene.add(floor.vertices - [0, 0, 0.05], floor.faces)
    r = scene.add(ball, motion="rigid", transform=translation(0.2, 0, 0.52))
    scene.solve()
    scene.update(r, transform=translation(0.3, 0.1, 0.52))
    cached = scene.solve()
    full = scene.solve(cache=False)
    for x in (s, r):
        np.testing.assert_array_equal(cached[x], full[x])
    with pytest.raises(InvalidOptionError, match="True or False"):
        objao.Scene(cull_hidden=1)


def _history_scene(box_pose, tube_vertices):
    """A slab, a rigid box 2e-5 above it (closer than twice the default offset:
    its bottom receivers are clamped), a static sphere and a deforming tube."""
    from trimesh.remesh import subdivide_to_size
    scene = objao.Scene()
    slab = trimesh.creation.box(extents=[4, 4, 0.1])
    scene.add(*subdivide_to_size(slab.vertices - [0, 0, 0.05], slab.faces, max_edge=0.3),
              name="slab")
    box = trimesh.creation.box(extents=[0.8, 0.8, 0.8])
    scene.add(*subdivide_to_size(box.vertices + [0, 0, 0.4 + 2e-5], box.faces, max_edge=0.2),
              motion="rigid", transform=box_pose, name="box")
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.4)
    scene.add(ball.vertices + [-1.0, 0.2, 0.45], ball.faces, name="sphere")
    tube = trimesh.creation.cylinder(radius=0.2, height=1.0, sections=16)
    scene.add(tube_vertices, tube.faces, motion="deforming", name="tube")
    return scene


def test_equal_states_give_equal_ao_whatever_the_history():
    """A scene solved at other poses first, then brought to a state, equals a
    scene built in that state, bit for bit: the default offset and its float32
    floor come from each object's own shape, not from the layout at the first
    solve. Measured on this scene before the fix, against the fresh one: the box
    first solved 50 units away, then placed, differed by up to 0.21 (the floor
    fixed then was 13 times too large, so the slab 2e-5 below it was not found
    and its receivers were pushed through; slab 0.024, sphere 0.02); first
    solved at another pose, up to 1.1e-4 (sphere: the scene's first diagonal
    set everyone's offset)."""
    tube = trimesh.creation.cylinder(radius=0.2, height=1.0, sections=16)
    rest = np.asarray(tube.vertices) + [1.2, -0.8, 0.5]
    bent = rest.copy()
    bent[:, 0] += 0.15 * (bent[:, 2] - 0.5)
    pose = rotation_z(0.7, 0.6, 0.3, 0.0)
    fresh_scene = _history_scene(pose, rest)
    fresh_scene.update(fresh_scene.objects[3], vertices=bent)
    fresh = fresh_scene.solve()
    for first in (np.eye(4), translation(50.0), rotation_z(2.0, -0.4, 1.1, 0.3)):
        scene = _history_scene(first, rest)
        box, tube_obj = scene.objects[1], scene.objects[3]
        scene.solve()
        scene.update(tube_obj, vertices=rest * [1.1, 1.0, 0.9])
        scene.solve()
        scene.update(box, transform=pose)
        scene.update(tube_obj, vertices=bent)
        cached = scene.solve()
        full = scene.solve(cache=False)
        for name in ("slab", "box", "sphere", "tube"):
            np.testing.assert_array_equal(cached[name], fresh[name])
            np.testing.assert_array_equal(full[name], fresh[name])
    # the clamped receivers were in play: the box's bottom sees the slab below
    low = fresh_scene.objects[1].vertices[:, 2] < 1e-3
    assert low.any() and fresh["box"][low].mean() < 0.1


def test_default_offset_is_each_objects_own():
    """One object alone in a scene gets the API's default offset on that mesh
    (1e-4 of its diagonal), so it equals the API; placed beside a large slab it
    keeps that offset (it does not become 1e-4 of the whole scene's)."""
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    v = np.asarray(ball.vertices) * [1.0, 1.0, 0.4]
    alone = objao.Scene()
    o = alone.add(v, ball.faces)
    api = objao.ambient_occlusion(v, ball.faces)
    # same offsets, floor and walk; the scene keeps covers as float32 before
    # summing them, the API sums in float64 (differences of a few float32 steps)
    np.testing.assert_allclose(alone.solve()[o], api, atol=1e-6)
    with_slab = objao.Scene()
    with_slab.add(*fine_slab())
    far = with_slab.add(v + [0.0, 0.0, 50.0], ball.faces)  # culled: nothing reaches it
    np.testing.assert_allclose(with_slab.solve()[far], api, atol=1e-6)


def test_terms_kept_before_an_object_came_follow_the_new_rules():
    """A scene of one part splats its far deposits (kernels.auto_splat), one of
    several does not: an object added (here far away, culled) changes the rule,
    so the terms kept before it must go even where the cells stay the same.
    Before the fix the torus's kept self term still splatted: 240 of its 1152
    vertices off the fresh scene, by up to 0.0053."""
    m = trimesh.creation.torus(major_radius=0.5, minor_radius=0.46, major_sections=48,
                               minor_sections=24)

    def solved(cached_first):
        scene = objao.Scene(cell_layout=(4, 12))
        scene.add(m, name="torus")
        if cached_first:
            scene.solve()
        scene.add(trimesh.creation.icosphere(radius=0.2), transform=translation(30.0),
                  name="ball")
        return scene.solve()["torus"]

    cached, fresh = solved(True), solved(False)
    assert (fresh < 0.5).sum() > 100  # receivers past SPLAT_FROM, where splats matter
    np.testing.assert_array_equal(cached, fresh)


def _overlapping_balls(gap):
    scene = objao.Scene()
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.3)
    a = scene.add(ball, motion="rigid", transform=translation(0.0), name="a")
    b = scene.add(ball, motion="rigid", transform=translation(gap), name="b")
    return scene, a, b


def test_buried_receivers_are_not_walked_and_kept_terms_fill_in_when_they_come_out(
        monkeypatch):
    # two balls pushed into each other: the receivers inside the other ball
    # get AO 0 whatever their cells hold (and their normal as bent normal), so
    # no pair walks them; the AO equals that of walking every receiver (the
    # skip turned off) bit for bit. When the balls part, a kept self term
    # lacks the cells of the receivers left out before: they are walked then,
    # and the frame equals a full recompute
    import objao.scene.receiving as scene_module
    scene, a, b = _overlapping_balls(0.4)
    skipped = scene.solve(bent_normals=True)
    for o in (a, b):
        buried = skipped[o] == 0
        assert buried.sum() > 50  # inside the other ball
        np.testing.assert_allclose(skipped.bent_normals[o][buried], o.normals[buried],
                                   atol=1e-6)
    with monkeypatch.context() as m:
        m.setattr(scene_module, "buried", lambda w: np.zeros(len(w), dtype=bool))
        everyone, ea, eb = _overlapping_balls(0.4)
        walked_all = everyone.solve(cache=False)
    for o, e in ((a, ea), (b, eb)):
        np.testing.assert_array_equal(skipped[o], walked_all[e])
    scene.update(b, transform=translation(0.7))  # apart: nothing buried
    cached = scene.solve()
    stats = dict(scene.stats)
    fresh, fa, fb = _overlapping_balls(0.7)
    full = fresh.solve(cache=False)
    for o, f in ((a, fa), (b, fb)):
        assert (cached[o] == 0).sum() == 0
        np.testing.assert_array_equal(cached[o], full[f])
    # the self terms were kept (rigid motion) but filled in, so computed again
    assert stats["self_reused"] == 0 and stats["self_computed"] == 2


def _assembly_scene(parts=8):
    from objao.bench.rigid_scene import split_parts
    from objao.procedural import assembly
    v, f = assembly(parts=parts, seed=3)
    scene = objao.Scene()
    for pv, pf, _ in split_parts(v, f):
        scene.add(pv, pf, motion="rigid", transform=np.eye(4))
    return scene


def test_pair_windings_outside_the_occluder_box_are_not_walked(monkeypatch):
    # interpenetrating parts as objects: a pair none of whose receivers lies
    # in the occluder's box has winding number exactly 0 there (the walk adds
    # nothing outside a part's box), so its walk is left out. With the test
    # turned off every pair is walked; AO, bent normals and the buried count
    # are the same bit for bit, and some pairs were in fact left out
    import objao.scene.placement as pairs_module
    import objao.scene.terms as terms_module
    calls = {"walked": 0}
    walk = pairs_module.winding_numbers

    def counted(*args, **kwargs):
        calls["walked"] += 1
        return walk(*args, **kwargs)

    monkeypatch.setattr(pairs_module, "winding_numbers", counted)
    scene = _assembly_scene()
    skipped = scene.solve(bent_normals=True)
    skipped_stats, skipped_calls = dict(scene.stats), calls["walked"]
    with monkeypatch.context() as m:
        m.setattr(pairs_module, "outside_box", lambda points, data: False)
        m.setattr(terms_module, "far_from_boxes",
                  lambda a, offset, centres, radii: np.zeros(len(centres), dtype=bool))
        m.setattr(pairs_module, "near_sphere",
                  lambda points, centre, radius: np.ones(len(points), dtype=bool))
        calls["walked"] = 0
        everyone = _assembly_scene()
        walked = everyone.solve(bent_normals=True)
        walked_calls = calls["walked"]
    assert walked_calls == skipped_stats["pairs"] - skipped_stats["culled"]
    assert 0 < skipped_calls < walked_calls
    assert skipped_stats["buried"] > 20  # the parts interpenetrate: the windings matter
    assert skipped_stats["buried"] == everyone.stats["buried"]
    for o, e in zip(scene.objects, everyone.objects):
        np.testing.assert_array_equal(skipped[o], walked[e])
        np.testing.assert_array_equal(skipped.bent_normals[o], walked.bent_normals[e])


def test_outside_box_is_the_occluder_box():
    # a point just inside a face of the box is in it, one just beyond is not
    from objao.hierarchy import build_hierarchy, refit
    from objao.scene.pairs import outside_box
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    v, f = np.asarray(ball.vertices), np.asarray(ball.faces)
    data = refit(build_hierarchy(v, f), v)
    centre, half = data.box[0, :3], data.box[0, 3:]
    np.testing.assert_allclose(half, 0.5, rtol=0, atol=1e-12)  # icosphere's poles on the axes
    far = centre + [0.0, 0.0, 3.0]
    assert outside_box(np.array([far, centre + [half[0] * 1.001, 0, 0]]), data)
    assert not outside_box(np.array([far, centre + [half[0] * 0.999, 0, 0]]), data)


def test_a_frame_s_new_terms_walked_together_equal_a_walk_per_pair(monkeypatch):
    # the new terms of static and rigid pairs, of every receiving object, go
    # in one walk of their forest (objao.solver.forest); walked one pair at a
    # time instead (each tree alone), or in calls of at most 120 receivers,
    # AO and bent normals are the same to the last bit, in a first frame and
    # in a cached one after two parts moved
    import objao.scene.terms as terms_module
    calls = []
    together = terms_module.forest_pair_cells

    def counted(forest, trees, *args, **kwargs):
        calls.append(len(trees))
        return together(forest, trees, *args, **kwargs)

    def frames(scene):
        out = [scene.solve(bent_normals=True)]
        for o in scene.objects[2:4]:
            scene.update(o, transform=translation(0.05, -0.03, 0.02))
        out.append(scene.solve(bent_normals=True))
        return out, dict(scene.stats)

    monkeypatch.setattr(terms_module, "forest_pair_cells", counted)
    forest, forest_stats = frames(_assembly_scene())
    # one call a frame, holding every pair computed
    assert calls == [forest_stats["pairs"] - forest_stats["culled"], forest_stats["computed"]]
    with monkeypatch.context() as m:
        m.setattr(terms_module, "FOREST_RECEIVERS", 2 * 60)
        calls.clear()
        split, split_stats = frames(_assembly_scene())
        assert len(calls) > 10
    assert split_stats == forest_stats

    def one_by_one(frame, walks):
        return [frame.cells_alone(a, rec, b, rows) for a, rec, b, _, rows in walks]

    monkeypatch.setattr(terms_module._Frame, "terms_walked_together", one_by_one)
    calls.clear()
    alone, alone_stats = frames(_assembly_scene())
    assert calls == [] and forest_stats == alone_stats
    for f, s in list(zip(forest, alone)) + list(zip(forest, split)):
        for fo, so in zip(f, s):
            if isinstance(fo, str):
                continue
            np.testing.assert_array_equal(f[fo], s[so])
            np.testing.assert_array_equal(f.bent_normals[fo], s.bent_normals[so])


def test_long_random_history_of_cached_frames_equals_full_recomputes():
    # frames that change a few terms of each sum take the old ones out and put
    # the new ones in (fixed point, objao.solver.sums): over a long history of
    # random moves (parts pushed into each other and out, one sent beyond the
    # cull distance and back, a deforming object, an object added half way,
    # bent normals asked for now and then) every cached frame equals a full
    # recompute bit for bit; one rigid part moving alone computes only its own
    # pairs with the others
    rng = np.random.default_rng(11)
    scene = _assembly_scene(parts=6)
    tube = trimesh.creation.cylinder(radius=0.1, height=0.6, sections=12)
    rest = np.asarray(tube.vertices) + [0.2, 0.1, 0.3]
    deforming = scene.add(rest, tube.faces, motion="deforming", name="tube")
    rigid = [o for o in scene.objects if o.motion == "rigid"]
    poses = {o.index: np.eye(4) for o in rigid}
    scene.solve()
    buried_frames = culled_frames = 0
    buried = []

    def buries(k):   # receivers come out when rigid part k is sent away
        alone = _assembly_scene(parts=6)
        before = alone.solve(cache=False) and alone.stats["buried"]
        alone.update(alone.objects[rigid[k].index], transform=translation(40.0))
        return alone.solve(cache=False) and alone.stats["buried"] < before

    sent = next(k for k in range(len(rigid)) if buries(k))
    for frame in range(14):
        # frame 5: a part sent beyond the cull distance, alone (the receivers
        # it buried come out; no pair of theirs has a new term), frame 9 back
        movers = [sent] if frame in (5, 9) else rng.choice(len(rigid), size=rng.integers(1, 3),
                                                        replace=False)
        for k in movers:
            o = rigid[k]
            step = translation(*rng.normal(scale=0.05, size=3))
            poses[o.index] = (translation(40.0) @ poses[o.index] if frame == 5 else
                              translation(-40.0) @ poses[o.index] if frame == 9 else
                              step @ poses[o.index])
            scene.update(o, transform=poses[o.index])
        if frame % 3 == 0:
            bend = rest.copy()
            bend[:, 0] += 0.05 * np.sin(frame) * (bend[:, 2] - 0.3)
            scene.update(deforming, vertices=bend)
        if frame == 7:
            scene.add(trimesh.creation.icosphere(radius=0.15), motion="rigid",
                      transform=translation(0.1, 0.0, 0.2))
        bent = frame % 2 == 0
        cached = scene.solve(bent_normals=bent)
        stats = dict(scene.stats)
        full = scene.solve(cache=False, bent_normals=bent)
        assert stats == scene.stats or stats["computed"] < scene.stats["computed"]
        buried_frames += stats["buried"] > 0
        culled_frames += stats["culled"] > 0
        buried.append(stats["buried"])
        for o in scene.objects:
            np.testing.assert_array_equal(cached[o], full[o])
            if bent:
                np.testing.assert_array_equal(cached.bent_normals[o], full.bent_normals[o])
    assert buried_frames >= 10 and culled_frames >= 1
    assert buried[5] < buried[4] and buried[9] > buried[8]
    # one rigid part moved alone: its pairs both ways, nothing else
    n = len(scene.objects)
    mover = rigid[1]
    scene.update(mover, transform=translation(0.01) @ poses[mover.index])
    scene.solve()
    assert scene.stats["computed"] <= 2 * (n - 1)
    assert scene.stats["computed"] + scene.stats["reused"] + scene.stats["culled"] == n * n


def test_a_scene_moved_whole_far_from_the_origin_keeps_its_ao():
    # every object under the same rigid motion, 3e4 from the origin: each
    # pair is computed in its occluder's frame from the rounded relative pose,
    # which the common motion leaves the same, and the world-space tests
    # (cull, the boxes' reach, the offsets' reach) only skip work with a
    # margin that grows with the coordinates, so AO and bent normals come out
    # bit for bit, and a cached frame there equals a full recompute
    from objao.bench.rigid_scene import split_parts
    from objao.procedural import assembly
    v, f = assembly(parts=8, seed=3)
    far = rotation_z(0.7, 1e4, -3e4, 2e4) @ trimesh.transformations.rotation_matrix(
        0.4, [1.0, 0.0, 0.0])

    def scene_at(pose):
        scene = objao.Scene()
        for pv, pf, _ in split_parts(v, f):
            scene.add(pv, pf, motion="rigid", transform=pose)
        return scene

    here, there = scene_at(np.eye(4)), scene_at(far)
    a, b = here.solve(bent_normals=True), there.solve(bent_normals=True)
    assert here.stats["buried"] > 20
    full = there.solve(cache=False)
    for o, p in zip(here.objects, there.objects):
        np.testing.assert_array_equal(a[o], b[p])
        np.testing.assert_array_equal(b[p], full[p])
        # bent normals turn with the objects
        np.testing.assert_allclose(a.bent_normals[o] @ far[:3, :3].T, b.bent_normals[p],
                                   atol=1e-5)


def test_kept_bytes_counts_the_sums_and_the_sparse_terms(mixed_scene):
    # a scene keeps each object's int64 sums (a cell and a winding number per
    # vertex) and its pair terms' nonzero covers: more than the sums alone,
    # less than the terms held whole would take (48 float32 per vertex and
    # pair); a frame not kept keeps nothing
    scene, s, r, d, rest = mixed_scene
    assert scene.kept_bytes == 0
    scene.solve(cache=False)
    assert scene.kept_bytes == 0
    scene.solve()
    ncells = scene.cell_layout[0] * scene.cell_layout[1]
    sums = sum(len(o.rest) * (ncells + 1) * 8 for o in scene.objects)
    dense = sum(len(a.rest) * ncells * 4 * len(scene.objects) for a in scene.objects)
    assert sums < scene.kept_bytes < sums + dense


def test_objects_far_from_every_moved_one_are_left_out_and_still_right(monkeypatch):
    # two clusters 60 apart, beyond each other's cull distance: moving a ball
    # within one cluster leaves the other's objects unvisited (their AO as it
    # was); carried over to the other cluster, it matters to objects there
    # that had no term of it, and carried back, to those that now hold one:
    # every frame equals a full recompute
    import objao.scene.terms as terms_module
    visited = []
    pairs = terms_module._Frame.pairs

    def counted(frame, a, rec, whole):
        visited.append(a.index)
        return pairs(frame, a, rec, whole)

    monkeypatch.setattr(terms_module._Frame, "pairs", counted)
    scene = objao.Scene()
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
    for cx in (0.0, 60.0):
        floor = trimesh.creation.box(extents=[3, 3, 0.1])
        scene.add(floor.vertices + [cx, 0, -0.05], floor.faces)
        for k in range(3):
            scene.add(ball, motion="rigid", transform=translation(cx + 0.8 * k - 0.8, 0.0, 0.32))
    mover = scene.objects[1]
    far_cluster = {4, 5, 6, 7}   # the second floor and its balls
    scene.solve()
    for target, far_visited in ((translation(-0.6, 0.4, 0.32), False),   # within the first
                                (translation(59.5, 0.5, 0.32), True),    # over to the second
                                (translation(-0.8, -0.5, 0.32), True)):  # back: terms to drop
        visited.clear()
        scene.update(mover, transform=target)
        cached = scene.solve()
        assert bool(set(visited) & far_cluster) == far_visited
        full = scene.solve(cache=False)
        for o in scene.objects:
            np.testing.assert_array_equal(cached[o], full[o])
