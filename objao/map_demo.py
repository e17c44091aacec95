"""``objao demo --map``: a low-polygon asset baked per vertex beside its AO map.

The asset (:func:`objao.procedural.lowpoly_yard`, about 200 triangles) gets
one UV chart per flat face (:func:`objao.planar_unwrap`), per-vertex AO
(:func:`objao.ambient_occlusion`, at its few corners) and a map
(:func:`objao.bake_ao_map`); the picture shows both from one camera, and the
map itself.
"""
import os
import time

import numpy as np

from .aomap import bake_ao_map
from .api import ambient_occlusion
from .io.ao_maps import save_ao_map
from .procedural import lowpoly_yard
from .render import Camera, render_image, render_texture, save_picture
from .uv_layout import planar_unwrap

__all__ = ["lowpoly_map_demo"]


def lowpoly_map_demo(output_dir, size=512, padding=4, width=480, height=360):
    """Bake the low-poly yard per vertex and as a ``size`` map; write
    ``lowpoly_yard_ao.png`` (the map), ``lowpoly_yard.glb`` (the mesh with the
    map as its occlusionTexture) and ``lowpoly_vertex_vs_map.png`` (the
    picture) into ``output_dir``.

    Returns
    -------
    dict
        Paths written, vertex and texel counts, seconds of each bake.
    """
    from .map_bake import _write_new_glb

    os.makedirs(output_dir, exist_ok=True)
    yard_v, yard_f = lowpoly_yard()
    mesh = planar_unwrap(yard_v, size, padding=padding, faces=yard_f)
    v, f, uv = np.asarray(mesh.vertices), np.asarray(mesh.faces), mesh.visual.uv
    t0 = time.perf_counter()
    per_vertex = ambient_occlusion(mesh)
    vertex_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    image = bake_ao_map(mesh, size, padding=padding)
    map_s = time.perf_counter() - t0
    texels = int(np.isfinite(image).sum())
    camera = Camera(azimuth=-35.0, elevation=32.0, up="z", fill=0.95)
    panels = [render_image(v, f, per_vertex, camera, width, height),
              render_texture(v, f, uv, image, camera, width, height)]
    flat = np.nan_to_num(image, nan=1.0)
    panels.append(np.repeat(flat[..., None], 3, axis=2))
    paths = {"map": os.path.join(output_dir, "lowpoly_yard_ao.png"),
             "glb": os.path.join(output_dir, "lowpoly_yard.glb"),
             "picture": os.path.join(output_dir, "lowpoly_vertex_vs_map.png")}
    save_picture(paths["picture"], panels,
                 [f"per vertex ({len(v)} vertices)", f"AO map, {size} x {size}",
                  "the map (one chart per face)"])
    save_ao_map(paths["map"], image)
    _write_new_glb(paths["glb"], mesh, uv, image)
    return {**paths, "vertices": len(v), "triangles": len(f), "texels": texels,
            "vertex_seconds": vertex_s, "map_seconds": map_s}
