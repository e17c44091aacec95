"""The methods the accuracy-vs-time tables compare, written ``NAME[:N]``.

``raytrace:64`` (N rays), ``hierarchy:8`` (N = opening_eps, saturating
cells), ``hierarchy-cull:8`` (cells with ``cull_hidden=True``),
``hierarchy-sum:8`` and ``hierarchy-bunnell:8`` (other visibility
treatments), ``exact`` and ``exact-cells``; ``embree-plain:16`` is the
baseline that objao's ray mode is compared with, a plain embreex call with
numpy-made random cosine-weighted rays, one thread. Every time covers the
whole call, hierarchy build included.
"""
import time

import numpy as np

from ..api import RECEIVER_OFFSET, HierarchicalAO, ambient_occlusion
from ..geometry import bounding_diagonal

__all__ = ["METHOD_NAMES", "parse_method", "run_method", "plain_embree_ao"]

# the hierarchy's variants and the visibility each uses
_HIERARCHY = {"hierarchy": "cells", "hierarchy-sum": "sum", "hierarchy-bunnell": "bunnell",
              "hierarchy-cull": "cells"}
METHOD_NAMES = ("raytrace", "embree-plain", "exact", "exact-cells") + tuple(_HIERARCHY)


def parse_method(spec):
    """``"hierarchy:8"`` -> ``("hierarchy", 8.0)``; ``"exact"`` -> ``("exact", None)``."""
    name, _, arg = spec.partition(":")
    if name not in METHOD_NAMES:
        raise ValueError(f"unknown method {spec!r}: use NAME[:N] with NAME one of "
                         f"{', '.join(METHOD_NAMES)}")
    try:
        return name, (float(arg) if arg else None)
    except ValueError:
        raise ValueError(f"method {spec!r}: N must be a number") from None


def plain_embree_ao(vertices, faces, normals, rays, seed=0):
    """The plain embreex loop: numpy random cosine rays for all vertices, one call.

    This is what a user would write in a few lines without objao; it is the
    baseline for the ray mode's speed.
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, vertices[faces].astype(np.float32))
    rng = np.random.default_rng(seed)
    n = len(vertices)
    u = rng.random((n * rays, 2))
    r, phi = np.sqrt(u[:, 0]), 2 * np.pi * u[:, 1]
    local = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u[:, 0])])
    nrm = np.repeat(normals, rays, axis=0)
    helper = np.where(np.abs(nrm[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(nrm, helper)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(nrm, t)
    dirs = local[:, :1] * t + local[:, 1:2] * b + local[:, 2:] * nrm
    org = np.repeat(vertices + RECEIVER_OFFSET * bounding_diagonal(vertices) * normals, rays, axis=0)
    hit = scene.run(org.astype(np.float32), dirs.astype(np.float32), query="OCCLUDED")
    return 1.0 - (hit >= 0).reshape(n, rays).mean(axis=1)


def run_method(spec, mesh, vertices, faces, normals):
    """AO by the method ``spec``, and the extra columns it reports (a dict:
    the hierarchy's build and walk seconds and its walk's visits)."""
    name, arg = parse_method(spec)
    if name == "embree-plain":
        return plain_embree_ao(vertices, faces, normals, int(arg or 64)), {}
    if name == "raytrace":
        return ambient_occlusion(mesh, method="raytrace", rays=int(arg or 64), normals=normals), {}
    if name in _HIERARCHY:
        # what ambient_occlusion does, split so that the walk's visits can be counted
        t0 = time.perf_counter()
        solver = HierarchicalAO(vertices, faces, opening_eps=arg or 8.0,
                                visibility=_HIERARCHY[name], cull_hidden=name == "hierarchy-cull")
        t1 = time.perf_counter()
        ao = solver.solve(normals=normals)
        t2 = time.perf_counter()
        visits = float(solver.last_visits.sum())
        return ao, {"build_s": t1 - t0, "solve_s": t2 - t1,
                    "visits_per_receiver": visits / max(len(vertices), 1),
                    "exact_per_receiver": float(solver.last_exact.sum()) / max(len(vertices), 1),
                    # node and triangle visits of the last walk (Bunnell walks twice)
                    "visits_per_s": visits / max(t2 - t1, 1e-12)}
    if name == "exact-cells":
        return ambient_occlusion(mesh, method="exact", visibility="cells", normals=normals), {}
    return ambient_occlusion(mesh, method=name, normals=normals), {}
