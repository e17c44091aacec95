"""What the asset formats share: the parts an asset is baked as, atomic
writes, and the choices of what to write (colours) checked once."""
import os
import tempfile

import numpy as np

from ..errors import InvalidMeshError, InvalidOptionError, MeshFileError

COLOR_CHOICES = ("auto", True, False)


def atomic_write(path, write):
    """Call ``write(tmp)`` for a temporary file beside ``path``, then rename it
    into place: a failure never leaves a half-written ``path``."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"output folder does not exist: {folder}")
    suffix = os.path.splitext(path)[1]
    fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(path), suffix=suffix, dir=folder)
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


def temporary_prefix(path):
    """How the temporary files of writes to ``path`` begin: hidden, and named
    after their target, so that what a killed process left can be found."""
    return f".objao-{os.path.basename(path)}."


def write_bytes(path, data):
    """``data`` written to ``path`` atomically."""
    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(data)
    atomic_write(path, write)


def read_bytes(path):
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"mesh file not found: {path}")
    if os.path.isdir(path):
        raise MeshFileError(f"{path} is a directory, not a mesh file")
    with open(path, "rb") as fh:
        return fh.read()


def check_colors(colors):
    """``"auto"``, ``True`` or ``False`` (what to do with colour attributes)."""
    if isinstance(colors, (bool, np.bool_)):
        return bool(colors)
    if colors == "auto":
        return "auto"
    raise InvalidOptionError(f"colors must be 'auto', True or False, got {colors!r}")


def float_text(values):
    """Decimal text of float32 values that reads back to the same float32
    (nine significant digits always do)."""
    return [f"{x:.9g}" for x in np.asarray(values, dtype=np.float32).astype(np.float64)]


def carried(resource, source_dir, target_dir):
    """A file that an asset refers to (``resource``, relative to the input's
    folder), copied beside an output written to another folder, so that the
    output is whole where it is; the path to refer to it by from there.

    It keeps its relative path (``textures/a.png``) unless that leaves the
    input's folder (``../a.png``: then its name alone). A file already there
    with the same bytes is left; one with other bytes is not overwritten
    (:class:`MeshFileError`). Absolute paths, and files that are missing (the
    input was incomplete already), are left as the input has them.
    """
    if os.path.isabs(resource) or os.path.realpath(source_dir) == os.path.realpath(target_dir):
        return resource
    source = os.path.normpath(os.path.join(source_dir, resource))
    if not os.path.isfile(source):
        return resource
    relative = os.path.normpath(resource)
    if relative.startswith(".."):
        relative = os.path.basename(relative)
    target = os.path.join(target_dir, relative)
    with open(source, "rb") as fh:
        data = fh.read()
    if os.path.exists(target):
        with open(target, "rb") as fh:
            if fh.read() != data:
                raise MeshFileError(f"{target} exists and is not {source}, which the output "
                                    "refers to: it is not overwritten")
    else:
        os.makedirs(os.path.dirname(target), exist_ok=True)
        write_bytes(target, data)
    return relative.replace(os.sep, "/")


class Part:
    """One set of receivers of an asset: the vertices of one mesh (for glTF:
    one POSITION accessor of one node instance) in the asset's world space.

    Attributes
    ----------
    name : str
    vertices : (V, 3) float64
        World positions, in the file's vertex order.
    faces : (F, 3) int64
        Triangles (polygons and strips as fans and triangles), wound so that
        their right-hand normal is the front (glTF's mirrored nodes flipped).
    normals : (V, 3) float64 or None
        The file's own normals in world space, unit length; NaN rows where the
        file gives none or a zero one.
    """

    def __init__(self, name, vertices, faces, normals=None):
        self.name = name
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(self.faces) and (self.faces.min() < 0 or self.faces.max() >= len(self.vertices)):
            raise MeshFileError(f"{name}: faces index vertices outside 0..{len(self.vertices) - 1}")
        self.normals = None if normals is None else unit_or_nan(normals)

    def __repr__(self):
        return f"Part({self.name!r}, {len(self.vertices)} vertices, {len(self.faces)} triangles)"


def unit_or_nan(normals):
    n = np.asarray(normals, dtype=np.float64)
    length = np.linalg.norm(n, axis=1)
    good = np.isfinite(length) & (length > 1e-12)
    out = np.full_like(n, np.nan)
    out[good] = n[good] / length[good, None]
    return out


def fan(polygon_starts, polygon_sizes, corners):
    """Triangles of polygons given as runs of ``corners`` (fans from each
    polygon's first corner), in polygon order."""
    starts = np.asarray(polygon_starts, dtype=np.int64)
    sizes = np.asarray(polygon_sizes, dtype=np.int64)
    corners = np.asarray(corners, dtype=np.int64)
    keep = sizes >= 3
    starts, sizes = starts[keep], sizes[keep]
    per = sizes - 2
    first = np.repeat(starts, per)
    k = np.arange(per.sum()) - np.repeat(np.cumsum(per) - per, per)
    return np.column_stack([corners[first], corners[first + 1 + k], corners[first + 2 + k]])


def check_values(ao, parts, name="ao"):
    """Per-part float32 arrays from a list (one per part) or one joined array."""
    sizes = [len(p.vertices) for p in parts]
    if isinstance(ao, np.ndarray) or not isinstance(ao, (list, tuple)):
        arr = np.asarray(ao)
        if arr.shape[:1] != (sum(sizes),):
            raise InvalidMeshError(f"{name} must have {sum(sizes)} rows (the asset's vertices), "
                                   f"got {arr.shape}")
        ao = np.split(arr, np.cumsum(sizes)[:-1])
    if len(ao) != len(parts):
        raise InvalidMeshError(f"{name}: {len(ao)} arrays for {len(parts)} parts")
    out = []
    for a, n in zip(ao, sizes):
        a = np.asarray(a, dtype=np.float32)
        if a.shape[:1] != (n,):
            raise InvalidMeshError(f"{name} for a part of {n} vertices has shape {a.shape}")
        if not np.isfinite(a).all():
            raise InvalidMeshError(f"{name} holds NaN or inf values")
        out.append(a)
    return out


def grey(ao):
    """AO in [0, 1] as RGBA uint8 grey."""
    g = np.round(np.clip(np.asarray(ao, dtype=np.float64), 0, 1) * 255).astype(np.uint8)
    return np.column_stack([g, g, g, np.full_like(g, 255)])
