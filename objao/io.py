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

__all__ = ["load_mesh", "save_ao", "read_ao", "AO_FORMATS", "ao_to_grey", "bundled_file",
           "read_pc2", "write_pc2", "read_mdd", "write_mdd", "load_frames", "save_frames_ao"]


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


# ---------------------------------------------------------------------------
# Vertex animation: point caches and frame sequences
# ---------------------------------------------------------------------------

_PC2_MAGIC = b"POINTCACHE2\0"


def _check_frames(frames, name="frames"):
    arr = np.asarray(frames, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InvalidMeshError(f"{name} must have shape (F, V, 3), got {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidMeshError(f"{name} are empty: {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidMeshError(f"{name} hold NaN or inf coordinates")
    return arr


def write_pc2(path, frames, start=0.0, sample_rate=1.0):
    """Write an ``(F, V, 3)`` array as a PC2 point cache (little-endian float32)."""
    frames = _check_frames(frames)
    f, v, _ = frames.shape
    header = _PC2_MAGIC + np.array([1, v], "<i4").tobytes() + \
        np.array([start, sample_rate], "<f4").tobytes() + np.array([f], "<i4").tobytes()

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(header)
            fh.write(frames.astype("<f4").tobytes())
    _atomic_write(path, write)


def read_pc2(path):
    """Read a PC2 point cache as ``(F, V, 3)`` float64.

    Raises
    ------
    MeshFileError
        When the magic, the version or the sizes that the header states do
        not match the file.
    """
    data = _read_bytes(path)
    if len(data) < 32 or data[:12] != _PC2_MAGIC:
        raise MeshFileError(f"{path}: not a PC2 point cache (no POINTCACHE2 header)")
    version, points = np.frombuffer(data[12:20], "<i4")
    samples = int(np.frombuffer(data[28:32], "<i4")[0])
    if version != 1:
        raise MeshFileError(f"{path}: PC2 version {version} is not supported (only 1)")
    if points <= 0 or samples <= 0:
        raise MeshFileError(f"{path}: PC2 header states {points} points and {samples} samples")
    expected = 32 + 12 * int(points) * samples
    if len(data) != expected:
        raise MeshFileError(
            f"{path}: PC2 header states {samples} frames of {points} points ({expected} bytes) "
            f"but the file has {len(data)} bytes")
    return _finite_frames(np.frombuffer(data[32:], "<f4").reshape(samples, points, 3), path)


def write_mdd(path, frames, fps=24.0):
    """Write an ``(F, V, 3)`` array as an MDD point cache (big-endian)."""
    frames = _check_frames(frames)
    f, v, _ = frames.shape
    times = np.arange(f, dtype=np.float64) / fps

    def write(tmp):
        with open(tmp, "wb") as fh:
            fh.write(np.array([f, v], ">i4").tobytes())
            fh.write(times.astype(">f4").tobytes())
            fh.write(frames.astype(">f4").tobytes())
    _atomic_write(path, write)


def read_mdd(path):
    """Read an MDD point cache as ``(F, V, 3)`` float64 (checks the stated sizes)."""
    data = _read_bytes(path)
    if len(data) < 8:
        raise MeshFileError(f"{path}: too short for an MDD header")
    frames, points = (int(x) for x in np.frombuffer(data[:8], ">i4"))
    if frames <= 0 or points <= 0:
        raise MeshFileError(f"{path}: MDD header states {frames} frames of {points} points")
    expected = 8 + 4 * frames + 12 * frames * points
    if len(data) != expected:
        raise MeshFileError(
            f"{path}: MDD header states {frames} frames of {points} points ({expected} bytes) "
            f"but the file has {len(data)} bytes")
    body = np.frombuffer(data[8 + 4 * frames:], ">f4").reshape(frames, points, 3)
    return _finite_frames(body, path)


def _read_bytes(path):
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"file not found: {path}")
    with open(path, "rb") as fh:
        return fh.read()


def _finite_frames(frames, path):
    out = frames.astype(np.float64)
    if not np.isfinite(out).all():
        raise MeshFileError(f"{path}: frames hold NaN or inf coordinates")
    return out


def load_frames(source, vertex_count=None):
    """Frames of vertex positions, ``(F, V, 3)`` float64, from a file or a sequence.

    Parameters
    ----------
    source : str, os.PathLike or list of paths
        ``.npz`` (an array ``frames`` or ``vertices`` of shape (F, V, 3), or
        the only array in it), ``.pc2``, ``.mdd``, ``.npy``, or mesh files of
        one topology: a list, or a glob pattern such as ``"anim/frame_*.obj"``
        (sorted by the numbers in the names).
    vertex_count : int, optional
        When given, every frame must have this many vertices.
    """
    import glob
    import re

    if isinstance(source, (list, tuple)):
        paths = [os.fspath(p) for p in source]
    else:
        source = os.fspath(source)
        paths = None
        if any(c in source for c in "*?["):
            paths = glob.glob(source)
            if not paths:
                raise FileNotFoundError(f"no files match {source}")
    if paths is not None:
        def key(p):
            nums = re.findall(r"\d+", os.path.basename(p))
            return (int(nums[-1]) if nums else -1, p)
        paths = sorted(paths, key=key)
        frames = []
        faces = None
        for p in paths:
            m = load_mesh(p)
            if faces is not None and (m.faces.shape != faces.shape or (m.faces != faces).any()):
                raise MeshFileError(f"{p}: its faces differ from the first frame's")
            faces = m.faces
            frames.append(np.asarray(m.vertices))
        sizes = {len(f) for f in frames}
        if len(sizes) > 1:
            raise MeshFileError(f"frames of {source!r} have different vertex counts {sorted(sizes)}")
        out = np.stack(frames)
    else:
        ext = os.path.splitext(source)[1].lower()
        if ext == ".pc2":
            out = read_pc2(source)
        elif ext == ".mdd":
            out = read_mdd(source)
        elif ext in (".npz", ".npy"):
            if not os.path.exists(source):
                raise FileNotFoundError(f"file not found: {source}")
            try:
                # an .npz is read lazily: decompress inside the try, where its
                # broken members (bad CRC, truncation, encryption) are caught
                if ext == ".npy":
                    out = np.load(source, allow_pickle=False)
                else:
                    with np.load(source, allow_pickle=False) as loaded:
                        keys = [k for k in ("frames", "vertices") if k in loaded.files]
                        if keys:
                            out = loaded[keys[0]]
                        elif len(loaded.files) == 1:
                            out = loaded[loaded.files[0]]
                        else:
                            raise MeshFileError(
                                f"{source}: no 'frames' array among {sorted(loaded.files)}")
            except MeshFileError:
                raise
            except Exception as exc:
                raise MeshFileError(f"could not read {source}: {type(exc).__name__}: {exc}") \
                    from None
        try:
            out = _check_frames(out)
        except InvalidMeshError as exc:
            raise MeshFileError(f"{source}: {exc}") from None
    if vertex_count is not None and out.shape[1] != vertex_count:
        raise InvalidMeshError(
            f"frames have {out.shape[1]} vertices but the mesh has {vertex_count}")
    return out


def save_frames_ao(path, ao, frame_index=None):
    """Per-frame AO ``(F, V)`` as an ``.npz`` with arrays ``ao`` and ``frame``."""
    ao = np.asarray(ao, dtype=np.float32)
    if ao.ndim != 2:
        raise InvalidMeshError(f"ao must have shape (F, V), got {ao.shape}")
    frame_index = np.arange(len(ao)) if frame_index is None else np.asarray(frame_index)

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, ao=ao, frame=frame_index)
    _atomic_write(path, write)
