"""Per-receiver solvers: numba ``prange`` loops over receivers.

Each receiver's result is written into its own slot, so sums do not depend on
the number of threads or their schedule.
"""
import numpy as np

from ._numba import jit_parallel, prange
from .kernels import falloff_weight, triangle_form_factor

__all__ = ["exact_occlusion_sum"]


@jit_parallel
def _exact_sum_kernel(tri, points, normals, max_distance, falloff_mode, out):
    n_faces = tri.shape[0]
    for r in prange(points.shape[0]):
        px, py, pz = points[r, 0], points[r, 1], points[r, 2]
        nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
        local = np.empty((3, 3))
        poly = np.empty((4, 3))
        total = 0.0
        for f in range(n_faces):
            # cheap rejection: a triangle wholly below the tangent plane
            above = False
            for c in range(3):
                if ((tri[f, c, 0] - px) * nx + (tri[f, c, 1] - py) * ny
                        + (tri[f, c, 2] - pz) * nz) > 0.0:
                    above = True
            if not above:
                continue
            for c in range(3):
                local[c, 0] = tri[f, c, 0] - px
                local[c, 1] = tri[f, c, 1] - py
                local[c, 2] = tri[f, c, 2] - pz
            factor, dist = triangle_form_factor(local, nx, ny, nz, poly)
            if factor > 0.0:
                total += factor * falloff_weight(dist, max_distance, falloff_mode)
        out[r] = total


def exact_occlusion_sum(triangles, points, normals, max_distance=0.0, falloff_mode=0):
    """Sum of exact clipped form factors of all triangles at each receiver.

    Parameters
    ----------
    triangles : (F, 3, 3) float64
        Triangle corners in winding order.
    points, normals : (R, 3) float64
        Receiver positions and unit normals.
    max_distance : float
        Distance limit (used when ``falloff_mode`` is not 0).
    falloff_mode : int
        One of the ``FALLOFF_*`` codes of :mod:`objao.kernels`.

    Returns
    -------
    (R,) float64
        Unclamped occlusion (may exceed 1 where occluders overlap).
    """
    out = np.zeros(len(points), dtype=np.float64)
    if len(points) == 0:
        return out
    _exact_sum_kernel(np.ascontiguousarray(triangles, dtype=np.float64),
                      np.ascontiguousarray(points, dtype=np.float64),
                      np.ascontiguousarray(normals, dtype=np.float64),
                      float(max_distance), int(falloff_mode), out)
    return out
