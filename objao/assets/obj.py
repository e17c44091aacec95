"""Wavefront OBJ assets, edited, never re-exported.

Every line is kept byte for byte (texture coordinates, normals, groups,
materials, smoothing groups, comments, line endings) except the ``v`` lines,
which get the AO appended as a grey vertex colour, ``v x y z r g b`` (the
extension that trimesh, MeshLab and Blender read): OBJ has no other place for
a per-vertex value, and its readers do not multiply a material's texture by
it. The colours are written with nine significant digits, so that the AO
reads back as the same float32. An output written to another folder gets
copies of the material libraries (``mtllib``) and of the textures they name
beside it.
"""
import os

import numpy as np

from ..errors import MeshFileError
from .common import Part, carried, check_colors, check_values, fan, float_text, read_bytes, \
    write_bytes

__all__ = ["ObjAsset"]

# material library statements that name a file (the last word of the line)
_MTL_FILES = {b"map_Ka", b"map_Kd", b"map_Ks", b"map_Ns", b"map_d", b"map_bump", b"bump",
              b"disp", b"decal", b"refl", b"norm", b"map_Pr", b"map_Pm", b"map_Ps",
              b"map_Ke"}


def _index(word, count, what, path):
    """A 0-based index from an OBJ index (1-based, or negative: from the end)."""
    try:
        i = int(word)
    except ValueError:
        raise MeshFileError(f"{path}: a bad {what} index {word!r}") from None
    i = i - 1 if i > 0 else count + i
    if i < 0 or i >= count:
        raise MeshFileError(f"{path}: {what} index {word.decode('latin-1')} is out of range "
                            f"(1..{count} at that line)")
    return i


class ObjAsset:
    """An OBJ file read for baking (see the module's notes): one part."""

    family = "obj"

    def __init__(self, path):
        self.path = os.fspath(path)
        self.folder = os.path.dirname(os.path.abspath(self.path))
        self.lines = read_bytes(self.path).splitlines(keepends=True)
        self.v_rows, self.v_sizes = [], []
        positions, normals = [], []
        sizes, corners, corner_normals = [], [], []
        for k, line in enumerate(self.lines):
            words = line.split(b"#", 1)[0].split()
            if not words:
                continue
            head = words[0]
            if head == b"v":
                if len(words) < 4:
                    raise MeshFileError(f"{self.path}: a v line with fewer than 3 "
                                        f"coordinates: {line.strip()!r}")
                positions.append(words[1:4])
                self.v_rows.append(k)
                self.v_sizes.append(len(words) - 1)
            elif head == b"vn" and len(words) >= 4:
                normals.append(words[1:4])
            elif head == b"f":
                refs = [w.split(b"/") for w in words[1:]]
                for r in refs:
                    corners.append(_index(r[0], len(positions), "vertex", self.path))
                    corner_normals.append(
                        _index(r[2], len(normals), "normal", self.path)
                        if len(r) > 2 and r[2] else -1)
                sizes.append(len(refs))
        if not positions:
            raise MeshFileError(f"{self.path} holds no vertices")
        try:
            vertices = np.array(positions, dtype=np.float64)
            vn = np.array(normals, dtype=np.float64).reshape(-1, 3)
        except ValueError:
            raise MeshFileError(f"{self.path}: a v or vn line holds something other than "
                                "numbers") from None
        sizes = np.array(sizes, dtype=np.int64)
        corners = np.array(corners, dtype=np.int64)
        faces = fan(np.cumsum(sizes) - sizes, sizes, corners)
        if not len(faces):
            raise MeshFileError(f"{self.path} holds no triangles")
        self.parts = [Part(os.path.splitext(os.path.basename(self.path))[0], vertices, faces,
                           self._vertex_normals(len(vertices), corners,
                                                np.array(corner_normals, dtype=np.int64), vn))]

    @staticmethod
    def _vertex_normals(count, corners, corner_normals, vn):
        """Per vertex: the sum of the distinct normals its corners name (one
        where the vertex is smooth), unit length; None where the file has none."""
        has = corner_normals >= 0
        if not has.any():
            return None
        pairs = np.unique(np.column_stack([corners[has], corner_normals[has]]), axis=0)
        total = np.zeros((count, 3))
        np.add.at(total, pairs[:, 0], vn[pairs[:, 1]])
        return total  # Part makes them unit, NaN where the sum is zero

    def _carry_library(self, word, out_folder):
        """A material library copied beside an output in another folder, with
        the textures it names (their paths as the library has them)."""
        name = word.decode("utf-8", "surrogateescape")
        moved = carried(name, self.folder, out_folder)
        if os.path.realpath(self.folder) != os.path.realpath(out_folder):
            source = os.path.join(self.folder, name)
            if not os.path.isfile(source):
                return word  # the input's library is missing: left as it is
            for line in read_bytes(source).splitlines():
                words = line.split()
                if words[:1] and words[0] in _MTL_FILES and len(words) > 1:
                    texture = words[-1].decode("utf-8", "surrogateescape")
                    if not texture.startswith(".."):
                        carried(texture, os.path.dirname(source),
                                os.path.dirname(os.path.join(out_folder, moved)))
        return moved.encode("utf-8", "surrogateescape")

    def read_values(self):
        """The AO of each vertex from its colour's first channel, or None
        where the file's vertices have no colours."""
        if min(self.v_sizes) < 6:
            return None
        red = [self.lines[k].split(b"#", 1)[0].split()[4] for k in self.v_rows]
        return np.array(red, dtype=np.float64)[:, None]

    def write(self, path, ao, *, colors="auto", bent_normals=None):
        """Write the file to ``path`` (``.obj``) with ``ao`` as vertex colours.

        ``colors="auto"`` adds them where the vertices have none; a file whose
        vertices already carry colours needs ``colors=True`` to replace them
        (OBJ has no other place for AO), and ``colors=False`` leaves nothing to
        write. Bent normals have no place in OBJ. Returns ``{"colored": 1}``.
        """
        path = os.fspath(path)
        if os.path.splitext(path)[1].lower() != ".obj":
            raise MeshFileError(f"an OBJ asset is written to .obj, not {path!r}")
        colors = check_colors(colors)
        (ao,) = check_values(ao, self.parts)
        if bent_normals is not None:
            raise MeshFileError("OBJ has no place for bent normals: write them to .ply, .glb "
                                "or .gltf")
        if colors is False:
            raise MeshFileError("OBJ holds AO only as vertex colours: colors=False leaves "
                                "nothing to write")
        if max(self.v_sizes) == 4 or max(self.v_sizes) == 7:
            raise MeshFileError(f"{self.path}: its v lines carry a weight w, beside which a "
                                "colour cannot be told apart")
        coloured = max(self.v_sizes) >= 6
        if coloured and colors != True:  # noqa: E712 (True, not "auto")
            raise MeshFileError(f"{self.path}: its vertices already carry colours, and OBJ has "
                                "no other place for AO: pass colors=True to replace them, or "
                                "bake to .ply or .npy")
        text = float_text(ao)
        lines = list(self.lines)
        for k, value in zip(self.v_rows, text):
            line = lines[k]
            body = line.rstrip(b"\r\n")
            eol = line[len(body):]
            code, hash_, comment = body.partition(b"#")
            words = code.split()
            grey = value.encode("ascii")
            new = b" ".join(words[:4] + [grey, grey, grey])
            lines[k] = new + ((b" " + hash_ + comment) if hash_ else b"") + eol
        out_folder = os.path.dirname(os.path.abspath(path))
        for k, line in enumerate(lines):
            words = line.split(b"#", 1)[0].split()
            if words[:1] == [b"mtllib"] and len(words) > 1:
                body = line.rstrip(b"\r\n")
                moved = [self._carry_library(w, out_folder) for w in words[1:]]
                if moved != words[1:]:
                    lines[k] = b"mtllib " + b" ".join(moved) + line[len(body):]
        write_bytes(path, b"".join(lines))
        return {"colored": 1}
