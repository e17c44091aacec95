"""Meshes read as they are: no vertex merged or reordered."""
import os

import numpy as np

from ..assets import FAMILIES
from ..errors import InvalidMeshError, MeshFileError
from ..geometry import as_vertices_faces

__all__ = ["load_mesh", "bundled_file"]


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
    p = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                                      "data", name))
    if os.path.exists(p):
        return p
    raise FileNotFoundError(f"bundled file {name!r} is missing from this installation")


def load_mesh(path):
    """Load a triangle mesh from any format that trimesh reads, vertex order intact.

    Parameters
    ----------
    path : str or os.PathLike
        Mesh file (OBJ, PLY, OFF, STL, GLB/GLTF, ...). A file holding a scene
        of several meshes is concatenated in the file's order; a glTF/GLB
        scene's meshes in world space, in the order in which
        :func:`objao.bake_file` joins them and :func:`read_ao` reads their AO
        back (the default scene's nodes, depth first).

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
    if FAMILIES.get(os.path.splitext(path)[1].lower()) == "gltf":
        from ..assets import read_asset

        parts = read_asset(path).parts
        base = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        loaded = trimesh.Trimesh(np.vstack([p.vertices for p in parts]),
                                 np.vstack([p.faces + b for p, b in zip(parts, base)]),
                                 process=False)
        if len(loaded.faces) == 0:
            raise MeshFileError(f"{path} holds no triangles")
        try:
            as_vertices_faces(loaded)
        except InvalidMeshError as exc:
            raise MeshFileError(f"{path}: {exc}") from None
        return loaded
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
