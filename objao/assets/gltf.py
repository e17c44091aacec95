"""glTF 2.0 (``.gltf``) and GLB (``.glb``) assets, edited, never re-exported.

The document is read as JSON and kept whole: every node, mesh, material,
texture, animation, extension and extra, and every byte of every buffer. A
bake adds accessors after them (``_AO``, and ``COLOR_0`` or
``_BENT_NORMAL`` where asked) and points the primitives at them; nothing
that was there is moved or rewritten, so each attribute of the input reads
back bit for bit.

The geometry baked is the default scene's, in world space: each node's mesh
moved by its node's global transform (morph targets at their default
weights, skinned meshes at their bind pose), mirrored nodes with their
triangles' winding turned as glTF says. A mesh drawn by several nodes gets,
for each further node, a copy of the mesh entry that shares every accessor
but its own ``_AO``.
"""
import base64
import copy
import json
import mimetypes
import os
import urllib.parse

import numpy as np

from ..errors import MeshFileError
from .common import (Part, carried, check_colors, check_values, grey, read_bytes,
                     write_bytes)
from .gltf_container import (ARRAY_BUFFER, COMPONENTS, COMPRESSED, FLOAT, NORMALISED,
                             TRIANGLE_FAN, TRIANGLE_STRIP, TRIANGLES, UNSIGNED_BYTE, WIDTH,
                             data_uri, glb_bytes, is_relative_file, local_matrix, parse_file)

__all__ = ["GltfAsset"]

class GltfAsset:
    """A glTF or GLB file read for baking (see the module's notes).

    Attributes
    ----------
    parts : list of Part
        One per POSITION accessor of each mesh of each node of the default
        scene, in depth-first node order.
    """

    family = "gltf"

    def __init__(self, path):
        self.path = os.fspath(path)
        self.folder = os.path.dirname(os.path.abspath(self.path))
        self.doc, self.bin = parse_file(read_bytes(self.path), self.path)
        version = str(self.doc.get("asset", {}).get("version", ""))
        if not version.startswith("2"):
            raise MeshFileError(f"{self.path}: glTF version {version or '(none)'}; only 2.0 "
                                "is read")
        compressed = [e for e in self.doc.get("extensionsRequired", []) if e in COMPRESSED]
        if compressed:
            raise MeshFileError(f"{self.path}: its meshes are compressed with "
                                f"{', '.join(compressed)}, which objao does not decode; "
                                "decompress the file first")
        self._buffers = {}
        self._sets = self._scene_sets()
        self.parts = [s["part"] for s in self._sets]
        if not self.parts:
            raise MeshFileError(f"{self.path} holds no triangle mesh in its scene")

    # -- reading ---------------------------------------------------------------

    def _items(self, kind, index):
        items = self.doc.get(kind, [])
        if not isinstance(index, int) or not 0 <= index < len(items):
            raise MeshFileError(f"{self.path}: {kind} {index!r} does not exist")
        return items[index]

    def _buffer(self, index):
        if index in self._buffers:
            return self._buffers[index]
        buf = self._items("buffers", index)
        uri = buf.get("uri")
        if uri is None:
            if index != 0 or self.bin is None:
                raise MeshFileError(f"{self.path}: buffer {index} has no uri and is not a GLB's "
                                    "BIN chunk")
            data = self.bin
        elif uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            try:
                data = base64.b64decode(payload, validate=True) if head.endswith(";base64") \
                    else urllib.parse.unquote_to_bytes(payload)
            except ValueError:
                raise MeshFileError(f"{self.path}: buffer {index}'s data uri is not valid "
                                    "base64") from None
        else:
            file = os.path.join(self.folder, urllib.parse.unquote(uri))
            if not os.path.isfile(file):
                raise MeshFileError(f"{self.path}: buffer {index} refers to {uri}, which is "
                                    "missing")
            with open(file, "rb") as fh:
                data = fh.read()
        if len(data) < buf.get("byteLength", 0):
            raise MeshFileError(f"{self.path}: buffer {index} holds {len(data)} bytes, less "
                                f"than its byteLength {buf.get('byteLength')}")
        self._buffers[index] = data
        return data

    def _view_array(self, view_index, offset, dtype, count, width, what):
        view = self._items("bufferViews", view_index)
        data = self._buffer(view.get("buffer"))
        start = view.get("byteOffset", 0)
        end = start + view.get("byteLength", 0)
        if end > len(data):
            raise MeshFileError(f"{self.path}: bufferView {view_index} runs past the end of "
                                f"its buffer")
        element = dtype.itemsize * width
        stride = view.get("byteStride") or element
        first = start + offset
        if count and first + stride * (count - 1) + element > end:
            raise MeshFileError(f"{self.path}: {what} runs past the end of bufferView "
                                f"{view_index}")
        if count == 0:
            return np.zeros((0, width), dtype)
        return np.ndarray((count, width), dtype, buffer=data, offset=first,
                          strides=(stride, dtype.itemsize)).copy()

    def accessor(self, index):
        """An accessor's values, ``(count, width)``; normalised integers as
        floats, sparse substitutions applied."""
        acc = self._items("accessors", index)
        kind, typ, count = acc.get("componentType"), acc.get("type"), acc.get("count")
        if kind not in COMPONENTS or typ not in WIDTH or not isinstance(count, int) \
                or count < 0:
            raise MeshFileError(f"{self.path}: accessor {index} has an invalid componentType, "
                                "type or count")
        dtype, width = np.dtype(COMPONENTS[kind]), WIDTH[typ]
        what = f"accessor {index}"
        if "bufferView" in acc:
            out = self._view_array(acc["bufferView"], acc.get("byteOffset", 0), dtype, count,
                                   width, what)
        else:
            out = np.zeros((count, width), dtype)
        sparse = acc.get("sparse")
        if sparse:
            n, ind, val = sparse.get("count", 0), sparse.get("indices", {}), \
                sparse.get("values", {})
            if ind.get("componentType") not in (5121, 5123, 5125):
                raise MeshFileError(f"{self.path}: {what}'s sparse indices have an invalid "
                                    "componentType")
            rows = self._view_array(ind.get("bufferView"), ind.get("byteOffset", 0),
                                    np.dtype(COMPONENTS[ind["componentType"]]), n, 1,
                                    what)[:, 0]
            if n and rows.max() >= count:
                raise MeshFileError(f"{self.path}: {what}'s sparse indices point past its "
                                    "count")
            out[rows] = self._view_array(val.get("bufferView"), val.get("byteOffset", 0),
                                         dtype, n, width, what)
        if acc.get("normalized") and kind in NORMALISED:
            out = np.maximum(out / NORMALISED[kind], -1.0)
        return out

    def _world_matrices(self):
        nodes = self.doc.get("nodes", [])
        parent = {}
        for i, node in enumerate(nodes):
            for c in node.get("children", []):
                if not isinstance(c, int) or not 0 <= c < len(nodes) or c in parent:
                    raise MeshFileError(f"{self.path}: node {c!r} is missing or has two parents")
                parent[c] = i
        world = {}

        def matrix(i):
            """Node i's global transform (memoised, parents first)."""
            if not isinstance(i, int) or not 0 <= i < len(nodes):
                raise MeshFileError(f"{self.path}: node {i!r} does not exist")
            if i in world:
                return world[i]
            chain = [i]
            while chain[-1] in parent and parent[chain[-1]] not in world:
                chain.append(parent[chain[-1]])
                if len(chain) > len(nodes):
                    raise MeshFileError(f"{self.path}: the node hierarchy has a cycle")
            top = chain[-1]
            base = world[parent[top]] if top in parent else np.eye(4)
            for k in reversed(chain):
                base = base @ local_matrix(nodes[k])
                world[k] = base
            return world[i]
        return matrix, parent

    def _scene_nodes(self, parent):
        """The default scene's nodes, depth first, in the file's order."""
        nodes = self.doc.get("nodes", [])
        scenes = self.doc.get("scenes", [])
        if scenes:
            roots = self._items("scenes", self.doc.get("scene", 0)).get("nodes", [])
        else:
            roots = [i for i in range(len(nodes)) if i not in parent]
        order, stack, seen = [], list(reversed(roots)), set()
        while stack:
            i = stack.pop()
            if not isinstance(i, int) or not 0 <= i < len(nodes) or i in seen:
                raise MeshFileError(f"{self.path}: node {i!r} is missing or appears twice in "
                                    "the scene")
            seen.add(i)
            order.append(i)
            stack.extend(reversed(nodes[i].get("children", [])))
        return order

    def _triangles(self, prim, count):
        if "indices" in prim:
            idx = self.accessor(prim["indices"])[:, 0].astype(np.int64)
        else:
            idx = np.arange(count, dtype=np.int64)
        if len(idx) and (idx.min() < 0 or idx.max() >= count):
            raise MeshFileError(f"{self.path}: a primitive's indices point past its "
                                f"{count} vertices")
        mode = prim.get("mode", TRIANGLES)
        if mode == TRIANGLES:
            return idx[:len(idx) // 3 * 3].reshape(-1, 3)
        n = max(len(idx) - 2, 0)
        i = np.arange(n)
        if mode == TRIANGLE_STRIP:  # glTF: (v_i, v_i+1+i%2, v_i+2-i%2)
            return np.column_stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]])
        return np.column_stack([idx[i + 1], idx[i + 2], np.full(n, idx[0])])  # a fan

    def _skinned(self, node, prim, vertices, normals, matrix):
        """Bind-pose positions and normals of a skinned primitive."""
        skin = self._items("skins", node["skin"])
        joints = skin.get("joints", [])
        if "inverseBindMatrices" in skin:
            inverse = self.accessor(skin["inverseBindMatrices"]).reshape(-1, 4, 4)
            inverse = inverse.transpose(0, 2, 1)  # column-major
        else:
            inverse = np.broadcast_to(np.eye(4), (len(joints), 4, 4))
        if len(inverse) < len(joints):
            raise MeshFileError(f"{self.path}: skin {node['skin']} has fewer inverse bind "
                                "matrices than joints")
        joint_matrix = np.stack([matrix(j) for j in joints]) @ inverse[:len(joints)] \
            if joints else np.zeros((0, 4, 4))
        attrs = prim.get("attributes", {})
        blend = np.zeros((len(vertices), 4, 4))
        k = 0
        while f"JOINTS_{k}" in attrs and f"WEIGHTS_{k}" in attrs:
            ids = self.accessor(attrs[f"JOINTS_{k}"]).astype(np.int64)
            weights = self.accessor(attrs[f"WEIGHTS_{k}"]).astype(np.float64)
            if ids.shape != (len(vertices), 4) or weights.shape != (len(vertices), 4):
                raise MeshFileError(f"{self.path}: JOINTS_{k}/WEIGHTS_{k} do not match the "
                                    "positions")
            if ids.size and (ids.min() < 0 or ids.max() >= len(joints)):
                raise MeshFileError(f"{self.path}: JOINTS_{k} names joints the skin lacks")
            blend += np.einsum("vk,vkij->vij", weights, joint_matrix[ids])
            k += 1
        lin = blend[:, :3, :3]
        # vertices with no weight stay where the mesh has them
        bad = np.abs(np.linalg.det(lin)) < 1e-12
        lin[bad] = np.eye(3)
        blend[bad, :3, 3] = 0.0
        out_v = np.einsum("vij,vj->vi", lin, vertices) + blend[:, :3, 3]
        out_n = None
        if normals is not None:
            out_n = np.einsum("vji,vj->vi", np.linalg.inv(lin), normals)
        return out_v, out_n

    def _scene_sets(self):
        matrix, parent = self._world_matrices()
        nodes = self.doc.get("nodes", [])
        sets = []
        for i in self._scene_nodes(parent):
            node = nodes[i]
            if "mesh" not in node:
                continue
            mesh = self._items("meshes", node["mesh"])
            groups = {}
            for k, prim in enumerate(mesh.get("primitives", [])):
                attrs = prim.get("attributes", {})
                if prim.get("mode", TRIANGLES) not in (TRIANGLES, TRIANGLE_STRIP,
                                                        TRIANGLE_FAN) \
                        or "POSITION" not in attrs:
                    continue  # points and lines neither receive nor occlude
                targets = tuple(t.get("POSITION") for t in prim.get("targets", []))
                groups.setdefault((attrs["POSITION"], targets), []).append(k)
            base = node.get("name") or mesh.get("name") or f"node{i}"
            for g, ((position, _), prims) in enumerate(groups.items()):
                name = base if len(groups) == 1 else f"{base}/{g}"
                sets.append({"node": i, "mesh": node["mesh"], "primitives": prims,
                             "part": self._part(name, node, mesh, prims, matrix, i)})
        return sets

    def _part(self, name, node, mesh, prims, matrix, index):
        # a corrupt file's NaN payloads make numpy warn as it casts; the
        # checks of the joined geometry say what is wrong instead
        with np.errstate(invalid="ignore", over="ignore"):
            return self._part_arrays(name, node, mesh, prims, matrix, index)

    def _part_arrays(self, name, node, mesh, prims, matrix, index):
        first = mesh["primitives"][prims[0]]
        attrs = first["attributes"]
        vertices = self.accessor(attrs["POSITION"])
        if vertices.shape[1] != 3:
            raise MeshFileError(f"{self.path}: {name}'s POSITION is not VEC3")
        vertices = vertices.astype(np.float64)
        weights = node.get("weights", mesh.get("weights"))
        for w, target in zip(weights or (), first.get("targets", [])):
            if w and "POSITION" in target:
                vertices = vertices + w * self.accessor(target["POSITION"])
        # the file's normals, when every primitive of the set has the same
        normal_ids = {mesh["primitives"][k]["attributes"].get("NORMAL") for k in prims}
        normals = None
        if len(normal_ids) == 1 and None not in normal_ids:
            normals = self.accessor(normal_ids.pop()).astype(np.float64)
            if normals.shape != vertices.shape:
                normals = None
            else:
                for w, target in zip(weights or (), first.get("targets", [])):
                    if w and "NORMAL" in target:
                        normals = normals + w * self.accessor(target["NORMAL"])
        faces = np.vstack([self._triangles(mesh["primitives"][k], len(vertices))
                           for k in prims])
        if "skin" in node:
            vertices, normals = self._skinned(node, first, vertices, normals, matrix)
        else:
            m = matrix(index)
            lin = m[:3, :3]
            vertices = vertices @ lin.T + m[:3, 3]
            if np.linalg.det(lin) < 0:
                faces = faces[:, ::-1]  # glTF: a mirroring transform turns the winding
            if normals is not None:
                normals = normals @ np.linalg.inv(lin) if abs(np.linalg.det(lin)) > 1e-300 \
                    else None
        return Part(name, vertices, faces, normals)

    def read_values(self, attribute):
        """Each part's values of a vertex attribute (``"_AO"``...), or None
        where a part lacks it."""
        out = []
        for s in self._sets:
            mesh = self._items("meshes", self.doc["nodes"][s["node"]]["mesh"])
            acc = mesh["primitives"][s["primitives"][0]]["attributes"].get(attribute)
            out.append(None if acc is None else self.accessor(acc))
        return out

    # -- writing ---------------------------------------------------------------

    def write(self, path, ao, *, colors="auto", bent_normals=None):
        """Write the asset to ``path`` (``.glb`` or ``.gltf``) with ``ao`` added.

        Parameters
        ----------
        ao : list of (V_i,) arrays, one per part, or one joined (V,) array
        colors : {"auto", True, False}
            ``COLOR_0`` (grey AO, RGBA unsigned bytes): ``"auto"`` only on
            primitives with neither colours nor a material (glTF multiplies
            the base colour by ``COLOR_0``, so grey AO would darken a
            textured asset); True on all (a ``COLOR_0`` there moves to the
            next free ``COLOR_n``); False on none.
        bent_normals : list of (V_i, 3) arrays, optional
            Written as ``_BENT_NORMAL``.

        Returns
        -------
        dict
            ``colored``: primitives given ``COLOR_0``; ``primitives``: those
            given ``_AO``.
        """
        path = os.fspath(path)
        ext = os.path.splitext(path)[1].lower()
        if ext not in (".glb", ".gltf"):
            raise MeshFileError(f"a glTF asset is written to .glb or .gltf, not {path!r}")
        colors = check_colors(colors)
        ao = check_values(ao, self.parts)
        bent = [None] * len(ao) if bent_normals is None else \
            check_values(bent_normals, self.parts, "bent_normals")
        doc = copy.deepcopy(self.doc)
        blob = bytearray()
        new_views = []

        def add(values, component, typ, normalized=False, bounds=False):
            values = np.ascontiguousarray(values)
            blob.extend(b"\0" * (-len(blob) % 4))
            view = {"buffer": None, "byteOffset": len(blob), "byteLength": values.nbytes,
                    "target": ARRAY_BUFFER}
            blob.extend(values.tobytes())
            views = doc.setdefault("bufferViews", [])
            views.append(view)
            new_views.append(view)
            acc = {"bufferView": len(views) - 1, "componentType": component,
                   "count": len(values), "type": typ}
            if normalized:
                acc["normalized"] = True
            if bounds and len(values):
                flat = values.reshape(len(values), -1)
                acc["min"] = [float(x) for x in flat.min(axis=0)]
                acc["max"] = [float(x) for x in flat.max(axis=0)]
            accessors = doc.setdefault("accessors", [])
            accessors.append(acc)
            return len(accessors) - 1

        owner, copies = {}, {}
        summary = {"primitives": 0, "colored": 0}
        for s, a, b in zip(self._sets, ao, bent):
            node = doc["nodes"][s["node"]]
            mesh_index = node["mesh"]
            if owner.setdefault(mesh_index, s["node"]) != s["node"]:
                # another node draws this mesh too: this node's own copy of the
                # entry, sharing its accessors, holds this node's AO
                key = (mesh_index, s["node"])
                if key not in copies:
                    doc["meshes"].append(copy.deepcopy(self.doc["meshes"][mesh_index]))
                    copies[key] = len(doc["meshes"]) - 1
                node["mesh"] = mesh_index = copies[key]
            mesh = doc["meshes"][mesh_index]
            ao_acc = add(a, FLOAT, "SCALAR", bounds=True)
            bent_acc = None if b is None else add(b.astype(np.float32), FLOAT, "VEC3")
            color_acc = None
            for k in s["primitives"]:
                prim = mesh["primitives"][k]
                attrs = prim["attributes"]
                attrs["_AO"] = ao_acc
                if bent_acc is not None:
                    attrs["_BENT_NORMAL"] = bent_acc
                summary["primitives"] += 1
                had = "COLOR_0" in attrs
                if colors is True or (colors == "auto" and not had and "material" not in prim):
                    if color_acc is None:
                        color_acc = add(grey(a), UNSIGNED_BYTE, "VEC4", normalized=True)
                    if had:
                        n = 1
                        while f"COLOR_{n}" in attrs:
                            n += 1
                        attrs[f"COLOR_{n}"] = attrs["COLOR_0"]
                    attrs["COLOR_0"] = color_acc
                    summary["colored"] += 1
        self.write_document(path, doc, blob, new_views)
        return summary

    def write_document(self, path, doc, blob, new_views):
        """Write ``doc`` (an edited copy of this asset's document) to ``path``
        (``.glb`` or ``.gltf``), with ``blob``, the new bytes that the buffer
        views ``new_views`` (their ``buffer`` still None) point into, placed
        in a buffer; a GLB embeds every file the input referred to, a .gltf
        written elsewhere gets copies of them beside it."""
        ext = os.path.splitext(os.fspath(path))[1].lower()
        if ext == ".glb":
            self._embed_resources(doc, blob, new_views)
        binary = self._place_new_data(doc, blob, new_views, ext)
        if ext == ".gltf":
            self._carry_resources(doc, os.path.dirname(os.path.abspath(path)))
        if ext == ".glb":
            data = glb_bytes(doc, binary)
        else:
            data = json.dumps(doc, ensure_ascii=False, indent=1).encode("utf-8")
        write_bytes(path, data)

    def _place_new_data(self, doc, blob, new_views, ext):
        """Put the new bytes in a buffer: a GLB's BIN chunk (after the
        input's, or a new one), else a buffer of their own as a data uri
        (a .gltf). The BIN chunk to write (GLB), or None."""
        buffers = doc.setdefault("buffers", [])
        has_bin = bool(buffers) and "uri" not in buffers[0]  # the input's BIN chunk
        binary = None
        if ext == ".glb" and not has_bin:
            # a GLB's BIN chunk is buffers[0]: put one there, the others one further
            fresh = {id(v) for v in new_views}
            for view in doc.get("bufferViews", []):
                targets = [view] + [view.get("extensions", {}).get(name) for name in
                                    ("EXT_meshopt_compression", "KHR_meshopt_compression")]
                for target in targets:
                    if isinstance(target, dict) and id(target) not in fresh and \
                            isinstance(target.get("buffer"), int):
                        target["buffer"] += 1
            buffers.insert(0, {"byteLength": 0})
        if has_bin or ext == ".glb":
            old = bytes(self._buffer(0))[:buffers[0]["byteLength"]] if has_bin else b""
            start = len(old) + (-len(old) % 4)
            binary = old + b"\0" * (start - len(old)) + bytes(blob)
            buffers[0]["byteLength"] = len(binary)
            target = 0
            if ext == ".gltf":  # a .gltf has no BIN chunk: the same bytes as a data uri
                buffers[0]["uri"] = data_uri(binary)
                binary = None
        else:
            start, target = 0, len(buffers)
            buffers.append({"byteLength": len(blob), "uri": data_uri(blob)})
        for view in new_views:
            view["buffer"] = target
            view["byteOffset"] += start
        if not buffers:
            del doc["buffers"]
        return binary

    def _embed_resources(self, doc, blob, new_views):
        """A GLB holds all it needs: the buffers that are files or data uris,
        and the images that are, go into ``blob`` (later the BIN chunk, after
        the input's own), their buffer views and images pointed there. Their
        bytes are the same; only where they are changes."""
        buffers = doc.get("buffers", [])
        moved = {}  # old buffer index -> its bytes' offset in blob
        for i, buf in enumerate(buffers):
            if "uri" in buf:
                data = bytes(self._buffer(i))[:buf.get("byteLength", 0)]
                blob.extend(b"\0" * (-len(blob) % 4))
                moved[i] = len(blob)
                blob.extend(data)
        if not moved:
            return
        # the views into moved buffers become views into blob (placed with the
        # new views); the others renumbered past the buffers that went
        keep = [i for i in range(len(buffers)) if i not in moved]
        index = {old: new for new, old in enumerate(keep)}
        fresh = {id(v) for v in new_views}
        for view in doc.get("bufferViews", []):
            if id(view) in fresh:
                continue
            targets = [view] + [view.get("extensions", {}).get(name) for name in
                                ("EXT_meshopt_compression", "KHR_meshopt_compression")]
            for target in targets:
                if not isinstance(target, dict) or not isinstance(target.get("buffer"), int):
                    continue
                if target["buffer"] in moved:
                    target["byteOffset"] = target.get("byteOffset", 0) + moved[target["buffer"]]
                    new_views.append(target)
                else:
                    target["buffer"] = index[target["buffer"]]
        doc["buffers"] = [buffers[i] for i in keep]
        for image in doc.get("images", []):
            uri = image.get("uri")
            if not uri:
                continue
            data, mime = self._image_bytes(uri)
            blob.extend(b"\0" * (-len(blob) % 4))
            view = {"buffer": None, "byteOffset": len(blob), "byteLength": len(data)}
            blob.extend(data)
            doc.setdefault("bufferViews", []).append(view)
            new_views.append(view)
            del image["uri"]
            image["bufferView"] = len(doc["bufferViews"]) - 1
            image.setdefault("mimeType", mime)

    def _image_bytes(self, uri):
        if uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            mime = head[5:].split(";")[0] or "application/octet-stream"
            return (base64.b64decode(payload) if head.endswith(";base64")
                    else urllib.parse.unquote_to_bytes(payload)), mime
        file = os.path.join(self.folder, urllib.parse.unquote(uri))
        if not os.path.isfile(file):
            raise MeshFileError(f"{self.path}: image {uri} is missing")
        with open(file, "rb") as fh:
            data = fh.read()
        mime = mimetypes.guess_type(file)[0] or \
            {".ktx2": "image/ktx2"}.get(os.path.splitext(file)[1].lower(),
                                        "application/octet-stream")
        return data, mime

    def _carry_resources(self, doc, out_folder):
        """A .gltf written to another folder gets copies of the files it
        refers to (buffers, images) beside it, so that it is whole there."""
        for item in doc.get("buffers", []) + doc.get("images", []):
            uri = item.get("uri")
            if uri and is_relative_file(uri):
                path = urllib.parse.unquote(uri)
                moved = carried(path, self.folder, out_folder)
                if moved != path:
                    item["uri"] = urllib.parse.quote(moved)
