"""Procedural scenes, among them the hard cases where occluders stack.

Each function returns ``(vertices, faces)`` numpy arrays and is deterministic.
They need nothing of objao beyond trimesh and numpy, and serve the tests, the
benchmarks and the notebooks alike.
"""
import numpy as np

__all__ = ["assembly", "nested_shells", "stacked_plates", "box_of_balls", "HARD_SCENES",
           "concatenate", "lowpoly_yard"]


def concatenate(parts):
    """Join ``(vertices, faces)`` parts into one mesh, in order."""
    vs, fs, base = [], [], 0
    for v, f in parts:
        vs.append(np.asarray(v, dtype=np.float64))
        fs.append(np.asarray(f, dtype=np.int64) + base)
        base += len(v)
    return np.vstack(vs), np.vstack(fs)


def _box(extents, centre, max_edge=None):
    import trimesh
    from trimesh.remesh import subdivide_to_size

    m = trimesh.creation.box(extents=extents)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    if max_edge is not None:
        v, f = subdivide_to_size(v, f, max_edge=max_edge)
    return v + np.asarray(centre, float), f


def assembly(parts=60, seed=0):
    """A gearbox-like pile of boxes and cylinders that touch and interpenetrate."""
    import trimesh

    rng = np.random.default_rng(seed)
    out = []
    for k in range(parts):
        centre = rng.uniform(-1, 1, 3) * np.array([1.0, 1.0, 0.6])
        if k % 2 == 0:
            v, f = _box(rng.uniform(0.15, 0.6, 3), centre, max_edge=0.12)
        else:
            m = trimesh.creation.cylinder(radius=rng.uniform(0.08, 0.3),
                                          height=rng.uniform(0.2, 0.9), sections=24)
            axis = rng.normal(size=3)
            m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], axis))
            v, f = np.asarray(m.vertices) + centre, np.asarray(m.faces)
        out.append((v, f))
    return concatenate(out)


def _sphere_cap(radius, subdivisions, keep_below, inward):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    keep = v[f].mean(axis=1)[:, 2] < keep_below * radius
    f = f[keep]
    if inward:
        f = f[:, ::-1]
    used = np.unique(f)
    remap = np.full(len(v), -1)
    remap[used] = np.arange(len(used))
    return v[used], remap[f]


def nested_shells(shells=4, thickness=0.06, subdivisions=4):
    """Concentric thick spherical shells, each with an opening, alternately up and down.

    Looking out through one shell's opening a receiver sees the next shell;
    through the solid part it would see that shell again behind the first,
    which a plain sum counts twice.
    """
    parts = []
    for k in range(shells):
        r = 0.4 + 0.3 * k
        flip = 1.0 if k % 2 == 0 else -1.0
        for radius, inward in ((r, False), (r - thickness, True)):
            v, f = _sphere_cap(radius, subdivisions, 0.55, inward)
            v = v * np.array([1.0, 1.0, flip])
            if flip < 0:
                f = f[:, ::-1]  # mirroring flips the winding; restore it
            parts.append((v, f))
    return concatenate(parts)


def stacked_plates(plates=8, gap=0.12, size=1.6, thickness=0.03):
    """Parallel square plates with small gaps, a little shifted from each other."""
    parts = []
    for k in range(plates):
        shift = 0.15 * np.array([np.sin(k), np.cos(k), 0.0])
        parts.append(_box([size, size, thickness], shift + [0, 0, k * (gap + thickness)],
                          max_edge=0.1))
    return concatenate(parts)


def box_of_balls(balls=30, seed=1):
    """An open box (floor and four walls, thick) holding a heap of balls."""
    import trimesh

    rng = np.random.default_rng(seed)
    parts = [_box([2.0, 2.0, 0.05], [0, 0, -0.025], max_edge=0.1)]
    for sx, sy, ex in ((1, 0, [0.05, 2.0, 0.8]), (-1, 0, [0.05, 2.0, 0.8]),
                       (0, 1, [2.0, 0.05, 0.8]), (0, -1, [2.0, 0.05, 0.8])):
        parts.append(_box(ex, [sx * 1.025, sy * 1.025, 0.4], max_edge=0.1))
    for _ in range(balls):
        r = rng.uniform(0.12, 0.25)
        c = np.array([rng.uniform(-0.95 + r, 0.95 - r), rng.uniform(-0.95 + r, 0.95 - r),
                      rng.uniform(r, 0.7)])
        m = trimesh.creation.icosphere(subdivisions=2, radius=r)
        parts.append((np.asarray(m.vertices) + c, np.asarray(m.faces)))
    return concatenate(parts)


def lowpoly_yard():
    """A low-polygon asset of about 200 triangles, z up: a floor slab, a wall,
    two stacked crates (the lower one turned), an octagonal column and a
    plank on two trestles. Large faces with contact shadows inside them, the
    case where a per-vertex bake has nothing to show and a map does."""
    import trimesh

    def box(extents, centre, turn=0.0):
        m = trimesh.creation.box(extents=extents)
        m.apply_transform(trimesh.transformations.rotation_matrix(np.radians(turn), [0, 0, 1]))
        m.apply_translation(centre)
        return np.asarray(m.vertices), np.asarray(m.faces)

    column = trimesh.creation.cylinder(radius=0.35, height=2.0, sections=8)
    column.apply_translation((1.6, 0.9, 1.0))
    return concatenate([
        box((6.0, 5.0, 0.2), (0.0, 0.0, -0.1)),                 # floor slab
        box((5.0, 0.3, 1.6), (-0.2, 2.0, 0.8)),                 # wall at the back
        box((1.0, 1.0, 1.0), (-1.4, 0.6, 0.5), turn=20.0),      # crate
        box((0.55, 0.55, 0.55), (-1.35, 0.55, 1.275), turn=-10.0),  # crate on the crate
        (np.asarray(column.vertices), np.asarray(column.faces)),
        box((2.2, 0.5, 0.08), (0.6, -1.2, 0.54)),               # plank
        box((0.12, 0.45, 0.5), (-0.3, -1.2, 0.25)),             # trestles
        box((0.12, 0.45, 0.5), (1.5, -1.2, 0.25)),
    ])


HARD_SCENES = {
    "assembly-60": assembly,
    "nested-shells": nested_shells,
    "stacked-plates": stacked_plates,
    "box-of-balls": box_of_balls,
}
