"""Build data/default_scene.ply, the scene that ``objao demo`` bakes.

A ground plane with the libigl knight (libigl/libigl-tutorial-data :
decimated-knight.off, copied here as knight.off), a sphere resting on the
ground, a torus lying flat, and a stack of two boxes: contact shadows, a
crevice under the sphere, a hole in the torus and inside corners between the
boxes, all in one small mesh. Every part is tessellated finely enough that AO
varies smoothly across it. Y is up.

Run from the project root: ``python data/make_default_scene.py``.
"""
import os

import numpy as np
import trimesh
from trimesh.creation import box, icosphere, torus
from trimesh.remesh import subdivide_to_size

HERE = os.path.dirname(os.path.abspath(__file__))


def ground(size=2.0, cells=56, y=0.0):
    s = np.linspace(-size / 2, size / 2, cells + 1)
    x, z = np.meshgrid(s, s, indexing="ij")
    vertices = np.column_stack([x.ravel(), np.full(x.size, y), z.ravel()])
    idx = np.arange(x.size).reshape(x.shape)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    # wound so that the normal points up (+y)
    faces = np.concatenate([np.column_stack([a, d, b]), np.column_stack([b, d, c])])
    return trimesh.Trimesh(vertices, faces, process=False)


def fine_box(extents, centre, max_edge):
    m = box(extents=extents)
    v, f = subdivide_to_size(m.vertices, m.faces, max_edge=max_edge)
    return trimesh.Trimesh(v + centre, f, process=False)


def main():
    knight = trimesh.load(os.path.join(HERE, "knight.off"), process=False)
    knight.apply_translation([-0.5, -knight.bounds[0, 1], -0.5])

    sphere = icosphere(subdivisions=3, radius=0.22)
    sphere.apply_translation([0.55, 0.22, 0.15])

    ring = torus(major_radius=0.2, minor_radius=0.06, major_sections=48, minor_sections=16)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    ring.apply_translation([-0.45, 0.06, 0.35])

    lower = fine_box([0.5, 0.3, 0.4], [0.1, 0.15, -0.6], 0.05)
    upper = fine_box([0.3, 0.2, 0.3], [0.05, 0.4, -0.6], 0.05)

    parts = [ground(), knight, sphere, ring, lower, upper]
    scene = trimesh.util.concatenate(parts)
    scene = trimesh.Trimesh(scene.vertices, scene.faces, process=False)
    out = os.path.join(HERE, "default_scene.ply")
    scene.export(out, encoding="binary")
    print(f"wrote {out}: {len(scene.vertices)} vertices, {len(scene.faces)} faces")


if __name__ == "__main__":
    main()
