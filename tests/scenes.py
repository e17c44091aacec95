"""Procedural meshes with known AO, shared by the tests (no objao imports)."""
import numpy as np
import trimesh


def grid(size=2.0, cells=20, height=0.0, up=True):
    """A square in the z = height plane, normal +z when ``up``."""
    s = np.linspace(-size / 2, size / 2, cells + 1)
    x, y = np.meshgrid(s, s, indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, height)])
    idx = np.arange(x.size).reshape(x.shape)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    f = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    if not up:
        f = f[:, ::-1]
    return v, f


def disc(radius, height, segments=720, facing_down=True):
    """A polygonal disc centred on the z axis at z = height."""
    t = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    rim = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.full(segments, height)])
    v = np.vstack([[0.0, 0.0, height], rim])
    i = np.arange(segments)
    f = np.column_stack([np.zeros(segments, int), 1 + i, 1 + (i + 1) % segments])
    if facing_down:
        f = f[:, ::-1]
    return v, f


def sphere(radius=1.0, centre=(0, 0, 0), subdivisions=4):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices) + np.asarray(centre, float), np.asarray(m.faces)


def room(size=1.0):
    """A closed cube whose faces point inwards."""
    m = trimesh.creation.box(extents=[size] * 3)
    return np.asarray(m.vertices), np.asarray(m.faces)[:, ::-1]


def wall(distance, height, half_width):
    """A vertical rectangle in the plane x = distance, from z = 0 to height, facing -x."""
    v = np.array([[distance, -half_width, 0.0], [distance, half_width, 0.0],
                  [distance, half_width, height], [distance, -half_width, height]])
    f = np.array([[0, 2, 1], [0, 3, 2]])
    return v, f


def combine(*parts):
    vs, fs, base = [], [], 0
    for v, f in parts:
        vs.append(np.asarray(v, float))
        fs.append(np.asarray(f) + base)
        base += len(v)
    return np.vstack(vs), np.vstack(fs)


def box_stack(count=4, extents=(10.0, 10.0, 0.2), pitch=0.5):
    """``count`` closed axis-aligned boxes stacked along z, ``pitch`` apart
    (the lowest centred at the origin): flat parts whose bounding spheres hold
    their neighbours."""
    box = trimesh.creation.box(extents=extents)
    return combine(*[(np.asarray(box.vertices) + [0, 0, pitch * k], box.faces)
                     for k in range(count)])


def sphere_above_plane(radius=0.3, height=0.6, cells=24, subdivisions=3):
    """A floating sphere over a plane: no occluder hides another from the plane."""
    return combine(grid(size=3.0, cells=cells), sphere(radius, (0, 0, height), subdivisions))


def rectangle(origin, u, w, nu, nw, skip=None):
    """A grid of nu x nw cells spanning origin + s u + t w (winding: normal u x w);
    ``skip(a, b)`` leaves cell (a, b) out."""
    i, j = np.meshgrid(np.arange(nu + 1), np.arange(nw + 1), indexing="ij")
    v = (np.asarray(origin, float) + (i.ravel() / nu)[:, None] * np.asarray(u, float)
         + (j.ravel() / nw)[:, None] * np.asarray(w, float))
    idx = np.arange(len(v)).reshape(nu + 1, nw + 1)
    f = []
    for a in range(nu):
        for b in range(nw):
            if skip is None or not skip(a, b):
                p, q, r, s = idx[a, b], idx[a + 1, b], idx[a + 1, b + 1], idx[a, b + 1]
                f += [[p, q, r], [p, r, s]]
    return v, np.array(f)


def room_with_window():
    """A 2 x 2 x 1 room, floor z = 0 (the first 11 x 11 vertices, a grid of
    0.2), faces turned inwards, and a square window [-0.6, 0.6]^2 cut out of
    the ceiling (z = 1). From a floor vertex nothing hides anything: the
    walls and ceiling cover the hemisphere once, except through the window."""
    parts = [rectangle([-1, -1, 0], [2, 0, 0], [0, 2, 0], 10, 10),
             rectangle([-1, -1, 1], [2, 0, 0], [0, 2, 0], 10, 10,
                       skip=lambda a, b: 2 <= a < 8 and 2 <= b < 8),
             rectangle([-1, -1, 0], [2, 0, 0], [0, 0, 1], 10, 5),
             rectangle([-1, 1, 0], [2, 0, 0], [0, 0, 1], 10, 5),
             rectangle([-1, -1, 0], [0, 2, 0], [0, 0, 1], 10, 5),
             rectangle([1, -1, 0], [0, 2, 0], [0, 0, 1], 10, 5)]
    v, f = combine(*parts)
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    outward = ((tri.mean(axis=1) - [0.0, 0.0, 0.5]) * n).sum(axis=1) > 0
    f[outward] = f[outward][:, ::-1]
    return v, f
