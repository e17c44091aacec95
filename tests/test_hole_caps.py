"""Caps over holes (objao.hole_caps): which holes are capped, the rims
against their definition, and the AO they give against real ray tracing of
the uncapped mesh."""
import os

import numpy as np
import pytest
import trimesh

import objao
from objao.hole_caps import boundary_loops, find_hole_caps

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "meshes")


def _grid(n, lo=-1.5, hi=1.5):
    """An (n + 1)^2 grid of the plane x = 0, faces facing -x."""
    u = np.linspace(lo, hi, n + 1)
    yy, zz = np.meshgrid(u, u, indexing="ij")
    v = np.column_stack([np.zeros(yy.size), yy.ravel(), zz.ravel()])
    idx = np.arange(yy.size).reshape(n + 1, n + 1)
    a, b, c, d = (idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(),
                  idx[:-1, 1:].ravel())
    f = np.concatenate([np.column_stack([a, c, b]), np.column_stack([a, d, c])])
    return v, f


def holed_sphere(cut=0.8, subdivisions=4):
    """A unit sphere, normals out, without its faces beyond x = cut: one hole."""
    s = trimesh.creation.icosphere(subdivisions)
    return trimesh.Trimesh(s.vertices, s.faces[s.triangles_center[:, 0] < cut], process=False)


def sphere_and_wall(gap=1.4):
    """The holed sphere and a wall at x = gap facing it, looking into the hole."""
    wv, wf = _grid(24)
    wv[:, 0] = gap
    wall = trimesh.Trimesh(wv, wf, process=False)
    return trimesh.util.concatenate([holed_sphere(), wall])


def slow_boundary_edges(vertices, faces):
    """The definition: undirected edges (between distinct positions) that
    exactly one face has, as the face runs them."""
    key = {tuple(p): i for i, p in enumerate(map(tuple, np.asarray(vertices)))}
    label = [key[tuple(p)] for p in map(tuple, np.asarray(vertices))]
    uses = {}
    for f in np.asarray(faces).tolist():
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            la, lb = label[a], label[b]
            if la != lb:
                uses.setdefault(frozenset((la, lb)), []).append((a, b))
    return sorted(e[0] for e in uses.values() if len(e) == 1)


def test_rims_are_the_boundary_edges_in_order():
    mesh = holed_sphere()
    rims = boundary_loops(mesh.vertices, mesh.faces)
    assert len(rims) == 1
    rim = rims[0][:, :2]
    assert sorted(map(tuple, rim.tolist())) == slow_boundary_edges(mesh.vertices, mesh.faces)
    # in order round the rim: each half-edge starts where the last one ended
    np.testing.assert_array_equal(rim[1:, 0], rim[:-1, 1])
    assert rim[0, 0] == rim[-1, 1]


def test_two_holes_and_a_seam():
    s = trimesh.creation.icosphere(3)
    c = s.triangles_center
    # two holes at right angles (opposite ones would make a tube: no caps)
    faces = s.faces[(c[:, 0] < 0.85) & (c[:, 2] < 0.85)]
    vertices = s.vertices.copy()
    # split the vertices of the faces with y > 0 (a seam, as a UV layout
    # makes): coincident copies that must not read as a hole
    upper = vertices[faces].mean(axis=1)[:, 1] > 0
    copies = np.unique(faces[upper])
    new_index = np.arange(len(vertices))
    new_index[copies] = len(vertices) + np.arange(len(copies))
    faces = faces.copy()
    faces[upper] = new_index[faces[upper]]
    vertices = np.concatenate([vertices, vertices[copies]])
    rims = boundary_loops(vertices, faces)
    assert len(rims) == 2
    got = sorted(map(tuple, np.concatenate(rims)[:, :2].tolist()))
    assert got == slow_boundary_edges(vertices, faces)
    caps = find_hole_caps(vertices, faces)
    assert caps is not None and caps.count == 2


def test_closed_meshes_have_no_caps():
    for mesh in (trimesh.creation.icosphere(2), trimesh.creation.box(),
                 trimesh.creation.torus(1.0, 0.3)):
        assert boundary_loops(mesh.vertices, mesh.faces) == []
        assert find_hole_caps(mesh.vertices, mesh.faces) is None


def test_only_holes_onto_an_inside_are_capped():
    sphere = holed_sphere()
    assert find_hole_caps(sphere.vertices, sphere.faces).count == 1
    # normals in: the hole opens onto the front of the far side, which counts already
    assert find_hole_caps(sphere.vertices, sphere.faces[:, ::-1]) is None
    # a plane's border is no hole (the cap would be as large as the plane)
    v, f = _grid(8)
    assert find_hole_caps(v, f) is None
    # a hemisphere's rim: the cap is half its area
    s = trimesh.creation.icosphere(3)
    bowl = s.faces[s.triangles_center[:, 2] < 0]
    assert find_hole_caps(s.vertices, bowl) is None
    # a tube open at both ends: through either end a ray leaves by the other
    tube = trimesh.creation.cylinder(radius=0.2, height=3.0, sections=24)
    side = np.abs(tube.face_normals[:, 2]) < 0.5
    assert find_hole_caps(tube.vertices, tube.faces[side]) is None


def test_the_apex_follows_rigid_motion_and_scale():
    mesh = holed_sphere()
    caps = find_hole_caps(mesh.vertices, mesh.faces)
    apex = caps.apexes(mesh.vertices)
    # sunk by the rim's radius (0.6) below its centre (x = 0.8), into the sphere
    rim = np.unique(np.concatenate(boundary_loops(mesh.vertices, mesh.faces))[:, :2])
    centre = mesh.vertices[rim].mean(axis=0)
    radius = np.linalg.norm(mesh.vertices[rim] - centre, axis=1).mean()
    np.testing.assert_allclose(apex[0], centre - [radius, 0, 0], atol=0.02 * radius)
    rot = trimesh.transformations.random_rotation_matrix(np.random.default_rng(3).random(3))
    moved = 2.5 * mesh.vertices @ rot[:3, :3].T + [1.0, -2.0, 0.5]
    np.testing.assert_allclose(caps.apexes(moved), 2.5 * apex @ rot[:3, :3].T + [1.0, -2.0, 0.5],
                               atol=1e-12)


@pytest.fixture(scope="module")
def wall_reference():
    """Ray tracing of the uncapped sphere and wall (4096 rays a vertex) and
    the wall's receivers facing the hole."""
    mesh = sphere_and_wall()
    v = mesh.vertices
    facing = (v[:, 0] > 1.3) & (np.hypot(v[:, 1], v[:, 2]) < 0.8)
    return mesh, objao.ambient_occlusion(mesh, method="raytrace", rays=4096), facing


def test_a_wall_looking_into_a_hole_against_ray_tracing(wall_reference):
    # The wall sees the sphere's inside through the hole: ray tracing of the
    # uncapped mesh (4096 rays a vertex: noise about 0.008 a vertex, 0.001 in
    # the mean over the wall's 129 receivers facing the hole) counts it;
    # without caps the hierarchy and the exact sum count only front faces and
    # came out 0.31 too light there. Measured with caps: hierarchy MAE 0.011,
    # exact sum 0.0045 (bounds 0.03, twice and more; occlusion scaled by 0.85
    # moves the wall's mean by 0.06)
    mesh, ref, facing = wall_reference
    v = mesh.vertices
    assert facing.sum() > 100
    capped = objao.ambient_occlusion(mesh)
    exact = objao.ambient_occlusion(mesh, method="exact")
    uncapped = objao.ambient_occlusion(mesh, hole_caps=False)
    assert np.abs(capped - ref)[facing].mean() < 0.03
    assert np.abs(exact - ref)[facing].mean() < 0.03
    assert (uncapped - ref)[facing].mean() > 0.2
    # the rest of the scene keeps its accuracy
    assert np.abs(capped - ref).mean() < 0.006
    assert capped.shape == (len(v),) and capped.dtype == np.float32


def test_the_most_accurate_knob_equals_exact_with_caps():
    # with every node opened, the hierarchy's plain sum is the exact sum of
    # the same triangles, caps included (cells differ: the wall's flat faces
    # are a polygon node whose deposits are laid as one polygon)
    mesh = sphere_and_wall()
    exact = objao.ambient_occlusion(mesh, method="exact", visibility="sum")
    fine = objao.ambient_occlusion(mesh, opening_eps=1e12, visibility="sum")
    np.testing.assert_allclose(fine, exact, atol=1e-6)
    uncapped = objao.ambient_occlusion(mesh, method="exact", visibility="sum", hole_caps=False)
    assert (uncapped - exact).mean() > 0.02  # measured 0.046: the caps are in both


def test_frames_move_the_caps(wall_reference):
    # a frame's caps are those found on it afresh, and its AO is the rest
    # pose's (rigid motion and uniform scale; ray traced once, at rest)
    mesh, ref, facing = wall_reference
    rot = trimesh.transformations.rotation_matrix(0.7, [0, 0, 1])[:3, :3]
    moved = mesh.vertices @ rot.T * 1.7 + [0.3, 0.1, -0.2]
    solver = objao.HierarchicalAO(mesh.vertices, mesh.faces)
    assert solver.caps.count == 1
    np.testing.assert_allclose(solver.caps.occluder_vertices(moved),
                               find_hole_caps(moved, mesh.faces).occluder_vertices(moved),
                               atol=1e-12)
    got = solver.solve(moved)
    assert np.abs(got - ref)[facing].mean() < 0.03
    uncapped = objao.HierarchicalAO(mesh.vertices, mesh.faces, hole_caps=False).solve(moved)
    assert (uncapped - ref)[facing].mean() > 0.2


def test_a_scene_object_keeps_its_caps():
    mesh = sphere_and_wall()
    scene = objao.Scene()
    obj = scene.add(mesh)
    np.testing.assert_allclose(scene.solve()[obj], objao.ambient_occlusion(mesh), atol=1e-5)
    limited = objao.Scene(max_distance=0.5)
    assert limited.add(mesh).caps is None


def test_caps_are_off_with_a_distance_limit():
    mesh = sphere_and_wall()
    a = objao.ambient_occlusion(mesh, max_distance=0.5)
    b = objao.ambient_occlusion(mesh, max_distance=0.5, hole_caps=False)
    np.testing.assert_array_equal(a, b)


def test_texels_see_the_caps():
    mesh = sphere_and_wall()
    v = mesh.vertices
    facing = np.flatnonzero((v[:, 0] > 1.3) & (np.hypot(v[:, 1], v[:, 2]) < 0.8))
    normals = np.tile([-1.0, 0.0, 0.0], (len(facing), 1))
    points = v[facing] + [-1e-3, 0, 0]
    capped = objao.ambient_occlusion_at(mesh, points, normals)
    ref = objao.ambient_occlusion_at(mesh, points, normals, method="raytrace", rays=4096)
    uncapped = objao.ambient_occlusion_at(mesh, points, normals, hole_caps=False)
    assert np.abs(capped - ref).mean() < 0.03
    assert (uncapped - ref).mean() > 0.2


BUNNY = os.path.join(SHARED, "stanford-bunny.obj")


@pytest.mark.skipif(not os.path.exists(BUNNY), reason="needs ../shared/meshes")
def test_the_bunny_near_its_holes():
    # The bunny's five holes in its base: its 1146 vertices within three
    # edges of a rim came out 0.039 too light without caps (MAE 0.039). With
    # them, measured: MAE 0.0115, bias -0.0093 (the cells' sum runs dark
    # there). Bound 0.015; occlusion scaled by 0.85 or 1.15 gives 0.020 / 0.027
    mesh = objao.load_mesh(BUNNY)
    ref = np.load(os.path.join(SHARED, "gt", "stanford-bunny.obj.cos.npy"))
    rims = np.unique(np.concatenate(boundary_loops(mesh.vertices, mesh.faces))[:, :2])
    near = np.zeros(len(ref), bool)
    near[rims] = True
    neighbours = mesh.vertex_neighbors
    for _ in range(3):
        near[np.concatenate([neighbours[i] for i in np.flatnonzero(near)])] = True
    ao = objao.ambient_occlusion(mesh)
    assert np.abs(ao - ref)[near].mean() < 0.015
    uncapped = objao.ambient_occlusion(mesh, hole_caps=False)
    assert (uncapped - ref)[near].mean() > 0.03


def test_command_line_caps_and_no_caps(tmp_path):
    from objao.cli import main
    mesh = sphere_and_wall()
    src = tmp_path / "holed.ply"
    mesh.export(src)
    loaded = objao.load_mesh(str(src))
    for flag, caps in (([], True), (["--no-hole-caps"], False)):
        out = tmp_path / f"ao{len(flag)}.npy"
        assert main(["bake", str(src), "-o", str(out), "-q"] + flag) == 0
        np.testing.assert_array_equal(objao.read_ao(out),
                                      objao.ambient_occlusion(loaded, hole_caps=caps))
    assert (objao.read_ao(tmp_path / "ao1.npy") - objao.read_ao(tmp_path / "ao0.npy")).mean() > 0.01


def test_holes_touching_at_a_vertex_and_a_degenerate_face():
    # two one-face holes sharing a corner (the rims pinch there: their cycles
    # are ambiguous and left out), and a zero-area face on a third hole's rim:
    # no crash, the user's vertices untouched, AO finite in [0, 1]
    s = trimesh.creation.icosphere(3)
    v, f = s.vertices.copy(), s.faces.copy()
    corner = f[0, 0]
    around = np.flatnonzero((f == corner).any(axis=1))
    first = around[0]
    other = next(k for k in around[1:] if len(set(f[k]) & set(f[first])) == 1)
    keep = np.ones(len(f), bool)
    keep[[first, other]] = False
    far = int(np.argmin(s.triangles_center @ s.triangles_center[first]))
    keep[far] = False
    f = np.vstack([f[keep], [[f[far][0], f[far][0], f[far][1]]]])
    caps = find_hole_caps(v, f)
    assert caps is None or caps.count <= 1
    before = v.copy()
    ao = objao.ambient_occlusion(v, f)
    np.testing.assert_array_equal(v, before)
    assert ao.shape == (len(v),) and np.isfinite(ao).all()
    assert ao.min() >= 0.0 and ao.max() <= 1.0
