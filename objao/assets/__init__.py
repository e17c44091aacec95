"""Assets read and written whole, so that baking AO into them keeps the rest.

A bake re-exported through a mesh library keeps positions and loses the
rest (UVs, normals, materials, a scene's nodes). Here each format is edited
instead: glTF/GLB documents gain accessors, PLY files gain vertex
properties, OBJ files gain vertex colours, and everything the file held
comes back bit for bit. :func:`read_asset` reads a file as a list of
:class:`Part` (each mesh of a scene in world space, with its own normals);
the asset's ``write(path, ao, colors=..., bent_normals=...)`` writes it again
with the AO added.

This stage computes no AO (see :mod:`objao.bake`) and imports only objao's
errors.
"""
import os

from .common import Part, atomic_write, grey
from .gltf import GltfAsset
from .obj import ObjAsset
from .ply import PlyAsset

__all__ = ["read_asset", "asset_values", "Part", "GltfAsset", "PlyAsset", "ObjAsset",
           "ASSET_FORMATS", "FAMILIES", "atomic_write", "grey"]

# the formats an asset is kept in, and which output extensions keep which input's
FAMILIES = {".glb": "gltf", ".gltf": "gltf", ".ply": "ply", ".obj": "obj"}
ASSET_FORMATS = tuple(FAMILIES)
_READERS = {"gltf": GltfAsset, "ply": PlyAsset, "obj": ObjAsset}


def read_asset(path):
    """The asset in a ``.glb``, ``.gltf``, ``.ply`` or ``.obj`` file.

    Returns
    -------
    GltfAsset, PlyAsset or ObjAsset
        With ``.parts`` (list of :class:`Part`) and ``.write(...)``.

    Raises
    ------
    FileNotFoundError
    objao.errors.MeshFileError
        An unknown extension, or a file that is not a readable mesh asset.
    """
    from ..errors import MeshFileError

    path = os.fspath(path)
    family = FAMILIES.get(os.path.splitext(path)[1].lower())
    if family is None:
        raise MeshFileError(f"{path}: an asset is a {', '.join(ASSET_FORMATS)} file")
    return _READERS[family](path)


def asset_values(path, kind="ao"):
    """AO (``kind="ao"``, (V,) float32) or bent normals (``"bent"``, (V, 3))
    from an asset a bake wrote, its parts joined in order; None where the
    file has none."""
    import numpy as np

    asset = read_asset(path)
    if asset.family == "gltf":
        values = asset.read_values("_AO" if kind == "ao" else "_BENT_NORMAL")
        if any(v is None for v in values):
            return None
        out = np.concatenate(values)
    elif asset.family == "ply":
        out = None
        for names in ((["ao"], ["quality"]) if kind == "ao" else (["bent_x", "bent_y", "bent_z"],)):
            out = asset.read_values(names)
            if out is not None:
                break
        if out is None:
            return None
    else:
        out = asset.read_values() if kind == "ao" else None
        if out is None:
            return None
    out = out.astype(np.float32)
    return out[:, 0] if kind == "ao" else out
