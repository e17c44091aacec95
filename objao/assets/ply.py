"""PLY assets (ASCII and binary), edited, never re-exported.

The header is kept line for line (comments, ``obj_info``, every element and
property in its order) and every element other than ``vertex`` byte for byte.
The vertex element keeps each of its properties (normals, texture
coordinates, colours, anything else) with its type and bits; a bake appends
``quality`` (MeshLab's AO convention) and ``ao`` as floats, ``bent_x/y/z``
when asked, and grey ``red green blue alpha`` where the file has neither
vertex colours nor a texture (or when asked). Properties of those names that
the file already has are replaced, not doubled. A texture that a ``comment
TextureFile`` names is copied beside an output written to another folder.
"""
import os
import struct

import numpy as np

from ..errors import MeshFileError
from .common import (Part, carried, check_colors, check_values, fan, float_text, grey,
                     read_bytes, write_bytes)

__all__ = ["PlyAsset"]

_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
          "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
          "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
          "float64": "f8"}
_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_AO_PROPS = ("quality", "ao")
_BENT_PROPS = ("bent_x", "bent_y", "bent_z")
_COLOR_PROPS = ("red", "green", "blue", "alpha")


class _Element:
    def __init__(self, name, count):
        self.name, self.count = name, count
        self.props = []      # (name, type, list count type or None)
        self.lines = []      # header line indices: the element line and its properties
        self.span = None     # binary: (start, end) in the body
        self.rows = None     # ascii: body line indices
        self.table = None    # binary scalar-only element: structured array


class PlyAsset:
    """A PLY file read for baking (see the module's notes): one part."""

    family = "ply"

    def __init__(self, path):
        self.path = os.fspath(path)
        self.folder = os.path.dirname(os.path.abspath(self.path))
        data = read_bytes(self.path)
        self._parse_header(data)
        if self.endian is None:
            self._parse_ascii()
        else:
            self._parse_binary()
        vertex = self._element("vertex")
        names = [p[0] for p in vertex.props]
        if not {"x", "y", "z"} <= set(names):
            raise MeshFileError(f"{self.path}: the vertex element has no x, y, z")
        vertices = np.column_stack([self._column(vertex, a) for a in "xyz"])
        normals = None
        if {"nx", "ny", "nz"} <= set(names):
            normals = np.column_stack([self._column(vertex, a) for a in ("nx", "ny", "nz")])
        faces = self._faces(len(vertices))
        if not len(faces):
            raise MeshFileError(f"{self.path} holds no triangles")
        name = os.path.splitext(os.path.basename(self.path))[0]
        self.parts = [Part(name, vertices, faces, normals)]

    # -- reading ---------------------------------------------------------------

    def _parse_header(self, data):
        if not data.startswith(b"ply"):
            raise MeshFileError(f"{self.path}: not a PLY file (no 'ply' line)")
        end = data.find(b"end_header")
        if end < 0:
            raise MeshFileError(f"{self.path}: a PLY header without end_header")
        eol = data.find(b"\n", end)
        if eol < 0:
            raise MeshFileError(f"{self.path}: a PLY header without end_header")
        self.eol = b"\r\n" if data[eol - 1:eol] == b"\r" else b"\n"
        self.header = data[:eol + 1].splitlines()
        self.body = data[eol + 1:]
        self.elements, self.endian, current = [], "missing", None
        for k, raw in enumerate(self.header):
            words = raw.decode("latin-1").split()
            if not words:
                continue
            if words[0] == "format":
                if len(words) < 2 or words[1] not in _FORMATS:
                    raise MeshFileError(f"{self.path}: unknown PLY format line {raw!r}")
                self.endian = _FORMATS[words[1]]
            elif words[0] == "element":
                try:
                    current = _Element(words[1], int(words[2]))
                except (IndexError, ValueError):
                    raise MeshFileError(f"{self.path}: bad PLY element line {raw!r}") from None
                current.lines.append(k)
                self.elements.append(current)
            elif words[0] == "property":
                if current is None:
                    raise MeshFileError(f"{self.path}: a PLY property before any element")
                try:
                    if words[1] == "list":
                        prop = (words[4], _TYPES[words[3]], _TYPES[words[2]])
                    else:
                        prop = (words[2], _TYPES[words[1]], None)
                except (IndexError, KeyError):
                    raise MeshFileError(f"{self.path}: bad PLY property line {raw!r}") from None
                current.props.append(prop)
                current.lines.append(k)
        if self.endian == "missing":
            raise MeshFileError(f"{self.path}: a PLY header without a format line")

    def _element(self, name):
        for e in self.elements:
            if e.name == name:
                return e
        raise MeshFileError(f"{self.path}: no '{name}' element")

    def _parse_binary(self):
        offset = 0
        for e in self.elements:
            start = offset
            if all(p[2] is None for p in e.props):
                dtype = np.dtype([(p[0], self.endian + p[1]) for p in e.props])
                if start + dtype.itemsize * e.count > len(self.body):
                    raise MeshFileError(f"{self.path}: the file ends inside element "
                                        f"'{e.name}' (truncated?)")
                e.table = np.frombuffer(self.body, dtype, e.count, start)
                offset = start + dtype.itemsize * e.count
            else:
                offset = self._list_rows(e, start)
            e.span = (start, offset)

    def _list_rows(self, e, start):
        """The end of an element with list properties; the polygons of a face
        element (``e.polygons``: sizes and corners)."""
        index_name = self._index_property(e)
        fixed = self._fixed_rows(e, start)
        if fixed is not None:
            table, offset = fixed
            if index_name is not None:
                corners = table[index_name].astype(np.int64)
                e.polygons = (np.full(e.count, corners.shape[1], dtype=np.int64),
                              corners.reshape(-1))
            return offset
        # rows of different lengths (polygons of several sizes): one at a time
        body, end = self.body, self.endian
        codes = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I",
                 "f4": "f", "f8": "d"}
        sizes, corners = [], []
        offset = start
        try:
            for _ in range(e.count):
                for name, typ, count_type in e.props:
                    width = np.dtype(typ).itemsize
                    if count_type is None:
                        offset += width
                        continue
                    (n,) = struct.unpack_from(end + codes[count_type], body, offset)
                    offset += np.dtype(count_type).itemsize
                    if name == index_name:
                        sizes.append(n)
                        corners.append(np.frombuffer(body, end + typ, n, offset))
                    offset += n * width
        except (struct.error, ValueError):
            raise MeshFileError(f"{self.path}: the file ends inside element '{e.name}' "
                                "(truncated?)") from None
        if offset > len(body):
            raise MeshFileError(f"{self.path}: the file ends inside element '{e.name}' "
                                "(truncated?)")
        if index_name is not None:
            e.polygons = (np.array(sizes, dtype=np.int64),
                          np.concatenate(corners).astype(np.int64) if corners
                          else np.zeros(0, np.int64))
        return offset

    def _fixed_rows(self, e, start):
        """The element as a structured array when every row's lists have the
        lengths of the first row's (triangles only, say), and its end; else None."""
        body, end = self.body, self.endian
        fields, offset = [], start
        try:
            for name, typ, count_type in e.props:
                if count_type is None:
                    fields.append((name, end + typ))
                    offset += np.dtype(typ).itemsize
                else:
                    n = int(np.frombuffer(body, end + count_type, 1, offset)[0])
                    fields += [(name + "\0count", end + count_type), (name, end + typ, (n,))]
                    offset += np.dtype(count_type).itemsize + n * np.dtype(typ).itemsize
        except ValueError:
            return None
        dtype = np.dtype(fields)
        if e.count == 0 or start + dtype.itemsize * e.count > len(body):
            return None
        table = np.frombuffer(body, dtype, e.count, start)
        for name, _, count_type in e.props:
            if count_type is not None and \
                    not (table[name + "\0count"] == dtype[name].shape[0]).all():
                return None
        return table, start + dtype.itemsize * e.count

    @staticmethod
    def _index_property(e):
        if e.name != "face":
            return None
        for name, _, count_type in e.props:
            if count_type is not None and name in ("vertex_indices", "vertex_index"):
                return name
        return None

    def _parse_ascii(self):
        lines = self.body.splitlines()
        k = 0
        for e in self.elements:
            rows = []
            while len(rows) < e.count:
                if k >= len(lines):
                    raise MeshFileError(f"{self.path}: the file ends inside element "
                                        f"'{e.name}' (truncated?)")
                if lines[k].strip():
                    rows.append(k)
                k += 1
            e.rows = rows
            index_name = self._index_property(e)
            if all(p[2] is None for p in e.props):
                try:
                    flat = np.array(b" ".join(lines[r] for r in rows).split(), dtype=np.float64)
                    e.values = flat.reshape(e.count, len(e.props))
                except ValueError:
                    raise MeshFileError(f"{self.path}: element '{e.name}' has rows that are "
                                        "not one line of one number per property") from None
            elif index_name is not None:
                position = [p[0] for p in e.props].index(index_name)
                sizes, polys = [], []
                for r in rows:
                    words = lines[r].split()
                    at = 0
                    try:
                        for name, _, count_type in e.props[:position]:
                            at += 1 + (int(words[at]) if count_type else 0)
                        n = int(words[at])
                        polys.append(np.array([int(w) for w in words[at + 1:at + 1 + n]],
                                              dtype=np.int64))
                    except (IndexError, ValueError):
                        raise MeshFileError(f"{self.path}: a bad face line {lines[r]!r}") \
                            from None
                    if len(polys[-1]) != n:
                        raise MeshFileError(f"{self.path}: a bad face line {lines[r]!r}")
                    sizes.append(n)
                e.polygons = (np.array(sizes, dtype=np.int64),
                              np.concatenate(polys) if polys else np.zeros(0, np.int64))
        self.lines = lines

    def _column(self, e, name):
        names = [p[0] for p in e.props]
        if e.table is not None:
            with np.errstate(invalid="ignore"):  # NaN payloads: checked later
                return e.table[name].astype(np.float64)
        if self.endian is None and hasattr(e, "values"):
            return e.values[:, names.index(name)]
        raise MeshFileError(f"{self.path}: a vertex element with list properties is not "
                            "supported")

    def _faces(self, vertex_count):
        try:
            e = self._element("face")
        except MeshFileError:
            raise MeshFileError(f"{self.path} holds no faces (a point cloud has no AO)") \
                from None
        index_name = self._index_property(e)
        if index_name is None:
            raise MeshFileError(f"{self.path}: the face element has no vertex_indices list")
        sizes, corners = e.polygons
        if len(corners) and (corners.min() < 0 or corners.max() >= vertex_count):
            raise MeshFileError(f"{self.path}: faces index vertices outside "
                                f"0..{vertex_count - 1}")
        return fan(np.cumsum(sizes) - sizes, sizes, corners)

    def read_values(self, names):
        """The vertex property or properties ``names`` as one (V, k) array, or None."""
        vertex = self._element("vertex")
        have = {p[0] for p in vertex.props}
        if not set(names) <= have:
            return None
        return np.column_stack([self._column(vertex, n) for n in names])

    # -- writing ---------------------------------------------------------------

    def write(self, path, ao, *, colors="auto", bent_normals=None):
        """Write the file to ``path`` (``.ply``) with ``ao`` added (see the
        module's notes). Returns ``{"colored": 1 or 0}``."""
        path = os.fspath(path)
        if os.path.splitext(path)[1].lower() != ".ply":
            raise MeshFileError(f"a PLY asset is written to .ply, not {path!r}")
        colors = check_colors(colors)
        (ao,) = check_values(ao, self.parts)
        bent = None if bent_normals is None else \
            check_values(bent_normals, self.parts, "bent_normals")[0]
        vertex = self._element("vertex")
        names = [p[0] for p in vertex.props]
        textured = any(line.decode("latin-1").split()[1:2] == ["TextureFile"]
                       for line in self.header if line.startswith(b"comment"))
        had_colors = {"red", "green", "blue"} <= set(names)
        write_colors = colors is True or (colors == "auto" and not had_colors and not textured)
        new = [(n, "f4", ao) for n in _AO_PROPS]
        if bent is not None:
            new += [(n, "f4", bent[:, k]) for k, n in enumerate(_BENT_PROPS)]
        if write_colors:
            g = grey(ao)
            new += [(n, "u1", g[:, k]) for k, n in enumerate(_COLOR_PROPS)]
        replaced = {n for n, _, _ in new}
        keep = [k for k, p in enumerate(vertex.props) if p[0] not in replaced]
        header = self._header(vertex, keep, new, os.path.dirname(os.path.abspath(path)))
        if self.endian is None:
            body = self._ascii_body(vertex, keep, new)
        else:
            body = self._binary_body(vertex, keep, new)
        write_bytes(path, self.eol.join(header) + self.eol + body)
        return {"colored": int(write_colors)}

    def _header(self, vertex, keep, new, out_folder):
        dropped = {vertex.lines[1 + k] for k in range(len(vertex.props)) if k not in keep}
        last = max(k for k in vertex.lines if k not in dropped)  # the new go after it
        out = []
        for k, line in enumerate(self.header):
            if k in dropped:
                continue
            words = line.decode("latin-1").split(None, 2)
            if words[:2] == ["comment", "TextureFile"] and len(words) == 3:
                name = words[2].strip()
                moved = carried(name, self.folder, out_folder)  # copied beside the output
                if moved != name:
                    line = f"comment TextureFile {moved}".encode("latin-1")
            out.append(line)
            if k == last:
                kind = {"f4": "float", "u1": "uchar"}
                out += [f"property {kind[t]} {n}".encode("ascii") for n, t, _ in new]
        return out

    def _binary_body(self, vertex, keep, new):
        start, end = vertex.span
        if vertex.table is None:
            raise MeshFileError(f"{self.path}: a vertex element with list properties is not "
                                "supported")
        old = vertex.table
        dtype = np.dtype([(old.dtype.names[k], old.dtype[k]) for k in keep]
                         + [(n, self.endian + t) for n, t, _ in new])
        table = np.empty(vertex.count, dtype)
        for k in keep:
            table[old.dtype.names[k]] = old[old.dtype.names[k]]  # the same type: the same bits
        for n, _, values in new:
            table[n] = values
        return self.body[:start] + table.tobytes() + self.body[end:]

    def _ascii_body(self, vertex, keep, new):
        lines = list(self.lines)
        columns = [float_text(v) if t == "f4" else [str(int(x)) for x in v]
                   for _, t, v in new]
        for i, r in enumerate(vertex.rows):
            words = lines[r].split()
            if len(words) != len(vertex.props):
                raise MeshFileError(f"{self.path}: a vertex line with {len(words)} values for "
                                    f"{len(vertex.props)} properties")
            lines[r] = b" ".join([words[k] for k in keep]
                                 + [c[i].encode("ascii") for c in columns])
        text = self.eol.join(lines)
        return text + self.eol if self.body.endswith((b"\n", b"\r")) else text
