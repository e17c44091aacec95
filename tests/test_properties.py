"""Property-based tests over random small scenes of overlapping parts (hypothesis).

Each property runs 40 derandomised examples in CI (profile "ci"); the nightly
profile (HYPOTHESIS_PROFILE=long, `test_long_property_profile`, marked slow)
runs 500 random ones.

The parts (boxes, icospheres, 8-sided cylinders, all convex and closed) are
drawn close together so that they overlap and occlude each other: each
example is assumed to have occluded vertices, and the AO of the methods is
compared with what Embree's rays see, not with bounds that a clamp guarantees.
"""
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh
from hypothesis import assume, given, strategies as st

import objao
from objao.raytrace import clamped_offsets, raytraced_accessibility
from objao.solver import (VIS_CELLS, VIS_SUM, exact_occlusion_sum, exact_winding_numbers,
                          hierarchy_occlusion)
from objao.hierarchy import build_hierarchy, refit

from reference import distance_to_triangles


def part(kind, size, centre, angle):
    if kind == 0:
        m = trimesh.creation.box(extents=[size, size * 0.7, size * 1.3])
    elif kind == 1:
        m = trimesh.creation.icosphere(subdivisions=1, radius=size / 2)
    else:
        m = trimesh.creation.cylinder(radius=size / 3, height=size, sections=8)
    m.apply_transform(trimesh.transformations.rotation_matrix(angle, [0.3, 0.5, 0.8]))
    return np.asarray(m.vertices) + centre, np.asarray(m.faces)


# parts of 0.3 to 1 across with centres in a box of 0.8: most pairs overlap or
# nearly touch, so every scene has occluded and buried vertices (the earlier
# strategy, centres in a box of 2, left no vertex below AO 0.99 in 15-26 of 40)
parts = st.tuples(st.integers(0, 2), st.floats(0.3, 1.0),
                  st.tuples(*[st.floats(-0.4, 0.4)] * 3), st.floats(0, 6.3))
scenes_st = st.lists(parts, min_size=2, max_size=4)


def build(spec):
    vs, fs, base = [], [], 0
    for kind, size, centre, angle in spec:
        v, f = part(kind, size, np.asarray(centre), angle)
        vs.append(v)
        fs.append(f + base)
        base += len(v)
    return np.vstack(vs), np.vstack(fs)


# a fixed receiver offset for the API calls below (the default follows the
# axis-aligned box, which a rotation changes)
OFFSET = 1e-4


def receivers_among_parts(spec, v, f, n):
    """Receivers placed as the API places them (pushed out by OFFSET, clamped to
    half the distance to a surface just above), and for each the largest
    winding number of a part other than its own (about 1 inside another part,
    0 clear of it) and the distance to the nearest other part's surface."""
    p = v + clamped_offsets(v[f], v, n, OFFSET)[:, None] * n
    winding = np.zeros(len(v))
    distance = np.full(len(v), np.inf)
    base = 0
    for kind, size, centre, angle in spec:
        pv, pf = part(kind, size, np.asarray(centre), angle)
        own = slice(base, base + len(pv))
        others = np.ones(len(v), dtype=bool)
        others[own] = False
        w = exact_winding_numbers(pv[pf], p)
        winding[others] = np.maximum(winding[others], w[others])
        distance[others] = np.minimum(distance[others], distance_to_triangles(p[others], pv[pf]))
        base += len(pv)
    return winding, distance


def clear_and_buried(spec, v, f, n):
    """Receivers clear of every other part (outside, and 2e-3 or more from its
    surface), and those buried inside another part. A receiver on another
    part's surface (parts that touch, as hypothesis likes to draw them) is
    neither: from there half the rays enter the other part, whose faces the
    form factors count from the front only, and which is right is moot."""
    winding, distance = receivers_among_parts(spec, v, f, n)
    return (winding < 0.1) & (distance > 2e-3), (winding > 0.9) & (distance > 2e-3)


def rigid(seed):
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q)), rng.uniform(-50, 50, 3)


def degrees(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip((a * b).sum(-1), -1.0, 1.0)))


@given(scenes_st)
def test_methods_see_what_the_rays_see(spec):
    # Reference: 1024 stratified Embree rays (per-vertex noise about 0.01).
    # Summed over the receivers clear of every other part, occlusion R by the
    # rays, S by the single-pass sum, C by the cells (exact and hierarchy):
    # - S >= R (to the rays' noise): the single pass counts every layer a ray
    #   would cross, and a ray from outside closed parts first meets a front
    #   face above the tangent plane (measured S/R >= 0.996 over 216 scenes);
    # - the cells hide at least as much as 0.9 R (measured C/R >= 0.946), and
    #   remove a quarter or more of what the single pass counts twice:
    #   C - R <= 0.75 (S - R) + 0.03 R (measured <= 0.5 (S - R) - 0.001 R on
    #   216 random scenes; near-coincident layers, which hypothesis finds,
    #   leave more: nested boxes C = 1.125 R where S = 1.68 R, two balls
    #   0.06 apart C = 1.18 R where S = 1.28 R). Occlusion scaled by 0.85
    #   breaks the first on any scene, by 1.15 the second on most. Two parts drawn at the same place are left out:
    #   their coincident faces fill the same partly covered cells twice
    #   (measured up to 1.27 R, the cells' known limit).
    # Receivers buried inside another part are fully occluded: AO 0. Those on
    # another part's surface are neither, and left out (clear_and_buried).
    assume(len(set(spec)) == len(spec))
    v, f = build(spec)
    n = objao.vertex_normals(v, f)
    clear, inside = clear_and_buried(spec, v, f, n)
    rays = objao.ambient_occlusion(v, f, method="raytrace", rays=1024, seed=1,
                                   offset=OFFSET).astype(float)
    r = (1 - rays)[clear].sum()
    assume(r >= 1.5)
    single = objao.ambient_occlusion(v, f, method="exact", offset=OFFSET).astype(float)
    assert np.isfinite(single).all()
    s = (1 - single)[clear].sum()
    assert s >= r - 0.004 * clear.sum()
    for kw in (dict(method="exact", visibility="cells"), dict(), dict(cull_hidden=True)):
        ao = objao.ambient_occlusion(v, f, offset=OFFSET, **kw).astype(float)
        assert np.isfinite(ao).all()
        c = (1 - ao)[clear].sum()
        assert c >= 0.9 * r, (kw, c / r)
        assert c - r <= 0.75 * (s - r) + 0.03 * r, (kw, c / r, s / r)
        assert np.abs(ao - rays)[clear].mean() < 0.01 + 0.75 * (s - r) / clear.sum(), kw
        if inside.any():
            assert ao[inside].max() < 0.05 and rays[inside].max() < 0.05, kw


@given(scenes_st, st.integers(0, 10**6), st.floats(0.01, 100.0))
def test_rigid_motion_and_uniform_scale(spec, seed, scale):
    # the hierarchy's tree is built in a normalised frame and the cells turn
    # with the surface; what remains is rounding at cell boundaries (mean
    # 1e-3), and a few vertices where a decision flips with rounding: an
    # offset clamp at its threshold, or coincident surfaces (two parts drawn
    # at the same place) seen as in plane or just in front (found by
    # hypothesis: 0.0106 at a duplicated pair; with overlapping parts the long
    # profile found 3 such vertices of 126, beside a duplicated pair)
    v, f = build(spec)
    q, t = rigid(seed)
    base = objao.ambient_occlusion(v, f).astype(float)
    assume(base.min() < 0.9)
    moved = objao.ambient_occlusion((v @ q.T) * scale + t, f).astype(float)
    err = np.abs(moved - base)
    assert err.mean() < 1e-3 and np.sum(err > 1e-2) <= max(4, 0.03 * len(err))
    assert err.max() < 0.1


@given(scenes_st)
def test_most_accurate_hierarchy_equals_exact(spec):
    v, f = build(spec)
    n = objao.vertex_normals(v, f)
    t = objao.geometry.vertex_tangents(v, f, n)
    p = v + 1e-4 * n
    # without polygon nodes every triangle is then exact, cells and all
    h = build_hierarchy(v, f, polygons=False)
    d = refit(h, v)
    hier, _ = hierarchy_occlusion(h, d, p, n, opening_eps=1e12, visibility=VIS_CELLS, tangents=t)
    exact = exact_occlusion_sum(v[f], p, n, visibility=VIS_CELLS, tangents=t)
    assume(exact.max() > 0.1)
    np.testing.assert_allclose(hier, exact, atol=1e-4)
    # with them, a flat convex region is one exact polygon: the same sum (its
    # cells' cover differs by the cut's resolution, tests/test_planar.py)
    h = build_hierarchy(v, f)
    d = refit(h, v)
    hier, _ = hierarchy_occlusion(h, d, p, n, opening_eps=1e12, visibility=VIS_SUM)
    exact = exact_occlusion_sum(v[f], p, n, visibility=VIS_SUM)
    np.testing.assert_allclose(hier, exact, atol=1e-9)


@given(scenes_st, parts)
def test_an_added_convex_part_hides_what_the_rays_say(spec, extra):
    # For receivers at fixed points outside the new part E (convex, closed):
    # - E's exact form-factor sum equals what E alone hides from 256 rays:
    #   every direction that meets a convex part meets its front once
    #   (per receiver within 0.06: the rays' noise; mean within 0.004);
    # - what E newly hides in the scene (rays, same directions) is at most that;
    # - with the cells, adding E never lowers occlusion.
    # (The API also clamps each receiver's offset to the nearest surface above
    # it, so a new occluder just above a vertex would move that receiver; the
    # property is about occluders, hence fixed points.)
    v, f = build(spec)
    n = objao.vertex_normals(v, f)
    t = objao.geometry.vertex_tangents(v, f, n)
    p = v + 1e-3 * n
    ev, ef = part(*extra[:2], np.asarray(extra[2]), extra[3])
    # outside E, and not on its surface (as in clear_and_buried; found by the
    # long profile: a part drawn 0.001 from E's place, whose receivers' rays
    # start in E's skin)
    outside = (exact_winding_numbers(ev[ef], p) < 0.5) & (distance_to_triangles(p, ev[ef]) > 2e-3)
    p, n, t = p[outside], n[outside], t[outside]
    assume(len(p) > 0)
    own = exact_occlusion_sum(ev[ef], p, n)
    assume(own.sum() >= 0.5)
    alone = 1 - raytraced_accessibility(ev[ef], p, n, rays=256, seed=3)
    assert np.abs(own - alone).max() < 0.06
    assert abs((own - alone).mean()) < 0.004
    before = 1 - raytraced_accessibility(v[f], p, n, rays=256, seed=3)
    more = np.vstack([v[f], ev[ef]])
    after = 1 - raytraced_accessibility(more, p, n, rays=256, seed=3)
    assert np.all(after >= before)  # the same rays: more geometry blocks more
    assert ((after - before) - own).mean() < 0.004
    cells_before = exact_occlusion_sum(v[f], p, n, visibility=VIS_CELLS, tangents=t)
    cells_after = exact_occlusion_sum(more, p, n, visibility=VIS_CELLS, tangents=t)
    assert np.all(cells_after >= cells_before - 1e-12)


@given(scenes_st, st.integers(0, 10**6))
def test_cached_scene_frame_equals_full_recompute(spec, seed):
    # cached equals full bit for bit; and the frame equals the API on the
    # joined mesh (the objects' trees differ from the joined mesh's: measured
    # mean 2e-4 on stacked plates, so 2e-3 mean and 0.05 at all but 2 %)
    scene = objao.Scene(offset=1e-3)
    objs = []
    for k, (kind, size, centre, angle) in enumerate(spec):
        v, f = part(kind, size, np.zeros(3), angle)
        t = np.eye(4)
        t[:3, 3] = centre
        motion = ("static", "rigid", "deforming")[k % 3]
        objs.append((scene.add(v if motion != "deforming" else v + centre, f, motion=motion,
                               transform=None if motion == "deforming" else t), v, f))
    scene.solve()
    q, tr = rigid(seed)
    for o, v, _ in objs:
        if o.motion == "rigid":
            t = np.eye(4)
            t[:3, :3] = q
            t[:3, 3] = tr * 0.01
            scene.update(o, transform=t)
        elif o.motion == "deforming":
            scene.update(o, vertices=o.vertices * 1.1)
    cached = scene.solve()
    full = scene.solve(cache=False)
    for o, _, _ in objs:
        # reused terms are made from the same numbers as recomputed ones
        np.testing.assert_array_equal(cached[o], full[o])
    joined_v = np.vstack([o.vertices for o, _, _ in objs])
    joined_f, base = [], 0
    for o, v, f in objs:
        joined_f.append(f + base)
        base += len(v)
    joined = objao.ambient_occlusion(joined_v, np.vstack(joined_f), offset=1e-3)
    got = np.concatenate([full[o] for o, _, _ in objs])
    assume(joined.min() < 0.9)
    err = np.abs(got.astype(float) - joined)
    assert err.mean() < 2e-3 and np.sum(err > 0.05) <= max(2, 0.02 * len(err))


@given(scenes_st, st.integers(0, 10**6))
def test_bent_normals_lean_as_the_rays_do_and_turn_with_the_mesh(spec, seed):
    # On occluded receivers clear of other parts (rays' AO < 0.9; above 0.05,
    # since with nothing open the rays fall back to the normal, found by the
    # long profile: 70 degrees from the cells' few open directions at AO 0.004;
    # receivers on another part's surface left out too, as above)
    # the hierarchy's bent normals against those of 256 rays: measured mean 0.3-5.3 degrees
    # over 80 scenes, where the plain normals are 8-45 degrees off; asked: under
    # 0.4 x the normals' error. They stay unit vectors above the tangent plane,
    # and a rigid motion turns them with the mesh (a fixed offset, since the
    # default follows the axis-aligned box; the same rounding at cell
    # boundaries as for AO, so most within 1e-3, all but a few flipped
    # decisions within 0.1 radians)
    assume(len(set(spec)) == len(spec))  # as in test_methods_see_what_the_rays_see
    v, f = build(spec)
    n = objao.vertex_normals(v, f)
    rays, ray_bent = objao.ambient_occlusion(v, f, method="raytrace", rays=256, seed=1,
                                             bent_normals=True, offset=OFFSET)
    pick = (rays > 0.05) & (rays < 0.9) & clear_and_buried(spec, v, f, n)[0]
    assume(pick.sum() >= 3)
    _, b0 = objao.ambient_occlusion(v, f, bent_normals=True, offset=OFFSET)
    np.testing.assert_allclose(np.linalg.norm(b0, axis=1), 1.0, atol=1e-5)
    assert np.all((b0 * n).sum(axis=1) >= -1e-5)
    err = degrees(b0[pick], ray_bent[pick])
    plain = degrees(n[pick], ray_bent[pick])
    # (a floor of 3 degrees: 256 rays leave about 1-2 degrees of noise in their
    # mean direction, which matters where the normals are only a few degrees off)
    assert err.mean() < max(0.4 * plain.mean(), 3.0), (err.mean(), plain.mean())
    q, t = rigid(seed)
    _, b1 = objao.ambient_occlusion(v @ q.T + t, f, bent_normals=True, offset=OFFSET)
    err = np.linalg.norm(b1 - b0 @ q.T, axis=1)
    assert np.median(err) < 1e-3 and np.sum(err > 0.1) <= max(2, 0.02 * len(err))


@pytest.mark.slow
@pytest.mark.nightly
def test_long_property_profile():
    """Nightly: the properties above with 500 random examples each
    (``python -m pytest -m nightly``; about 10 minutes on 2 cores)."""
    env = dict(os.environ, HYPOTHESIS_PROFILE="long")
    here = os.path.dirname(os.path.abspath(__file__))
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-m", "not slow", "--hypothesis-show-statistics",
                          os.path.join(here, "test_properties.py")],
                         env=env, cwd=os.path.dirname(here), capture_output=True, text=True)
    print(run.stdout[-6000:])
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    # the long profile did run: 500 valid examples of each property
    assert run.stdout.count("- 500 passing") >= 6, run.stdout[-3000:]
