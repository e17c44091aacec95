"""Meshes in, AO out: files read without merging or reordering vertices.

Writers are atomic: data goes to a temporary file beside the target, which is
renamed into place only when complete, so a failure never leaves a half-written
output file.
"""
import os

import numpy as np

from .assets import FAMILIES, asset_values
from .assets.common import atomic_write as _atomic_write
from .assets.common import grey as ao_to_grey
from .errors import InvalidMeshError, MeshFileError
from .geometry import as_vertices_faces

__all__ = ["load_mesh", "save_ao", "read_ao", "read_bent_normals", "AO_FORMATS", "ao_to_grey", "bundled_file",
           "read_pc2", "write_pc2", "read_mdd", "write_mdd", "load_frames", "save_frames_ao", "USD_FORMATS", "write_usd_animation",
           "read_usd_animation"]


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
        from .assets import read_asset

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


def save_ao(path, mesh, ao, faces=None, *, colors=True, bent_normals=None):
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
    bent_normals : (V, 3) array_like, optional
        Also write them: PLY float properties ``bent_x``, ``bent_y``, ``bent_z``;
        glTF a float ``_BENT_NORMAL`` VEC3 attribute (not for ``.npy``). Read
        back with :func:`read_bent_normals`.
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
    if bent_normals is not None:
        bent_normals = np.asarray(bent_normals, dtype=np.float32)
        if bent_normals.shape != (len(vertices), 3):
            raise InvalidMeshError(f"bent_normals must have shape ({len(vertices)}, 3), got "
                                   f"{bent_normals.shape}")
        if not np.isfinite(bent_normals).all():
            raise InvalidMeshError("bent_normals hold NaN or inf values")
        if ext == ".npy":
            raise MeshFileError(".npy holds the AO array alone: write bent normals to .ply "
                                "or .glb")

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
            if bent_normals is not None:
                for k, axis in enumerate("xyz"):
                    out.vertex_attributes[f"bent_{axis}"] = np.ascontiguousarray(
                        bent_normals[:, k])

            def write(tmp):
                out.export(tmp, file_type="ply", encoding="binary", include_attributes=True)
        else:
            out.vertex_attributes["_AO"] = ao
            if bent_normals is not None:
                out.vertex_attributes["_BENT_NORMAL"] = bent_normals

            def write(tmp):
                out.export(tmp, file_type="glb")
    _atomic_write(path, write)


def _vertex_attributes(path):
    import trimesh

    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"AO file not found: {path}")
    try:
        mesh = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:
        raise MeshFileError(f"could not read {path}: {type(exc).__name__}: {exc}") from None
    attrs = dict(getattr(mesh, "vertex_attributes", {}))
    raw = mesh.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    if raw is not None and raw.dtype.names:
        # trimesh keeps extra PLY vertex properties in the raw element table
        attrs.update({name: raw[name] for name in raw.dtype.names})
    return attrs


def read_ao(path):
    """Read per-vertex AO back from a file that :func:`save_ao` or
    :func:`objao.bake_file` wrote.

    ``.glb``/``.gltf``: the ``_AO`` attribute of each mesh of the default
    scene, joined in node order (as the bake joined them); ``.ply``: the
    ``ao`` (or ``quality``) vertex property; ``.obj``: the vertex colours'
    first channel; ``.npy``: the array.

    Returns
    -------
    (V,) float32
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"AO file not found: {path}")
    if os.path.splitext(path)[1].lower() == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:
            raise MeshFileError(f"could not read {path} as a .npy array: {exc}") from None
        return np.asarray(arr, dtype=np.float32)
    if FAMILIES.get(os.path.splitext(path)[1].lower()):
        ao = asset_values(path, "ao")
        if ao is None:
            raise MeshFileError(f"{path} has no AO vertex attribute ('ao', 'quality', '_AO' or "
                                "OBJ vertex colours)")
        return ao
    attrs = _vertex_attributes(path)
    for key in ("ao", "_AO", "quality"):
        if key in attrs:
            return np.asarray(attrs[key], dtype=np.float32).reshape(-1)
    raise MeshFileError(f"{path} has no AO vertex attribute ('ao', 'quality' or '_AO')")


def read_bent_normals(path):
    """Bent normals from a ``.ply`` or ``.glb`` that :func:`save_ao` wrote them to.

    Returns
    -------
    (V, 3) float32
    """
    path = os.fspath(path)
    if FAMILIES.get(os.path.splitext(path)[1].lower()):
        if not os.path.exists(path):
            raise FileNotFoundError(f"AO file not found: {path}")
        bent = asset_values(path, "bent")
        if bent is None:
            raise MeshFileError(f"{path} has no bent normals ('bent_x/y/z' or "
                                "'_BENT_NORMAL')")
        return bent
    attrs = _vertex_attributes(path)
    if all(f"bent_{a}" in attrs for a in "xyz"):
        return np.stack([np.asarray(attrs[f"bent_{a}"], dtype=np.float32).reshape(-1)
                         for a in "xyz"], axis=1)
    if "_BENT_NORMAL" in attrs:
        return np.asarray(attrs["_BENT_NORMAL"], dtype=np.float32).reshape(-1, 3)
    raise MeshFileError(f"{os.fspath(path)} has no bent normals ('bent_x/y/z' or "
                        "'_BENT_NORMAL')")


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
    # a corrupt cache's NaN payloads make numpy warn as it casts; the error below says it
    with np.errstate(invalid="ignore"):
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


def save_frames_ao(path, ao, frame_index=None, bent_normals=None):
    """Per-frame AO ``(F, V)`` as an ``.npz`` with arrays ``ao`` and ``frame``
    (and ``bent_normals``, ``(F, V, 3)``, when given)."""
    ao = np.asarray(ao, dtype=np.float32)
    if ao.ndim != 2:
        raise InvalidMeshError(f"ao must have shape (F, V), got {ao.shape}")
    frame_index = np.arange(len(ao)) if frame_index is None else np.asarray(frame_index)
    arrays = {"ao": ao, "frame": frame_index}
    if bent_normals is not None:
        bent_normals = np.asarray(bent_normals, dtype=np.float32)
        if bent_normals.shape != ao.shape + (3,):
            raise InvalidMeshError(f"bent_normals must have shape {ao.shape + (3,)}, got "
                                   f"{bent_normals.shape}")
        arrays["bent_normals"] = bent_normals

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    _atomic_write(path, write)


USD_FORMATS = (".usd", ".usda", ".usdc")


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, Vt
    except ImportError:
        raise ImportError("USD output needs the optional usd-core package: "
                          "pip install 'objao[usd]' (or pip install usd-core)") from None
    return Gf, Sdf, Usd, UsdGeom, Vt


def write_usd_animation(path, faces, frames, ao, *, fps=24.0, frame_index=None,
                        prim_path="/objao/mesh", bent_normals=None):
    """Write an animated mesh with per-vertex AO to USD.

    One ``UsdGeom.Mesh`` whose ``points`` and ``extent`` are time-sampled (one
    sample per frame, or a single default value for one frame), with
    ``primvars:ao`` (float, vertex interpolation) time-sampled beside them and,
    when given, ``primvars:bentNormal`` (float3, vertex). Needs usd-core (the
    ``usd`` extra).

    Parameters
    ----------
    path : str or os.PathLike
        ``.usda`` (text), ``.usdc`` or ``.usd`` (binary crate).
    faces : (F, 3) int array_like
    frames : (N, V, 3) array_like
        Vertex positions per frame, in the caller's vertex order.
    ao : (N, V) array_like
        AO per frame and vertex.
    fps : float
        ``timeCodesPerSecond`` of the stage.
    frame_index : (N,) int array_like, optional
        Time code of each frame (default ``0 .. N-1``).
    bent_normals : (N, V, 3) array_like, optional
    """
    path = os.fspath(path)
    if os.path.splitext(path)[1].lower() not in USD_FORMATS:
        raise InvalidMeshError(f"USD output {path!r} must end in one of {', '.join(USD_FORMATS)}")
    frames = _check_frames(frames)
    n, v = frames.shape[:2]
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or not np.issubdtype(faces.dtype, np.integer):
        raise InvalidMeshError(f"faces must be an (F, 3) integer array, got shape {faces.shape}")
    if len(faces) and (faces.min() < 0 or faces.max() >= v):
        raise InvalidMeshError(f"faces index vertices outside 0..{v - 1}")
    ao = np.asarray(ao, dtype=np.float32)
    if ao.shape != (n, v):
        raise InvalidMeshError(f"ao must have shape ({n}, {v}) to match the frames, got "
                               f"{ao.shape}")
    if not np.isfinite(ao).all():
        raise InvalidMeshError("ao holds NaN or inf values")
    if bent_normals is not None:
        bent_normals = np.asarray(bent_normals, dtype=np.float32)
        if bent_normals.shape != (n, v, 3):
            raise InvalidMeshError(f"bent_normals must have shape ({n}, {v}, 3), got "
                                   f"{bent_normals.shape}")
    times = np.arange(n) if frame_index is None else np.asarray(frame_index)
    if times.shape != (n,):
        raise InvalidMeshError(f"frame_index must have shape ({n},), got {times.shape}")
    if not (isinstance(fps, (int, float, np.floating)) and np.isfinite(fps) and fps > 0):
        raise InvalidMeshError(f"fps must be a positive number, got {fps!r}")
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr()

    def write(tmp):
        stage = Usd.Stage.CreateNew(tmp)
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        stage.SetTimeCodesPerSecond(float(fps))
        stage.SetStartTimeCode(float(times[0]))
        stage.SetEndTimeCode(float(times[-1]))
        root = UsdGeom.Xform.Define(stage, Sdf.Path(prim_path).GetParentPath())
        stage.SetDefaultPrim(root.GetPrim())
        mesh = UsdGeom.Mesh.Define(stage, prim_path)
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(
            np.full(len(faces), 3, dtype=np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(
            faces.astype(np.int32).reshape(-1)))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        points = mesh.CreatePointsAttr()
        extent = mesh.CreateExtentAttr()
        api = UsdGeom.PrimvarsAPI(mesh)
        ao_var = api.CreatePrimvar("ao", Sdf.ValueTypeNames.FloatArray,
                                   UsdGeom.Tokens.vertex)
        bent_var = None
        if bent_normals is not None:
            bent_var = api.CreatePrimvar("bentNormal", Sdf.ValueTypeNames.Normal3fArray,
                                         UsdGeom.Tokens.vertex)
        for k in range(n):
            # a single frame is a static mesh: default values, no time samples
            t = Usd.TimeCode.Default() if n == 1 else Usd.TimeCode(float(times[k]))
            p = frames[k].astype(np.float32)
            points.Set(Vt.Vec3fArray.FromNumpy(p), t)
            lo, hi = p.min(axis=0), p.max(axis=0)
            extent.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), t)
            ao_var.Set(Vt.FloatArray.FromNumpy(ao[k]), t)
            if bent_var is not None:
                bent_var.Set(Vt.Vec3fArray.FromNumpy(bent_normals[k]), t)
        stage.GetRootLayer().Save()

    _atomic_write(path, write)


def read_usd_animation(path, prim_path=None):
    """Read back what :func:`write_usd_animation` wrote (or any triangle
    ``UsdGeom.Mesh`` with ``primvars:ao``).

    Returns
    -------
    dict with ``faces`` (F, 3) int64, ``frames`` (N, V, 3) float32, ``ao`` (N, V)
    float32, ``time`` (N,) float64, ``fps`` float and, when present,
    ``bent_normals`` (N, V, 3) float32.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"USD file not found: {path}")
    Gf, Sdf, Usd, UsdGeom, Vt = _pxr()
    try:
        stage = Usd.Stage.Open(path)
    except Exception as exc:  # pxr raises its own Tf.ErrorException
        raise MeshFileError(f"could not open {path} as USD: {str(exc).strip()[:200]}") from None
    if stage is None:
        raise MeshFileError(f"could not open {path} as USD")
    if prim_path is None:
        meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
        if not meshes:
            raise MeshFileError(f"{path} holds no UsdGeom.Mesh")
        prim = meshes[0]
    else:
        prim = stage.GetPrimAtPath(prim_path)
        if not prim or not prim.IsA(UsdGeom.Mesh):
            raise MeshFileError(f"{path} has no mesh at {prim_path}")
    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    if counts.size and not (counts == 3).all():
        raise MeshFileError(f"{path}: the mesh at {prim.GetPath()} is not all triangles")
    faces = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    api = UsdGeom.PrimvarsAPI(mesh)
    ao_var = api.GetPrimvar("ao")
    if not ao_var:
        raise MeshFileError(f"{path}: the mesh at {prim.GetPath()} has no primvars:ao")
    bent_var = api.GetPrimvar("bentNormal")
    samples = mesh.GetPointsAttr().GetTimeSamples()
    times = [Usd.TimeCode(t) for t in samples] or [Usd.TimeCode.Default()]
    out = {
        "faces": faces,
        "frames": np.stack([np.asarray(mesh.GetPointsAttr().Get(t), dtype=np.float32)
                            for t in times]),
        "ao": np.stack([np.asarray(ao_var.Get(t), dtype=np.float32) for t in times]),
        "time": np.asarray(samples if samples else [0.0], dtype=np.float64),
        "fps": float(stage.GetTimeCodesPerSecond()),
    }
    if bent_var:
        out["bent_normals"] = np.stack([np.asarray(bent_var.Get(t), dtype=np.float32)
                                        for t in times])
    return out
