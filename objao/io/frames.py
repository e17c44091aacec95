"""Animations: frames of vertex positions in, per-frame AO out (``.npz``).

:func:`load_frames` reads positions from any registered frame format
(:mod:`objao.io.formats`: point caches, ``.npz``/``.npy`` arrays) or from a
sequence of mesh files of one topology; :func:`save_frames_ao` writes the
per-frame AO as an ``.npz``. USD, which also holds the positions, is in
:mod:`objao.io.usd`.
"""
import glob
import os
import re

import numpy as np

from ..assets.common import atomic_write as _atomic_write
from ..errors import InvalidMeshError, MeshFileError
from .formats import (AnimationFormat, FramesFormat, frames_format, frames_formats, one_of,
                      register_animation_format, register_frames_format)
from .meshes import load_mesh
from .point_caches import check_frames

__all__ = ["load_frames", "save_frames_ao", "read_frames_ao"]


def _read_array_frames(path):
    """The (F, V, 3) array of an ``.npy``, or of an ``.npz`` (its ``frames`` or
    ``vertices`` array, or the only one in it)."""
    if not os.path.exists(path):
        raise FileNotFoundError(f"file not found: {path}")
    try:
        # an .npz is read lazily: decompress inside the try, where its
        # broken members (bad CRC, truncation, encryption) are caught
        if path.lower().endswith(".npy"):
            return np.load(path, allow_pickle=False)
        with np.load(path, allow_pickle=False) as loaded:
            keys = [k for k in ("frames", "vertices") if k in loaded.files]
            if keys:
                return loaded[keys[0]]
            if len(loaded.files) == 1:
                return loaded[loaded.files[0]]
            raise MeshFileError(f"{path}: no 'frames' array among {sorted(loaded.files)}")
    except MeshFileError:
        raise
    except Exception as exc:
        raise MeshFileError(f"could not read {path}: {type(exc).__name__}: {exc}") from None


def _frames_of_meshes(paths, source):
    def key(p):
        nums = re.findall(r"\d+", os.path.basename(p))
        return (int(nums[-1]) if nums else -1, p)
    frames = []
    faces = None
    for p in sorted(paths, key=key):
        m = load_mesh(p)
        if faces is not None and (m.faces.shape != faces.shape or (m.faces != faces).any()):
            raise MeshFileError(f"{p}: its faces differ from the first frame's")
        faces = m.faces
        frames.append(np.asarray(m.vertices))
    sizes = {len(f) for f in frames}
    if len(sizes) > 1:
        raise MeshFileError(f"frames of {source!r} have different vertex counts {sorted(sizes)}")
    return np.stack(frames)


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

    Raises
    ------
    FileNotFoundError
        A missing file, or a pattern that matches none.
    objao.errors.MeshFileError
        A file that is not one of these formats, or cannot be read as one.
    objao.errors.InvalidMeshError
        Frames with another vertex count than ``vertex_count``.
    """
    if isinstance(source, (list, tuple)):
        out = _frames_of_meshes([os.fspath(p) for p in source], source)
    else:
        source = os.fspath(source)
        if any(c in source for c in "*?["):
            paths = glob.glob(source)
            if not paths:
                raise FileNotFoundError(f"no files match {source}")
            out = _frames_of_meshes(paths, source)
        else:
            fmt = frames_format(source)
            if fmt is None:
                raise MeshFileError(
                    f"cannot read frames from {source}: use a {one_of(frames_formats())} file, "
                    "or a list or quoted pattern of mesh files")
            out = fmt.read(source)
            try:
                out = check_frames(out)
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


def read_frames_ao(path):
    """What :func:`save_frames_ao` wrote: a dict with ``ao`` (F, V) float32,
    ``frame`` (F,) and, when written, ``bent_normals`` (F, V, 3) float32."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "ao" not in data.files:
                raise MeshFileError(f"{path} has no 'ao' array")
            return {k: data[k] for k in ("ao", "frame", "bent_normals") if k in data.files}
    except MeshFileError:
        raise
    except Exception as exc:
        raise MeshFileError(f"could not read {path}: {type(exc).__name__}: {exc}") from None


def _write_npz(path, faces, frames, ao, fps, frame_index, bent_normals):
    save_frames_ao(path, ao, frame_index, bent_normals=bent_normals)


register_frames_format(FramesFormat(".npz", "an (F, V, 3) array 'frames'", _read_array_frames))
register_frames_format(FramesFormat(".npy", "an (F, V, 3) array", _read_array_frames))
register_animation_format(AnimationFormat(
    ".npz", "arrays ao (F, V) and frame", _write_npz, read_frames_ao, bent_normals=True))
