"""The hemisphere cells' layout, as every deposit and walk takes it."""
import functools
import math
from collections import namedtuple

from .cells import cell_capacity, cell_directions
from .polygon_cells import _cell_sample_directions, _sector_shares, polygon_pieces

__all__ = ["CellLayout", "cell_layout", "RINGS", "SECTORS"]

RINGS = 4
SECTORS = 12


CellLayout = namedtuple("CellLayout", "rings sectors capacity directions smallest cell_size "
                                      "samples sector_share one_cell_polygon polygon_step "
                                      "sample_floor")
CellLayout.__doc__ = """The hemisphere cells of every receiver, as every deposit and walk
takes them: ``rings x sectors`` cells; each cell's share of the hemisphere
(``capacity``) and directional moment (``directions``, for bent normals); the
smallest capacity (a receiver occluded less than that in all cannot fill any
cell); the cell size ``sqrt(pi / (rings sectors))`` on the Nusselt disc (cells
have equal areas but for the sectors' widths), in whose units the deposits
spread and split; sample directions in each cell for the cone deposit; each
sector's angular width; how finely exact polygons are cut
(:func:`polygon_pieces`); and the lowest height above the tangent plane of
any sample direction (an image wholly below it holds none,
:func:`polygon_cells._under_samples`)."""


@functools.lru_cache(maxsize=16)
def cell_layout(rings=RINGS, sectors=SECTORS):
    """The :class:`CellLayout` of ``rings x sectors`` cells (memoised)."""
    rings, sectors = int(rings), int(sectors)
    if rings < 1 or sectors < 4:
        raise ValueError(f"a cell layout needs at least 1 ring and 4 sectors, got "
                         f"{rings} x {sectors}")
    capacity = cell_capacity(rings, sectors)
    pieces = polygon_pieces(rings, sectors)
    samples = _cell_sample_directions(rings, sectors, pieces[2])
    share = _sector_shares(sectors)
    for a in (samples, share):
        a.flags.writeable = False
    return CellLayout(rings, sectors, capacity, cell_directions(rings, sectors),
                      float(capacity.min()), math.sqrt(math.pi / (rings * sectors)), samples,
                      share, float(pieces[0]), float(pieces[1]), float(samples[2].min()))
