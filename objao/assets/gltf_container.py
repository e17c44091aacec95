"""The glTF 2.0 container: GLB chunks and JSON, data uris, accessor types and
node transforms. No objao types: what :mod:`objao.assets.gltf` reads with."""
import base64
import json
import struct
import urllib.parse

import numpy as np

from ..errors import MeshFileError

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
COMPONENTS = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
FLOAT, UNSIGNED_BYTE = 5126, 5121
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
# glTF's mapping of normalised integers to [-1, 1] or [0, 1]
NORMALISED = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
TRIANGLES, TRIANGLE_STRIP, TRIANGLE_FAN = 4, 5, 6
ARRAY_BUFFER = 34962
# the positions are not in the buffers but in a compressed stream of their own
COMPRESSED = ("KHR_draco_mesh_compression", "EXT_meshopt_compression",
               "KHR_meshopt_compression")


def parse_file(data, path):
    """(document, BIN chunk or None) of a .gltf or .glb file's bytes."""
    if data[:4] == GLB_MAGIC:
        if len(data) < 20:
            raise MeshFileError(f"{path}: a GLB too short for its header")
        version, length = struct.unpack_from("<II", data, 4)
        if version != 2:
            raise MeshFileError(f"{path}: GLB version {version}; only glTF 2.0 is read")
        if length > len(data):
            raise MeshFileError(f"{path}: the GLB header states {length} bytes but the file "
                                f"has {len(data)} (truncated?)")
        offset, doc, binary = 12, None, None
        while offset + 8 <= length:
            size, kind = struct.unpack_from("<II", data, offset)
            offset += 8
            if offset + size > length:
                raise MeshFileError(f"{path}: a GLB chunk runs past the end of the file")
            chunk = data[offset:offset + size]
            offset += size
            if kind == CHUNK_JSON and doc is None:
                doc = parse_json(chunk, path)
            elif kind == CHUNK_BIN and binary is None:
                binary = chunk
            # other chunks: glTF says to ignore them
        if doc is None:
            raise MeshFileError(f"{path}: a GLB without a JSON chunk")
        return doc, binary
    return parse_json(data, path), None


def parse_json(data, path):
    try:
        doc = json.loads(data.decode("utf-8-sig"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise MeshFileError(f"{path}: not glTF JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise MeshFileError(f"{path}: not glTF JSON (the top level is not an object)")
    return doc


def glb_bytes(doc, binary):
    text = json.dumps(doc, ensure_ascii=False, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    out = [struct.pack("<II", len(text), CHUNK_JSON), text]
    if binary is not None:
        binary = bytes(binary) + b"\0" * (-len(binary) % 4)
        out += [struct.pack("<II", len(binary), CHUNK_BIN), binary]
    body = b"".join(out)
    return GLB_MAGIC + struct.pack("<II", 2, 12 + len(body)) + body


def data_uri(data):
    return "data:application/octet-stream;base64," + base64.b64encode(bytes(data)).decode()


def is_relative_file(uri):
    return not uri.startswith("data:") and not urllib.parse.urlsplit(uri).scheme


def quaternion_matrix(q):
    x, y, z, w = q
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)]])


def local_matrix(node):
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
    m = np.eye(4)
    m[:3, :3] = quaternion_matrix(node.get("rotation", (0.0, 0.0, 0.0, 1.0))) \
        * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m
