"""Meshes in, AO out: files read without merging or reordering vertices.

Writers are atomic: data goes to a temporary file beside the target, which is
renamed into place only when complete, so a failure never leaves a half-written
output file.
"""
import os
import tempfile

import numpy as np

from .errors import InvalidMeshError, MeshFileError
from .geometry import as_vertices_faces

__all__ = ["load_mesh", "save_ao", "read_ao", "AO_FORMATS", "ao_to_grey", "bundled_file"]


def bundled_file(name):
    """Path of a file shipped in objao's ``data/`` folder (e.g. ``"default_scene.ply"``).

    The project's top-level ``data/`` is installed as the package ``objao.data``;
    a source checkout (or an editable install) reads it in place.
    """
    try:
        from importlib.resources import files

        p = files("objao.data") / name
        if p.is_file():
            return str(p)
    except (ImportError, TypeError):
        pass
    p = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data",
                                      name))
    if os.path.exists(p):
        return p
    raise FileNotFoundError(f"bundled file {name!r} is missing from this installation")

AO_FORMATS = (".ply", ".glb", ".npy")


def load_mesh(path):
    """Load a triangle mesh from any format that trimesh reads, vertex order intact.

    Parameters
    ----------
    path : str or os.PathLike
        Mesh file (OBJ, PLY, OFF, STL, GLB/GLTF, ...). A file holding a scene
        of several meshes is concatenated in the file's order.

    Returns
    -------
    trimesh.Trimesh
        Loaded with ``process=False`` (and ``maintain_order=True`` for OBJ), so
        that vertex ``i`` of the result is vertex ``i`` of the file.

    Raises
    ------
    FileNotFoundError
        When the file does not exist.
    objao.errors.MeshFileError
        When the file cannot be read as a triangle mesh.
    """
    import trimesh

    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"mesh file not found: {path}")
    if os.path.isdir(path):
        raise MeshFileError(f"{path} is a directory, not a mesh file")
    try:
        loaded = trimesh.load(path, process=False, maintain_order=True, force="mesh")
    except Exception as exc:
        raise MeshFileError(f"could not read {path} as a mesh: {type(exc).__name__}: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshFileError(f"{path} holds no triangle mesh (read as {type(loaded).__name__})")
    if len(loaded.vertices) == 0 or len(loaded.faces) == 0:
        raise MeshFileError(f"{path} holds no triangles")
    try:
        as_vertices_faces(loaded)
    except InvalidMeshError as exc:
        raise MeshFileError(f"{path}: {exc}") from None
    return loaded


def ao_to_grey(ao):
    """AO in [0, 1] as RGBA uint8 grey vertex colours."""
    g = np.round(np.clip(np.asarray(ao, dtype=np.float64), 0, 1) * 255).astype(np.uint8)
    return np.column_stack([g, g, g, np.full_like(g, 255)])


def _atomic_write(path, write):
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"output folder does not exist: {folder}")
    suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=".objao-", suffix=suffix, dir=folder)
    os.close(fd)
    try:
        write(tmp)
        # mkstemp makes the file private; give it the permissions of a normal new file
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def save_ao(path, mesh, ao, faces=None, *, colors=True):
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
    """
    import trimesh

    vertices, faces = as_vertices_faces(mesh, faces)
    ao = np.asarray(ao)
    if ao.shape != (len(vertices),):
        raise InvalidMeshError(
            f"ao must have shape ({len(vertices)},) to match the vertices, got {ao.shape}")
    if not np.isfinite(ao).all():
        raise InvalidMeshError("ao holds NaN or inf values")
    ao = ao.astype(np.float32)
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in AO_FORMATS:
        raise MeshFileError(
            f"cannot write AO to {os.fspath(path)!r}: use one of {', '.join(AO_FORMATS)}")

    if ext == ".npy":
        def write(tmp):
            with open(tmp, "wb") as fh:
                np.save(fh, ao)
    else:
        out = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
        if colors:
            out.visual.vertex_colors = ao_to_grey(ao)
        if ext == ".ply":
            out.vertex_attributes["quality"] = ao
            out.vertex_attributes["ao"] = ao

            def write(tmp):
                out.export(tmp, file_type="ply", encoding="binary", include_attributes=True)
        else:
            out.vertex_attributes["_AO"] = ao

            def write(tmp):
                out.export(tmp, file_type="glb")
    _atomic_write(path, write)


def read_ao(path):
    """Read per-vertex AO back from a file that :func:`save_ao` wrote.

    Returns
    -------
    (V,) float32
    """
    import trimesh

    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"AO file not found: {path}")
    ext = os.path.splitext(path)[1].lower()
    if ext == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:
            raise MeshFileError(f"could not read {path} as a .npy array: {exc}") from None
        return np.asarray(arr, dtype=np.float32)
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:
        raise MeshFileError(f"could not read {path}: {type(exc).__name__}: {exc}") from None
    attrs = dict(getattr(mesh, "vertex_attributes", {}))
    raw = mesh.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    if raw is not None and raw.dtype.names:
        # trimesh keeps extra PLY vertex properties in the raw element table
        attrs.update({name: raw[name] for name in raw.dtype.names})
    for key in ("ao", "_AO", "quality"):
        if key in attrs:
            return np.asarray(attrs[key], dtype=np.float32).reshape(-1)
    raise MeshFileError(f"{path} has no AO vertex attribute ('ao', 'quality' or '_AO')")
