"""What every walk over receivers shares: visibility codes, the receiver's
tangent frame, saturation of the hemisphere cells, bent-normal moments, and the
blend across the opening threshold."""
import numpy as np

from .._numba import jit_serial
from ..kernels import cell_directions, disc_cell, orthonormal_basis

__all__ = ["VIS_SUM", "VIS_CELLS", "bent_normals", "HIDDEN_RADIUS"]

# Two ways to combine occluders (``visibility``):
#
# * VIS_SUM: the single-pass sum of form factors, clamped. Every layer that a
#   ray would cross counts, so stacked occluders darken too much.
# * VIS_CELLS: form factors are accumulated per cell of the receiver's
#   hemisphere and each cell saturates at its own share (see
#   :mod:`objao.kernels`), so occluders behind occluders add nothing.
VIS_SUM = 0
VIS_CELLS = 1


@jit_serial
def _frame(normals, tangents, r):
    """The receiver's tangent frame: its given tangent and normal x tangent."""
    nx, ny, nz = normals[r, 0], normals[r, 1], normals[r, 2]
    if tangents.shape[0] == 0:
        return orthonormal_basis(nx, ny, nz)
    tx, ty, tz = tangents[r, 0], tangents[r, 1], tangents[r, 2]
    return tx, ty, tz, ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx


@jit_serial
def _saturated(cov, row, capacity):
    total = 0.0
    for c in range(capacity.shape[0]):
        total += cov[row, c] if cov[row, c] < capacity[c] else capacity[c]
    return total


def _tangent_array(tangents):
    if tangents is None:
        return np.zeros((0, 3))
    return np.ascontiguousarray(tangents, dtype=np.float64)


def _bent_arguments(bent, n, visibility, rings, sectors):
    """The kernels' (directions, bent) pair: empty arrays when no bent normals are asked."""
    if bent is None:
        return np.zeros((0, 3)), np.zeros((0, 3))
    if visibility != VIS_CELLS:
        raise ValueError("bent normals come from the hemisphere cells: use VIS_CELLS")
    if bent.shape != (n, 3) or bent.dtype != np.float64 or not bent.flags.c_contiguous:
        raise ValueError(f"bent must be a C-contiguous ({n}, 3) float64 array")
    return cell_directions(rings, sectors), bent


def bent_normals(moments, normals, tangents=None):
    """Unit world-space bent normals from open moments in the cell frames.

    Where nothing is open (a zero moment) the normal itself is returned.
    ``tangents`` must be those the moments were computed with.
    """
    moments = np.asarray(moments, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    if tangents is None:
        frames = np.array([orthonormal_basis(*n) for n in normals]).reshape(-1, 6)
        t, b = frames[:, :3], frames[:, 3:]
    else:
        t = np.asarray(tangents, dtype=np.float64)
        b = np.cross(normals, t)
    world = moments[:, :1] * t + moments[:, 1:2] * b + moments[:, 2:3] * normals
    length = np.linalg.norm(world, axis=1)
    closed = ~(length > 1e-9)
    world[closed] = normals[closed]
    length[closed] = 1.0
    return world / length[:, None]


# a far-field element narrower than this (angular radius, in units of the
# Nusselt disc) whose centre cell is already full is hidden behind what filled it
HIDDEN_RADIUS = 0.4


@jit_serial
def _hidden(cov, row, capacity, dx, dy, dz, spread, tx, ty, tz, bx, by, bz, rings, sectors):
    """Whether a far-field element in unit direction d lies behind a full cell.

    Its spread deposit would otherwise leak cover into the neighbouring cells,
    which an occluder hidden behind a full cell cannot darken."""
    if spread >= HIDDEN_RADIUS:
        return False
    c = disc_cell(dx * tx + dy * ty + dz * tz, dx * bx + dy * by + dz * bz, rings, sectors)
    return cov[row, c] >= capacity[c]


def _cells_argument(cells_out, n, visibility, rings, sectors):
    if cells_out is None:
        return np.zeros((0, rings * sectors), dtype=np.float32)
    if visibility != VIS_CELLS:
        raise ValueError("cell coverage exists for VIS_CELLS only")
    if cells_out.shape != (n, rings * sectors) or cells_out.dtype != np.float32 or \
            not cells_out.flags.c_contiguous:
        raise ValueError(f"cells_out must be a C-contiguous ({n}, {rings * sectors}) float32 "
                         "array")
    return cells_out
