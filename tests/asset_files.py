"""A textured, normal-carrying, two-mesh scene written as GLB, glTF, PLY and OBJ
by code of its own (numpy, json and struct: no objao), for the bake tests.

The scene: a floor plate (positions, normals, UVs, tangents, a textured
material) and a ball above it (positions and normals interleaved in one
buffer view, UVs, a custom float attribute, no material), the ball also drawn
a second time by another node. The glTF nodes move the meshes by rotations,
translations and a scale (a TRS and a matrix), so that the bake must work in
world space; they are exact in floating point (half turns, quarter turns, a
scale of 1/2), so that the world positions computed here equal objao's bit
for bit.
"""
import json
import struct
import zlib

import numpy as np
import trimesh
from trimesh.remesh import subdivide_to_size

def png(width=4, height=4):
    """A small RGB PNG, written by hand (the bytes must survive, not be drawn)."""
    rows = b"".join(b"\0" + bytes((17 * (x + y)) % 256 for x in range(width) for _ in range(3))
                    for y in range(height))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2,
                                                            0, 0, 0)) + \
        chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b"")


def floor_mesh():
    box = trimesh.creation.box(extents=[3.0, 3.0, 0.2])
    v, f = subdivide_to_size(box.vertices, box.faces, max_edge=0.4)
    m = trimesh.Trimesh(v, f, process=False)
    v = np.asarray(m.vertices, dtype=np.float32)
    n = np.asarray(m.vertex_normals, dtype=np.float32)
    uv = ((v[:, :2] + 1.5) / 3.0).astype(np.float32)
    tangent = np.column_stack([np.ones(len(v)), np.zeros(len(v)), np.zeros(len(v)),
                               np.ones(len(v))]).astype(np.float32)
    return v, np.asarray(m.faces, dtype=np.uint32), n, uv, tangent


def ball_mesh():
    m = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    v = np.asarray(m.vertices, dtype=np.float32)
    n = np.asarray(m.vertex_normals, dtype=np.float32)
    uv = (0.5 + 0.5 * v[:, :2]).astype(np.float32)
    custom = np.linspace(-1.0, 1.0, len(v)).astype(np.float32)
    return v, np.asarray(m.faces, dtype=np.uint16), n, uv, custom


# the ball's node: a half turn about z (quaternion (0, 0, 1, 0)), lifted to rest
# 0.1 above the floor; a second node draws the same mesh elsewhere, a quarter
# turn about z and half the size, as a column-major matrix
BALL_NODE = {"rotation": [0.0, 0.0, 1.0, 0.0], "translation": [0.25, -0.25, 0.7]}
BALL_MATRIX = np.array([[-1.0, 0, 0, 0.25], [0, -1.0, 0, -0.25], [0, 0, 1.0, 0.7],
                        [0, 0, 0, 1.0]])
BALL2_MATRIX = np.array([[0.0, -0.5, 0, -0.75], [0.5, 0.0, 0, 0.75], [0, 0, 0.5, 0.4],
                         [0, 0, 0, 1.0]])
BALL2_NODE = {"matrix": [float(x) for x in BALL2_MATRIX.T.ravel()]}


def gltf_scene():
    """(document, binary buffer) of the scene, every attribute in one buffer (the
    ball without UVs: glTF has no use for them without a material)."""
    fv, ff, fn, fuv, ft = floor_mesh()
    bv, bf, bn, buv, bc = ball_mesh()
    blob = bytearray()
    views, accessors = [], []

    def view(data, target=None, stride=None):
        blob.extend(b"\0" * (-len(blob) % 4))
        v = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)}
        if target:
            v["target"] = target
        if stride:
            v["byteStride"] = stride
        blob.extend(data)
        views.append(v)
        return len(views) - 1

    def accessor(view_index, component, count, typ, offset=0, bounds=None):
        a = {"bufferView": view_index, "componentType": component, "count": count, "type": typ}
        if offset:
            a["byteOffset"] = offset
        if bounds is not None:
            a["min"], a["max"] = [float(x) for x in bounds.min(0)], \
                [float(x) for x in bounds.max(0)]
        accessors.append(a)
        return len(accessors) - 1

    floor_attrs = {
        "POSITION": accessor(view(fv.tobytes(), 34962), 5126, len(fv), "VEC3", bounds=fv),
        "NORMAL": accessor(view(fn.tobytes(), 34962), 5126, len(fv), "VEC3"),
        "TEXCOORD_0": accessor(view(fuv.tobytes(), 34962), 5126, len(fv), "VEC2"),
        "TANGENT": accessor(view(ft.tobytes(), 34962), 5126, len(fv), "VEC4"),
    }
    floor_indices = accessor(view(ff.tobytes(), 34963), 5125, ff.size, "SCALAR")
    interleaved = np.hstack([bv, bn]).astype(np.float32)  # position, normal per vertex
    iv = view(interleaved.tobytes(), 34962, stride=24)
    ball_attrs = {
        "POSITION": accessor(iv, 5126, len(bv), "VEC3", bounds=bv),
        "NORMAL": accessor(iv, 5126, len(bv), "VEC3", offset=12),
        "_CUSTOM": accessor(view(bc.tobytes(), 34962), 5126, len(bv), "SCALAR"),
    }
    ball_indices = accessor(view(bf.tobytes(), 34963), 5123, bf.size, "SCALAR")
    image_view = view(png())
    doc = {
        "asset": {"version": "2.0", "generator": "objao tests", "extras": {"kept": True}},
        "extensionsUsed": ["KHR_materials_emissive_strength"],
        "scene": 0,
        "scenes": [{"name": "stage", "nodes": [0]}],
        "nodes": [
            {"name": "root", "children": [1, 2, 3], "extras": {"note": "a parent"}},
            {"name": "floor", "mesh": 0},
            dict({"name": "ball", "mesh": 1}, **BALL_NODE),
            dict({"name": "ball copy", "mesh": 1}, **BALL2_NODE),
        ],
        "meshes": [
            {"name": "floor", "primitives": [{"attributes": floor_attrs, "indices": floor_indices,
                                              "material": 0, "mode": 4}]},
            {"name": "ball", "primitives": [{"attributes": ball_attrs,
                                             "indices": ball_indices}]},
        ],
        "materials": [{"name": "checker", "pbrMetallicRoughness": {
            "baseColorTexture": {"index": 0}, "metallicFactor": 0.0},
            "normalTexture": {"index": 0}, "emissiveFactor": [0.1, 0.1, 0.1],
            "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}}}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9987}],
        "images": [{"bufferView": image_view, "mimeType": "image/png", "name": "checker"}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    return doc, bytes(blob)


def write_glb(path, doc, blob):
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    blob = blob + b"\0" * (-len(blob) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + \
        struct.pack("<II", len(blob), 0x004E4942) + blob
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body)


def write_gltf(path, doc, blob, bin_name="scene_data.bin"):
    """A .gltf whose buffer is an external file, and whose image is an external
    PNG in a subfolder."""
    doc = json.loads(json.dumps(doc))
    doc["buffers"][0]["uri"] = bin_name
    (path.parent / bin_name).write_bytes(blob)
    (path.parent / "textures").mkdir(exist_ok=True)
    (path.parent / "textures" / "checker.png").write_bytes(png())
    doc["images"][0] = {"uri": "textures/checker.png", "name": "checker"}
    path.write_text(json.dumps(doc, indent=2))


def world_scene():
    """The glTF scene's geometry in world space, as the tests expect it:
    (vertices, faces, normals) per node, in node order."""
    fv, ff, fn, _, _ = floor_mesh()
    bv, bf, bn, _, _ = ball_mesh()
    out = [(fv.astype(np.float64), ff.reshape(-1, 3).astype(np.int64), fn.astype(np.float64))]
    for m in (BALL_MATRIX, BALL2_MATRIX):
        v = bv.astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        n = bn.astype(np.float64) @ np.linalg.inv(m[:3, :3])
        out.append((v, bf.reshape(-1, 3).astype(np.int64), n))
    return out


def ply_scene():
    """(header lines, vertex table, face table) of the floor and one ball as one
    PLY: normals, UVs, a double property, a texture comment; faces with a flag."""
    (fv, ff, fn), (bv, bf, bn) = world_scene()[:2]
    _, _, _, fuv, _ = floor_mesh()
    _, _, _, buv, _ = ball_mesh()
    v = np.vstack([fv, bv])
    n = np.vstack([fn, bn])
    uv = np.vstack([fuv, buv])
    faces = np.vstack([ff, bf + len(fv)])
    vertex = np.zeros(len(v), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"),
                                     ("ny", "<f4"), ("nz", "<f4"), ("s", "<f4"), ("t", "<f4"),
                                     ("confidence", "<f8")])
    for k, name in enumerate("xyz"):
        vertex[name] = v[:, k]
    for k, name in enumerate(("nx", "ny", "nz")):
        vertex[name] = n[:, k]
    vertex["s"], vertex["t"] = uv[:, 0], uv[:, 1]
    vertex["confidence"] = np.linspace(0.0, 1.0, len(v))
    face = np.zeros(len(faces), dtype=[("n", "u1"), ("vertex_indices", "<i4", (3,)),
                                       ("flags", "<i4")])
    face["n"] = 3
    face["vertex_indices"] = faces
    face["flags"] = np.arange(len(faces)) % 5
    header = ["ply", "format binary_little_endian 1.0", "comment made by the objao tests",
              "comment TextureFile textures/checker.png", f"element vertex {len(v)}",
              "property float x", "property float y", "property float z",
              "property float nx", "property float ny", "property float nz",
              "property float s", "property float t", "property double confidence",
              f"element face {len(faces)}", "property list uchar int vertex_indices",
              "property int flags", "element camera 1", "property float view_px",
              "end_header"]
    return header, vertex, face


def write_ply(path):
    header, vertex, face = ply_scene()
    camera = np.array([1.25], "<f4").tobytes()
    path.write_bytes(("\n".join(header) + "\n").encode() + vertex.tobytes() + face.tobytes()
                     + camera)


def write_ply_ascii(path):
    """The same scene as ASCII, with CRLF line ends."""
    header, vertex, face = ply_scene()
    header = [h.replace("binary_little_endian", "ascii") for h in header]
    lines = [" ".join(repr(float(x)) if isinstance(x, (float, np.floating)) else str(x)
                      for x in row) for row in vertex.tolist()]
    faces = [f"3 {a} {b} {c} {g}" for (a, b, c), g in zip(face["vertex_indices"], face["flags"])]
    path.write_bytes(("\r\n".join(header + lines + faces + ["1.25"]) + "\r\n").encode())


def obj_text():
    """The floor and one ball as two OBJ objects with UVs, normals and a material."""
    (fv, ff, fn), (bv, bf, bn) = world_scene()[:2]
    _, _, _, fuv, _ = floor_mesh()
    _, _, _, buv, _ = ball_mesh()
    out = ["# made by the objao tests", "mtllib scene.mtl"]
    base = 0
    for name, v, f, n, uv in (("floor", fv, ff, fn, fuv), ("ball", bv, bf, bn, buv)):
        out += [f"o {name}"]
        out += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in v]
        out += [f"vt {s:.6f} {t:.6f}" for s, t in uv]
        out += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in n]
        out += ["usemtl checker" if name == "floor" else "usemtl plain", "s 1"]
        out += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in tri + base) for tri in f]
        base += len(v)
    return "\n".join(out) + "\n"


def write_obj(path):
    path.write_text(obj_text())
    (path.parent / "scene.mtl").write_text(
        "newmtl checker\nmap_Kd textures/checker.png\nnewmtl plain\nKd 0.8 0.8 0.8\n")
    (path.parent / "textures").mkdir(exist_ok=True)
    (path.parent / "textures" / "checker.png").write_bytes(png())
