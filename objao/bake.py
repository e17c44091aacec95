"""Bake AO into a copy of a mesh file, keeping everything else it holds.

:func:`bake_file` reads a glTF/GLB, PLY or OBJ file as an asset
(:mod:`objao.assets`): every mesh of a scene in world space, each with the
others as occluders; computes AO with :func:`objao.ambient_occlusion` on all
of them joined (so that the result equals the AO of the scene as one mesh);
and writes the asset back with the AO added and nothing else changed. Other
inputs (OFF, STL...), or an output of another format than the input's, give
a new mesh with positions, faces and AO, as :func:`objao.save_ao` writes.
"""
import os
import time

import numpy as np

from .api import ambient_occlusion
from .assets import FAMILIES, read_asset
from .assets.common import check_colors
from .errors import InvalidOptionError, MeshFileError
from .geometry import validate_faces, validate_vertices, vertex_normals
from .io import load_mesh, save_ao
from .io.formats import ao_format, ao_formats, keeping_formats, require_bent_normals
from .validation import check_choice, check_flag

__all__ = ["bake_file", "BAKE_FORMATS", "NORMAL_CHOICES"]

# what a bake writes: an asset kept (.glb, .gltf, .ply, .obj from the same
# family), or a new mesh (.ply, .glb) or the bare array (.npy): every AO format
BAKE_FORMATS = ao_formats()
NORMAL_CHOICES = ("auto", "angle", "area")


def _receiver_normals(parts, vertices, faces, choice):
    """Receiver normals of the joined parts: the faces' own (angle- or
    area-weighted), or with ``"auto"`` the file's where it has them and they
    lie on the faces' side (a file whose normals point inwards, or a vertex
    without one, gets the faces' own)."""
    computed = vertex_normals(vertices, faces, "area" if choice == "area" else "angle")
    if choice != "auto":
        return computed, 0
    given = np.concatenate([p.normals if p.normals is not None
                            else np.full((len(p.vertices), 3), np.nan) for p in parts])
    use = np.isfinite(given).all(axis=1) & ((given * computed).sum(axis=1) > 0)
    out = computed.copy()
    out[use] = given[use]
    return out, int(use.sum())


def _check_output(input_path, output_path):
    """(output's AO format, whether the input's asset is kept in it)."""
    out = ao_format(output_path)
    if out is None:
        raise InvalidOptionError(f"output {os.fspath(output_path)!r} must end in one of "
                                 f"{', '.join(BAKE_FORMATS)}")
    in_family = FAMILIES.get(os.path.splitext(os.fspath(input_path))[1].lower())
    kept = in_family is not None and out.keeps == in_family
    if out.write is None and not kept:
        # a format written only by keeping an input's asset
        keeping = keeping_formats(out.keeps)
        raise InvalidOptionError(
            f"{out.extension} output keeps a {out.extension} input's asset"
            + (f" (a {' or '.join(keeping)} one)" if len(keeping) > 1 else "")
            + f"; for {os.path.basename(os.fspath(input_path))} write one of "
            + ", ".join(ao_formats(writable=True)))
    return out, kept


def bake_file(input_path, output_path, *, colors="auto", normals="auto", bent_normals=False,
              progress=None, **options):
    """AO of a mesh file, written with the rest of the file kept.

    Parameters
    ----------
    input_path : str or os.PathLike
        Any mesh file :func:`objao.load_mesh` reads. A ``.glb``/``.gltf``,
        ``.ply`` or ``.obj`` file is read as an asset: a glTF scene's meshes
        in world space (node transforms), each shadowing the others.
    output_path : str or os.PathLike
        ``.glb``/``.gltf`` (from a glTF input), ``.ply`` (from a PLY input) or
        ``.obj`` (from an OBJ input): the input with AO added, every other
        attribute bit for bit (:mod:`objao.assets`). Otherwise ``.ply`` or
        ``.glb``: a new mesh of positions, faces and AO (:func:`objao.save_ao`);
        ``.npy``: the AO alone, the parts joined in order.
    colors : {"auto", True, False}
        Grey AO as vertex colours. ``"auto"``: glTF ``COLOR_0`` only on
        primitives with neither colours nor a material (glTF multiplies a
        material's base colour by it); PLY colours where the file has neither
        colours nor a texture; OBJ colours where the vertices have none (OBJ's
        only place for AO). True: everywhere; False: nowhere. The AO itself
        is always written (glTF ``_AO``, PLY ``ao`` and ``quality``).
    normals : {"auto", "angle", "area"}
        Receiver normals. ``"auto"``: the file's own where it has them and
        they lie on the faces' side (so AO agrees across the seams where a
        file splits a smooth surface's vertices for its UVs), else the
        angle-weighted normals of the faces. ``"angle"``, ``"area"``: from the
        faces alone.
    bent_normals : bool
        Also write bent normals (glTF ``_BENT_NORMAL``, PLY ``bent_x/y/z``).
    progress : callable, optional
        As for :func:`objao.ambient_occlusion`.
    **options
        Passed to :func:`objao.ambient_occlusion` (``method``, ``opening_eps``,
        ``rays``, ``max_distance``...).

    Returns
    -------
    dict
        ``input``, ``output``, ``vertices``, ``parts`` (meshes baked),
        ``seconds`` (the AO computation), ``mean_ao``, ``kept`` (True when the
        input's asset was kept), ``colored`` (glTF primitives, or 1/0 for one
        PLY/OBJ mesh, given grey vertex colours), ``file_normals`` (vertices
        whose receiver normal came from the file).
    """
    record, _ = _bake(input_path, output_path, colors=colors, normals=normals,
                      bent_normals=bent_normals, progress=progress, **options)
    return record


def _bake(input_path, output_path, *, colors="auto", normals="auto", bent_normals=False,
          progress=None, before_ao=None, **options):
    """:func:`bake_file`'s record, and (vertices, faces, ao) of the joined mesh.
    ``before_ao``: called once the input is read and checked, before the AO."""
    input_path, output_path = os.fspath(input_path), os.fspath(output_path)
    colors = check_colors(colors)
    bent_normals = check_flag("bent_normals", bent_normals)
    check_choice("normals", normals, NORMAL_CHOICES)
    if "normals" in options:
        raise InvalidOptionError("normals is a choice here: 'auto', 'angle' or 'area'")
    out, kept = _check_output(input_path, output_path)
    if bent_normals:
        require_bent_normals(output_path, BAKE_FORMATS)
    if not os.path.exists(input_path):
        raise FileNotFoundError(f"mesh file not found: {input_path}")
    asset = None
    if FAMILIES.get(os.path.splitext(input_path)[1].lower()) is not None:
        asset = read_asset(input_path)
        parts = asset.parts
        sizes = [len(p.vertices) for p in parts]
        starts = np.cumsum([0] + sizes[:-1])
        vertices = np.vstack([p.vertices for p in parts])
        faces = np.vstack([p.faces + s for p, s in zip(parts, starts)])
    else:
        mesh = load_mesh(input_path)
        parts, sizes = None, [len(mesh.vertices)]
        vertices, faces = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    try:
        vertices = validate_vertices(vertices)
        faces = validate_faces(faces, len(vertices))
    except ValueError as exc:
        raise MeshFileError(f"{input_path}: {exc}") from None
    receiver_normals, from_file = _receiver_normals(parts or [], vertices, faces, normals) \
        if parts is not None else (vertex_normals(vertices, faces,
                                                  "area" if normals == "area" else "angle"), 0)
    if before_ao is not None:
        before_ao()
    t0 = time.perf_counter()
    result = ambient_occlusion(vertices, faces, normals=receiver_normals,
                               bent_normals=bent_normals, progress=progress, **options)
    seconds = time.perf_counter() - t0
    ao, bent = result if bent_normals else (result, None)
    summary = {"colored": 0}
    if kept:
        summary = asset.write(output_path, ao, colors=colors, bent_normals=bent)
    else:
        grey = colors is not False and out.colors
        save_ao(output_path, vertices, ao, faces, colors=grey, bent_normals=bent)
        summary = {"colored": int(grey)}
    record = {"input": input_path, "output": output_path, "vertices": int(len(vertices)),
              "parts": len(sizes), "seconds": seconds, "mean_ao": float(ao.mean()),
              "kept": kept, "colored": summary.get("colored", 0), "file_normals": from_file}
    return record, (vertices, faces, ao)
