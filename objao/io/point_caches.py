"""Point caches: PC2 (Blender, 3ds Max) and MDD (LightWave) vertex animation.

Both are headers and float32 positions; the readers check that the sizes the
header states are the file's, and that every coordinate is finite.
"""
import os

import numpy as np

from ..assets.common import atomic_write as _atomic_write
from ..errors import InvalidMeshError, MeshFileError
from .formats import FramesFormat, register_frames_format

__all__ = ["read_pc2", "write_pc2", "read_mdd", "write_mdd", "check_frames"]


def check_frames(frames, name="frames"):
    """An (F, V, 3) float64 array of finite positions, or InvalidMeshError."""
    arr = np.asarray(frames, dtype=np.float64)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InvalidMeshError(f"{name} must have shape (F, V, 3), got {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidMeshError(f"{name} are empty: {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidMeshError(f"{name} hold NaN or inf coordinates")
    return arr


_PC2_MAGIC = b"POINTCACHE2\0"


def write_pc2(path, frames, start=0.0, sample_rate=1.0):
    """Write an ``(F, V, 3)`` array as a PC2 point cache (little-endian float32)."""
    frames = check_frames(frames)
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
    frames = check_frames(frames)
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


register_frames_format(FramesFormat(".pc2", "a PC2 point cache", read_pc2, write_pc2,
                                    time_samples=True))
register_frames_format(FramesFormat(".mdd", "an MDD point cache", read_mdd, write_mdd,
                                    time_samples=True))
