"""Linear blend skinning: per-frame vertex positions from bone transforms.

``v_f[i] = sum_b weights[i, b] * (bone_matrices[b] @ [v_rest[i], 1])``

Needs nothing of objao's other stages.
"""
import numpy as np

from ._numba import jit_parallel, prange
from .errors import InvalidMeshError

__all__ = ["skin", "validate_skin_weights", "validate_bone_matrices"]


@jit_parallel
def _skin_kernel(rest, weights, bones, out):
    n_bones = weights.shape[1]
    for i in prange(rest.shape[0]):
        x, y, z = rest[i, 0], rest[i, 1], rest[i, 2]
        ox = 0.0
        oy = 0.0
        oz = 0.0
        for b in range(n_bones):
            w = weights[i, b]
            if w == 0.0:
                continue
            ox += w * (bones[b, 0, 0] * x + bones[b, 0, 1] * y + bones[b, 0, 2] * z + bones[b, 0, 3])
            oy += w * (bones[b, 1, 0] * x + bones[b, 1, 1] * y + bones[b, 1, 2] * z + bones[b, 1, 3])
            oz += w * (bones[b, 2, 0] * x + bones[b, 2, 1] * y + bones[b, 2, 2] * z + bones[b, 2, 3])
        out[i, 0] = ox
        out[i, 1] = oy
        out[i, 2] = oz


def _check_array(x, name, ndim):
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidMeshError(f"{name} must be a numeric array") from None
    if arr.ndim != ndim:
        raise InvalidMeshError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidMeshError(f"{name} contain NaN or inf")
    return np.ascontiguousarray(arr)


def validate_skin_weights(weights, vertex_count):
    """Skinning weights as a float64 ``(V, B)`` array of one row per vertex."""
    w = _check_array(weights, "weights", 2)
    if w.shape[0] != vertex_count:
        raise InvalidMeshError(
            f"weights must have one row per vertex: got {w.shape[0]} rows for {vertex_count} "
            "vertices")
    return w


def validate_bone_matrices(bone_matrices, bone_count):
    """One frame's bone transforms as a float64 ``(B, 3, 4)`` array."""
    bones = _check_array(bone_matrices, "bone_matrices", 3)
    if bones.shape[1:] not in ((3, 4), (4, 4)):
        raise InvalidMeshError(
            f"bone_matrices must have shape (B, 3, 4) or (B, 4, 4), got {bones.shape}")
    if bones.shape[0] != bone_count:
        raise InvalidMeshError(
            f"weights name {bone_count} bones but bone_matrices holds {bones.shape[0]}")
    return np.ascontiguousarray(bones[:, :3, :])


def skin(rest_vertices, weights, bone_matrices, out=None):
    """Linear blend skinning of one frame.

    Parameters
    ----------
    rest_vertices : (V, 3) float
    weights : (V, B) float
        Bone weights per vertex (normally each row sums to 1; not enforced,
        since some rigs rely on unnormalised weights).
    bone_matrices : (B, 3, 4) or (B, 4, 4) float
        This frame's bone transforms (rest space to posed space).
    out : (V, 3) float64, optional
        Array to write into.

    Returns
    -------
    (V, 3) float64
        Posed positions, in the rest vertices' order.
    """
    rest = _check_array(rest_vertices, "rest_vertices", 2)
    if rest.shape[1] != 3:
        raise InvalidMeshError(f"rest_vertices must have shape (V, 3), got {rest.shape}")
    w = validate_skin_weights(weights, rest.shape[0])
    bones = validate_bone_matrices(bone_matrices, w.shape[1])
    if out is None:
        out = np.empty_like(rest)
    _skin_kernel(rest, w, bones, out)
    return out
