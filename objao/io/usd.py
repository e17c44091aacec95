"""USD: an animated mesh with per-vertex AO, time-sampled (needs usd-core).

One ``UsdGeom.Mesh`` whose points, extent and ``primvars:ao`` (and
``primvars:bentNormal``) carry one time sample per frame.
"""
import os

import numpy as np

from ..assets.common import atomic_write as _atomic_write
from ..errors import InvalidMeshError, MeshFileError
from .formats import AnimationFormat, register_animation_format
from .point_caches import check_frames

__all__ = ["USD_FORMATS", "write_usd_animation", "read_usd_animation"]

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
    frames = check_frames(frames)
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


def _write(path, faces, frames, ao, fps, frame_index, bent_normals):
    write_usd_animation(path, faces, frames, ao, fps=fps, frame_index=frame_index,
                        bent_normals=bent_normals)


for _ext in USD_FORMATS:
    register_animation_format(AnimationFormat(
        _ext, "time-sampled points and primvars:ao", _write, read_usd_animation,
        positions=True, time_samples=True, bent_normals=True,
        requires=("pxr", "USD output needs usd-core: pip install 'objao[usd]'")))
