"""Per-vertex AO of one mesh to files and back: :func:`save_ao`, :func:`read_ao`,
:func:`read_bent_normals`.

The formats are registered here (:mod:`objao.io.formats`), each with its
reader, its writer of a new file where it has one, and what it can hold:

=========  ==========================================  =====  ============  ======
extension  what save_ao writes                         bent   asset kept    colours
=========  ==========================================  =====  ============  ======
``.ply``   binary PLY, float ``quality`` and ``ao``    yes    PLY inputs    yes
``.glb``   glTF binary, float ``_AO`` attribute        yes    glTF inputs   yes
``.gltf``  (only a glTF input's asset, kept)           yes    glTF inputs   yes
``.obj``   (only an OBJ input's asset, kept)           no     OBJ inputs    yes
``.npy``   the ``(V,)`` float32 array alone            no     no            no
=========  ==========================================  =====  ============  ======

Writers are atomic: data goes to a temporary file beside the target, which is
renamed into place only when complete, so a failure never leaves a
half-written output file.
"""
import os

import numpy as np

from ..assets import FAMILIES, asset_values
from ..assets.common import atomic_write as _atomic_write
from ..assets.common import grey as ao_to_grey
from ..errors import InvalidMeshError, MeshFileError
from ..geometry import as_vertices_faces
from .formats import AoFormat, ao_format, ao_formats, register_ao_format, require_bent_normals

__all__ = ["save_ao", "read_ao", "read_bent_normals", "AO_FORMATS", "ao_to_grey"]


def save_ao(path, mesh, ao, faces=None, *, colors=True, bent_normals=None):
    """Write per-vertex AO to ``.ply``, ``.glb`` or ``.npy``.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; the extension picks the format:
        ``.ply``: binary PLY with float vertex properties ``quality`` (MeshLab's
        convention) and ``ao``, plus grey vertex colours when ``colors``;
        ``.glb``: glTF binary with a float ``_AO`` vertex attribute, plus grey
        ``COLOR_0`` when ``colors``; ``.npy``: the ``(V,)`` float32 array alone.
    mesh : trimesh.Trimesh or (V, 3) array_like
        The mesh the AO belongs to (ignored for ``.npy`` except for the check
        of the vertex count).
    ao : (V,) array_like
        Per-vertex AO.
    faces : (F, 3) array_like, optional
        Triangles, when ``mesh`` is a vertex array.
    colors : bool
        Also write AO as grey vertex colours.
    bent_normals : (V, 3) array_like, optional
        Also write them: PLY float properties ``bent_x``, ``bent_y``, ``bent_z``;
        glTF a float ``_BENT_NORMAL`` VEC3 attribute (not for ``.npy``). Read
        back with :func:`read_bent_normals`.
    """
    vertices, faces = as_vertices_faces(mesh, faces)
    ao = np.asarray(ao)
    if ao.shape != (len(vertices),):
        raise InvalidMeshError(
            f"ao must have shape ({len(vertices)},) to match the vertices, got {ao.shape}")
    if not np.isfinite(ao).all():
        raise InvalidMeshError("ao holds NaN or inf values")
    ao = ao.astype(np.float32)
    fmt = ao_format(path)
    if fmt is None or fmt.write is None:
        raise MeshFileError(
            f"cannot write AO to {os.fspath(path)!r}: use one of "
            f"{', '.join(ao_formats(writable=True))}")
    if bent_normals is not None:
        bent_normals = np.asarray(bent_normals, dtype=np.float32)
        if bent_normals.shape != (len(vertices), 3):
            raise InvalidMeshError(f"bent_normals must have shape ({len(vertices)}, 3), got "
                                   f"{bent_normals.shape}")
        if not np.isfinite(bent_normals).all():
            raise InvalidMeshError("bent_normals hold NaN or inf values")
        require_bent_normals(path, ao_formats(writable=True), MeshFileError)
    _atomic_write(path, lambda tmp: fmt.write(tmp, vertices, faces, ao, colors, bent_normals))


def _write_npy(tmp, vertices, faces, ao, colors, bent_normals):
    with open(tmp, "wb") as fh:
        np.save(fh, ao)


def _new_mesh(vertices, faces, ao, colors):
    import trimesh

    out = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    if colors:
        out.visual.vertex_colors = ao_to_grey(ao)
    return out


def _write_ply(tmp, vertices, faces, ao, colors, bent_normals):
    out = _new_mesh(vertices, faces, ao, colors)
    out.vertex_attributes["quality"] = ao
    out.vertex_attributes["ao"] = ao
    if bent_normals is not None:
        for k, axis in enumerate("xyz"):
            out.vertex_attributes[f"bent_{axis}"] = np.ascontiguousarray(bent_normals[:, k])
    out.export(tmp, file_type="ply", encoding="binary", include_attributes=True)


def _write_glb(tmp, vertices, faces, ao, colors, bent_normals):
    out = _new_mesh(vertices, faces, ao, colors)
    out.vertex_attributes["_AO"] = ao
    if bent_normals is not None:
        out.vertex_attributes["_BENT_NORMAL"] = bent_normals
    out.export(tmp, file_type="glb")


def _vertex_attributes(path):
    """Vertex attributes of any mesh file trimesh reads (PLY's extra properties too)."""
    import trimesh

    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"AO file not found: {path}")
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:
        raise MeshFileError(f"could not read {path}: {type(exc).__name__}: {exc}") from None
    attrs = dict(getattr(mesh, "vertex_attributes", {}))
    raw = mesh.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    if raw is not None and raw.dtype.names:
        # trimesh keeps extra PLY vertex properties in the raw element table
        attrs.update({name: raw[name] for name in raw.dtype.names})
    return attrs


def _read_npy(path):
    try:
        arr = np.load(path, allow_pickle=False)
    except Exception as exc:
        raise MeshFileError(f"could not read {path} as a .npy array: {exc}") from None
    return np.asarray(arr, dtype=np.float32)


def _read_asset_ao(path):
    ao = asset_values(path, "ao")
    if ao is None:
        raise MeshFileError(f"{path} has no AO vertex attribute ('ao', 'quality', '_AO' or "
                            "OBJ vertex colours)")
    return ao


def _read_asset_bent(path):
    bent = asset_values(path, "bent")
    if bent is None:
        raise MeshFileError(f"{path} has no bent normals ('bent_x/y/z' or '_BENT_NORMAL')")
    return bent


def _read_attribute_ao(path):
    attrs = _vertex_attributes(path)
    for key in ("ao", "_AO", "quality"):
        if key in attrs:
            return np.asarray(attrs[key], dtype=np.float32).reshape(-1)
    raise MeshFileError(f"{path} has no AO vertex attribute ('ao', 'quality' or '_AO')")


def _read_attribute_bent(path):
    attrs = _vertex_attributes(path)
    if all(f"bent_{a}" in attrs for a in "xyz"):
        return np.stack([np.asarray(attrs[f"bent_{a}"], dtype=np.float32).reshape(-1)
                         for a in "xyz"], axis=1)
    if "_BENT_NORMAL" in attrs:
        return np.asarray(attrs["_BENT_NORMAL"], dtype=np.float32).reshape(-1, 3)
    raise MeshFileError(f"{os.fspath(path)} has no bent normals ('bent_x/y/z' or "
                        "'_BENT_NORMAL')")


def read_ao(path):
    """Read per-vertex AO back from a file that :func:`save_ao` or
    :func:`objao.bake_file` wrote.

    ``.glb``/``.gltf``: the ``_AO`` attribute of each mesh of the default
    scene, joined in node order (as the bake joined them); ``.ply``: the
    ``ao`` (or ``quality``) vertex property; ``.obj``: the vertex colours'
    first channel; ``.npy``: the array. Another mesh format that trimesh
    reads: an ``ao``, ``_AO`` or ``quality`` vertex attribute.

    Returns
    -------
    (V,) float32
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"AO file not found: {path}")
    fmt = ao_format(path)
    return (fmt.read if fmt is not None else _read_attribute_ao)(path)


def read_bent_normals(path):
    """Bent normals from a ``.ply`` or ``.glb`` that :func:`save_ao` (or a
    ``.gltf``/``.ply`` that a bake) wrote them to.

    Returns
    -------
    (V, 3) float32
    """
    path = os.fspath(path)
    fmt = ao_format(path)
    if fmt is None:
        return _read_attribute_bent(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"AO file not found: {path}")
    if fmt.read_bent is None:
        raise MeshFileError(f"{path} has no bent normals ({fmt.extension} holds {fmt.holds})")
    return fmt.read_bent(path)


# the order is that of the formats in messages and in the CLI's choices
for _fmt in (
        AoFormat(".ply", "a mesh with AO vertex properties", _read_asset_ao, _write_ply,
                 _read_asset_bent, FAMILIES[".ply"], bent_normals=True, colors=True),
        AoFormat(".glb", "a glTF scene with AO attributes", _read_asset_ao, _write_glb,
                 _read_asset_bent, FAMILIES[".glb"], bent_normals=True, colors=True),
        AoFormat(".gltf", "a glTF scene with AO attributes", _read_asset_ao, None,
                 _read_asset_bent, FAMILIES[".gltf"], bent_normals=True, colors=True),
        AoFormat(".obj", "AO as vertex colours alone", _read_asset_ao, None, None,
                 FAMILIES[".obj"], colors=True),
        AoFormat(".npy", "the AO array alone", _read_npy, _write_npy, mesh=False)):
    register_ao_format(_fmt)

# what save_ao writes (of the formats registered here)
AO_FORMATS = ao_formats(writable=True)
