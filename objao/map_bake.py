"""Bake an AO map from a mesh file: :func:`bake_map_file`.

* glTF/GLB in, ``.glb``/``.gltf`` out: the asset kept (:mod:`objao.assets`),
  one map per material, written as the material's ``occlusionTexture``; the
  whole default scene shadows every map.
* Any mesh in, ``.png`` (8/16 bit), ``.exr`` or ``.npy`` out: one map of all
  triangles with UVs (a glTF asset's ``TEXCOORD_n``, an OBJ's ``vt``, a PLY's
  ``s, t``...).
* A mesh other than glTF in, ``.glb`` out: a new GLB of the mesh with its UVs
  and the map as its material's ``occlusionTexture``; with ``unwrap=True``
  the UVs are made first (xatlas), so a mesh without UVs gets a map too.
"""
import os
import time

import numpy as np

from .aomap import (ADAPTIVE_TOLERANCE, DEFAULT_CREASE_ANGLE, DEFAULT_PADDING, _check_padding,
                    _default_offset, _no_uv_error, assemble_map, mesh_uv, solve_texels,
                    solve_texels_adaptive)
from .assets import FAMILIES, read_asset
from .assets.common import atomic_write
from .assets.gltf_maps import map_groups, write_occlusion_maps
from .errors import InvalidOptionError, MeshFileError
from .geometry import validate_vertices
from .io import load_mesh
from .io.ao_maps import map_image_bytes, save_ao_map
from .io.formats import extension, map_format, map_formats, one_of
from .texels import (TexelReceivers, corner_normals, map_shape, texel_receivers, texel_stencils,
                     uv_to_pixels)
from .uv_layout import unwrap_mesh

__all__ = ["bake_map_file", "MAP_OUTPUTS", "MAP_NORMALS"]

MAP_OUTPUTS = map_formats() + (".glb", ".gltf")
MAP_NORMALS = ("auto", "angle")


def _file_corner_normals(vertices, faces, file_normals, crease_angle):
    """Per-corner normals: the file's where it has them and they face the
    triangle's side, else the creased normals of the faces."""
    out = corner_normals(vertices, faces, crease_angle)
    given = file_normals[faces]                                   # (F, 3, 3)
    tri = vertices[faces]
    face_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    use = np.isfinite(given).all(axis=2) & ((given * face_normal[:, None, :]).sum(axis=2) > 0)
    out[use] = given[use]
    return out, int(use.sum())


def _check(input_path, output_path, unwrap, normals):
    ext = extension(output_path)
    if ext not in MAP_OUTPUTS:
        raise InvalidOptionError(f"an AO map is written to {one_of(MAP_OUTPUTS)}, not "
                                 f"{os.path.basename(output_path)!r}")
    if normals not in MAP_NORMALS:
        raise InvalidOptionError(f"normals for a map are {one_of(MAP_NORMALS)}, got "
                                 f"{normals!r} (maps interpolate angle-weighted normals)")
    gltf_in = FAMILIES.get(extension(input_path)) == "gltf"
    if unwrap and (gltf_in or ext not in (".glb",)):
        raise InvalidOptionError(
            "unwrapping makes new UVs, which only a new mesh can hold: bake a mesh file that "
            "is not glTF into a .glb (the unwrapped mesh with its map), or unwrap in Python "
            "(objao.unwrap_mesh) and save the mesh yourself")
    if ext == ".gltf" and not gltf_in:
        raise InvalidOptionError("a .gltf map output keeps a glTF input's asset; for "
                                 f"{os.path.basename(input_path)} write .glb")
    if not os.path.exists(input_path):
        raise FileNotFoundError(f"mesh file not found: {input_path}")
    return ext, gltf_in


def bake_map_file(input_path, output_path, size=1024, *, padding=DEFAULT_PADDING, bits=None,
                  unwrap=False, texcoord=None, normals="auto", crease_angle=DEFAULT_CREASE_ANGLE,
                  progress=None, before_ao=None, adaptive=False,
                  adaptive_tolerance=ADAPTIVE_TOLERANCE, **options):
    """Bake an AO map of a mesh file and write it (see the module's notes).

    Parameters
    ----------
    input_path, output_path : str or os.PathLike
        Output ``.png``, ``.exr``, ``.npy`` (the map), or ``.glb``/``.gltf``
        (the asset, or a new GLB, with the map as ``occlusionTexture``).
    size : int or (int, int)
        The map's side or ``(height, width)`` (each material's, for glTF).
    padding : int
        Texels of edge padding around the charts.
    bits : int, optional
        PNG 8 (default) or 16; EXR 32 (default) or 16. Maps inside glTF are
        8-bit PNGs.
    unwrap : bool
        Make UVs with xatlas first (a non-glTF input written to ``.glb``).
    texcoord : int, optional
        glTF: the ``TEXCOORD_n`` set (default: the one a material's
        ``occlusionTexture`` already uses, else 0).
    normals : {"auto", "angle"}
        Receiver normals: the file's own where a glTF asset has them
        (``"auto"``), else angle-weighted per corner with ``crease_angle``.
    before_ao : callable, optional
        Called with the number of texels once they are known, before the AO
        (the CLI's kernel warm-up and progress bar).
    adaptive, adaptive_tolerance
        As for :func:`objao.bake_ao_map`: solve a quarter of the texels and
        interpolate the others where their solved neighbours agree
        (``record["solved"]``: the share solved).
    **options
        As for :func:`objao.bake_ao_map` (``method``, ``opening_eps``,
        ``rays``, ``seed``, ``max_distance``, ``falloff``, ``visibility``...).

    Returns
    -------
    dict
        ``input``, ``output``, ``size`` (height, width), ``maps``, ``texels``
        (receivers baked), ``overlaps`` (texels two triangles claim),
        ``seconds`` (the AO), ``mean_ao`` (over the texels), ``kept`` (the
        input's asset kept), ``file_normals`` (corners with the file's normal),
        ``without_uv`` (glTF primitives left out for want of UVs).
    """
    input_path, output_path = os.fspath(input_path), os.fspath(output_path)
    ext, gltf_in = _check(input_path, output_path, unwrap, normals)
    shape = map_shape(size)
    padding = _check_padding(padding)
    fmt = map_format(output_path)
    if fmt is not None:
        if bits is not None and bits not in fmt.bits:
            raise InvalidOptionError(f"{fmt.extension} maps are written with "
                                     f"{one_of(str(b) for b in fmt.bits)} bits, not {bits!r}")
        if fmt.missing() is not None:
            from .errors import BackendUnavailableError
            raise BackendUnavailableError(fmt.missing())
    elif bits not in (None, 8):
        raise InvalidOptionError("maps inside glTF are 8-bit PNGs: leave bits out")
    if "normals" in options:
        raise InvalidOptionError("normals is a choice here: 'auto' or 'angle'")
    record = {"input": input_path, "output": output_path, "size": shape, "kept": False,
              "file_normals": 0, "without_uv": 0}
    if gltf_in:
        asset = read_asset(input_path)
        every = map_groups(asset, texcoord)
        groups = [g for g in every if len(g.faces)]
        record["without_uv"] = sum(g.without_uv for g in every)
        if not groups:
            raise MeshFileError(f"{input_path}: no triangle primitive has TEXCOORD_"
                                f"{0 if texcoord is None else texcoord}, so an AO map has "
                                "nowhere to go (a map needs UVs)")
        parts = asset.parts
        base = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        occ_v = validate_vertices(np.vstack([p.vertices for p in parts]))
        occ_f = np.vstack([p.faces + b for p, b in zip(parts, base)])
        # an image holds one map: every material's texels in it, as one mesh
        sources = groups if ext in (".glb", ".gltf") else [_joined(groups)]
        receivers = []
        layouts = []   # what each map's texel stencils are made from
        for g in sources:
            if normals == "auto":
                n, used = _file_corner_normals(g.vertices, g.faces, g.normals, crease_angle)
                record["file_normals"] += used
            else:
                n = corner_normals(g.vertices, g.faces, crease_angle)
            receivers.append(texel_receivers(g.vertices, g.faces, g.uv, n, shape, flip_v=False))
            layouts.append((g.vertices, g.faces, uv_to_pixels(g.uv, shape, False)))
    else:
        mesh = load_mesh(input_path)
        if unwrap:
            mesh = unwrap_mesh(mesh, size=shape, padding=max(padding, 1))
        uv = mesh_uv(mesh)
        if uv is None:
            raise MeshFileError(f"{input_path}: {_no_uv_error()}")
        occ_v, occ_f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
        receivers = [texel_receivers(occ_v, occ_f, uv, corner_normals(occ_v, occ_f, crease_angle),
                                     shape, flip_v=True)]
        layouts = [(occ_v, occ_f, uv_to_pixels(uv, shape, True))]
    points = np.vstack([r.points for r in receivers])
    texel_normals = np.vstack([r.normals for r in receivers])
    if before_ao is not None:
        before_ao(len(points))
    t0 = time.perf_counter()
    options.setdefault("offset", None)
    options["offset"] = _default_offset(occ_v, options["offset"])
    if adaptive:
        values, solved = _solve_adaptive(occ_v, occ_f, receivers, layouts, adaptive_tolerance,
                                         progress, options)
        record["solved"] = float(solved.mean()) if len(solved) else 1.0
    else:
        values = solve_texels(occ_v, occ_f, points, texel_normals, progress=progress, **options)
    record["seconds"] = time.perf_counter() - t0
    chunks = np.split(values, np.cumsum([len(r.points) for r in receivers])[:-1])
    images = [assemble_map(r, v, padding) for r, v in zip(receivers, chunks)]
    record.update(maps=len(images), texels=int(len(points)),
                  overlaps=int(sum(r.overlaps for r in receivers)),
                  mean_ao=float(values.mean()) if len(values) else float("nan"))
    if fmt is not None:
        save_ao_map(output_path, images[0], bits=bits)
    elif gltf_in:
        summary = write_occlusion_maps(asset, output_path,
                                       [(g, map_image_bytes(_filled(im)))
                                        for g, im in zip(groups, images)])
        record.update(kept=True, replaced=summary["replaced"],
                      new_materials=summary["new_materials"])
    else:
        _write_new_glb(output_path, mesh, uv, images[0])
    return record


def _solve_adaptive(occ_v, occ_f, receivers, layouts, tolerance, progress, options):
    """:func:`objao.aomap.solve_texels_adaptive` over every map's texels at
    once (each map's stencils its own)."""
    stencils, start = [], 0
    for r, (v, f, px) in zip(receivers, layouts):
        st = texel_stencils(r, v, f, px)
        stencils.append(np.where(st >= 0, st + start, -1))
        start += len(r.rows)
    joined = TexelReceivers(receivers[0].shape, *(np.concatenate([getattr(r, k) for r in receivers])
                                                  for k in TexelReceivers._fields[1:-1]), 0)
    return solve_texels_adaptive(occ_v, occ_f, joined, np.vstack(stencils), tolerance=tolerance,
                                 progress=progress, **options)


def _joined(groups):
    """All groups as one (for an image output of a glTF asset with several
    materials: a texel that two groups claim is then an overlap, baked once)."""
    from .assets.gltf_maps import MapGroup

    joined = MapGroup(None, "all", groups[0].texcoord)
    for g in groups:
        joined._add(g.vertices, g.faces, g.uv, g.normals, None)
    return joined


def _filled(image, background=1.0):
    return np.where(np.isnan(image), np.float32(background), image)


def _write_new_glb(path, mesh, uv, image):
    """A new GLB: the mesh, its UVs and a material whose occlusionTexture is
    the map (trimesh writes it; the map as an 8-bit PNG)."""
    import io

    import trimesh
    from PIL import Image

    picture = Image.open(io.BytesIO(map_image_bytes(_filled(image))))
    material = trimesh.visual.material.PBRMaterial(name="objao AO", occlusionTexture=picture,
                                                   metallicFactor=0.0, roughnessFactor=1.0)
    out = trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                          visual=trimesh.visual.TextureVisuals(uv=uv, material=material),
                          process=False)

    def write(tmp):
        data = out.export(file_type="glb")
        with open(tmp, "wb") as fh:
            fh.write(data)
    atomic_write(path, write)
