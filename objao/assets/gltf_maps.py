"""AO maps in glTF assets: each material's texels, and the map written as the
material's ``occlusionTexture`` (glTF reads occlusion from the R channel; a
greyscale PNG has it in all three).

A material is one map: its primitives, in every node of the default scene
that draws them, share its texture. :func:`map_groups` gathers, per
material, the world-space triangles of those primitives with their texture
coordinates (glTF's own, ``v = 0`` at the top of the image) and the file's
normals; :func:`write_occlusion_maps` writes the asset with one PNG per
material, a texture and a sampler added, and ``occlusionTexture`` pointing at
it (replacing one the material had). Primitives without a material get one
of their own, which has glTF's default values and the map. Everything else
of the document and its buffers is kept, as :meth:`GltfAsset.write` keeps it.

This stage computes no AO.
"""
import copy
import os

import numpy as np

from ..errors import MeshFileError

__all__ = ["MapGroup", "map_groups", "write_occlusion_maps"]

# linear filtering with mipmaps, clamped: the padding is what filters read past a chart
_SAMPLER = {"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071}


class MapGroup:
    """The primitives of one material that an AO map covers.

    Attributes
    ----------
    material : int or None
        The material's index; None for primitives without a material.
    name : str
    texcoord : int
        The ``TEXCOORD_n`` set the map uses.
    vertices : (V, 3) float64
        World positions of the primitives' vertices (a primitive's part
        repeated for each primitive).
    faces : (F, 3) int64
    uv : (V, 2) float64
        glTF texture coordinates (``v = 0`` at the image's top).
    normals : (V, 3) float64
        The file's normals in world space, NaN rows where it has none.
    primitives : list of (int, int)
        ``(set, primitive)``: which primitives of which baked part.
    without_uv : int
        The material's primitives left out for want of ``TEXCOORD_n``.
    """

    def __init__(self, material, name, texcoord):
        self.material, self.name, self.texcoord = material, name, texcoord
        self.vertices = np.zeros((0, 3))
        self.faces = np.zeros((0, 3), dtype=np.int64)
        self.uv = np.zeros((0, 2))
        self.normals = np.zeros((0, 3))
        self.primitives = []
        self.without_uv = 0

    def _add(self, vertices, faces, uv, normals, where):
        base = len(self.vertices)
        self.vertices = np.vstack([self.vertices, vertices])
        self.faces = np.vstack([self.faces, faces + base])
        self.uv = np.vstack([self.uv, uv])
        self.normals = np.vstack([self.normals, normals])
        self.primitives.append(where)

    def __repr__(self):
        return (f"MapGroup({self.name!r}, material={self.material}, {len(self.faces)} "
                f"triangles, TEXCOORD_{self.texcoord})")


def _texcoord(doc, material, texcoord):
    if texcoord is not None:
        return int(texcoord)
    if material is None:
        return 0
    old = doc["materials"][material].get("occlusionTexture")
    return int(old.get("texCoord", 0)) if isinstance(old, dict) else 0


def map_groups(asset, texcoord=None):
    """One :class:`MapGroup` per material that the default scene's triangle
    primitives use, in order of first use.

    Parameters
    ----------
    asset : GltfAsset
    texcoord : int, optional
        The ``TEXCOORD_n`` set to bake into; default: the one the material's
        ``occlusionTexture`` uses where it has one, else 0.
    """
    doc = asset.doc
    materials = doc.get("materials", [])
    groups = {}
    for s, part_set in enumerate(asset._sets):
        part = part_set["part"]
        mesh = asset._items("meshes", part_set["mesh"])
        prims = part_set["primitives"]
        counts = [len(asset._triangles(mesh["primitives"][k], len(part.vertices)))
                  for k in prims]
        # the part's faces are its primitives' triangles in order (wound as
        # the node's transform asks)
        split = np.split(part.faces, np.cumsum(counts)[:-1])
        normals = part.normals if part.normals is not None else \
            np.full((len(part.vertices), 3), np.nan)
        for k, faces in zip(prims, split):
            prim = mesh["primitives"][k]
            material = prim.get("material")
            if material is not None and not (isinstance(material, int)
                                             and 0 <= material < len(materials)):
                raise MeshFileError(f"{asset.path}: material {material!r} does not exist")
            if material not in groups:
                name = (materials[material].get("name") or f"material{material}") \
                    if material is not None else "(no material)"
                groups[material] = MapGroup(material, name, _texcoord(doc, material, texcoord))
            group = groups[material]
            acc = prim["attributes"].get(f"TEXCOORD_{group.texcoord}")
            if acc is None or not len(faces):
                group.without_uv += int(acc is None)
                continue
            uv = asset.accessor(acc).astype(np.float64)
            if uv.shape != (len(part.vertices), 2):
                raise MeshFileError(f"{asset.path}: {part.name}'s TEXCOORD_{group.texcoord} "
                                    "does not match its positions")
            group._add(part.vertices, faces, uv, normals, (s, k))
    return list(groups.values())


def write_occlusion_maps(asset, path, maps):
    """Write ``asset`` to ``path`` (``.glb`` or ``.gltf``) with AO maps.

    Parameters
    ----------
    asset : GltfAsset
    maps : list of (MapGroup, bytes)
        Each material's map as PNG bytes.

    Returns
    -------
    dict
        ``maps``: maps written; ``replaced``: materials whose
        ``occlusionTexture`` was replaced; ``new_materials``: materials added
        for primitives that had none.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".glb", ".gltf"):
        raise MeshFileError(f"a glTF asset is written to .glb or .gltf, not {path!r}")
    doc = copy.deepcopy(asset.doc)
    blob = bytearray()
    new_views = []
    samplers = doc.setdefault("samplers", [])
    samplers.append(dict(_SAMPLER))
    sampler = len(samplers) - 1
    summary = {"maps": 0, "replaced": 0, "new_materials": 0}
    for group, png in maps:
        blob.extend(b"\0" * (-len(blob) % 4))
        view = {"buffer": None, "byteOffset": len(blob), "byteLength": len(png)}
        blob.extend(png)
        views = doc.setdefault("bufferViews", [])
        views.append(view)
        new_views.append(view)
        images = doc.setdefault("images", [])
        images.append({"bufferView": len(views) - 1, "mimeType": "image/png",
                       "name": f"{group.name} AO"})
        textures = doc.setdefault("textures", [])
        textures.append({"source": len(images) - 1, "sampler": sampler})
        info = {"index": len(textures) - 1}
        if group.texcoord:
            info["texCoord"] = group.texcoord
        materials = doc.setdefault("materials", [])
        if group.material is None:
            materials.append({"name": "objao AO", "occlusionTexture": info})
            summary["new_materials"] += 1
            for s, k in group.primitives:
                mesh = doc["meshes"][asset._sets[s]["mesh"]]
                mesh["primitives"][k]["material"] = len(materials) - 1
        else:
            material = materials[group.material]
            summary["replaced"] += int("occlusionTexture" in material)
            material["occlusionTexture"] = info
        summary["maps"] += 1
    asset.write_document(path, doc, blob, new_views)
    return summary
