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


def sphere_above_plane(radius=0.3, height=0.6, cells=24, subdivisions=3):
    """A floating sphere over a plane: no occluder hides another from the plane."""
    return combine(grid(size=3.0, cells=cells), sphere(radius, (0, 0, height), subdivisions))
