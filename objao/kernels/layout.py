"""The hemisphere cells' layout, as every deposit and walk takes it."""
import functools
import math
from collections import namedtuple

from .cells import cell_capacity, cell_directions
from .polygon_cells import _cell_sample_directions, _sector_shares, polygon_pieces

__all__ = ["CellLayout", "cell_layout", "RINGS", "SECTORS", "ONE_PART_LAYOUT",
           "SEVERAL_PARTS_LAYOUT", "auto_cell_layout", "auto_splat", "auto_element_eps",
           "ELEMENT_FACTOR"]

# the low-level kernels' default layout (the walk's, the exact method's), and
# the solvers' for occluders of several parts (assemblies, stacked scenes)
RINGS = 4
SECTORS = 12
# The solvers' default cells by the occluders' parts. Finer cells count less
# twice of two occluders in one cell (a scanned surface's bump behind a nearer
# one, a part hidden behind a nearer part), but where cells fill, their
# far-field deposits alias (kernels.cells.SPLAT_FROM, which a tree of one part
# splats). One connected surface, MAE at eps 8 with 4 x 12 / 6 x 12: fandisk
# 0.00214 / 0.00212, rocker-arm 0.00328 / 0.00244, the bunny 0.00378 /
# 0.00317; finer still, its aliasing wins (rocker-arm at 8 x 24 0.0040).
# Several parts, 4 x 12 / 8 x 24 (with splats): assembly-60 0.00703 /
# 0.00257, the box of balls 0.00546 / 0.00353, the stacked plates 0.01155 /
# 0.00448, the gearbox 0.0143 / 0.0075, the nested shells 0.0103 / 0.0103
# (0.0179 without splats); but the call took 1.4-2.2x as long, and Embree's
# time grows slowly as its error falls there (its fixed costs): time ratio at
# matched MAE, eps 8, one study run: assembly-60 4.04 -> 3.65, the plates
# 0.78 -> 0.60, the box of balls 1.41 -> 1.88, the nested shells 5.25 ->
# 11.0, the gearbox 14.7 -> 18.9. So several parts keep 4 x 12 and no splats
# (README "Coarser polygon pieces at 6 x 12; finer cells for several parts
# measured")
ONE_PART_LAYOUT = (6, 12)
SEVERAL_PARTS_LAYOUT = (RINGS, SECTORS)


def auto_cell_layout(cell_layout, part_count):
    """The cells a solver uses: ``cell_layout`` as given, or for ``None`` (the
    default) :data:`ONE_PART_LAYOUT` where the occluders are one part and
    :data:`SEVERAL_PARTS_LAYOUT` where they are several."""
    if cell_layout is not None:
        return int(cell_layout[0]), int(cell_layout[1])
    return ONE_PART_LAYOUT if part_count == 1 else SEVERAL_PARTS_LAYOUT


def auto_splat(part_count):
    """Whether a solver splats the far field's deposits of its enclosed
    receivers (:data:`objao.kernels.SPLAT_FROM`) by default: where the
    occluders are one part, whose finer cells alias; between separate parts
    the gaps are real."""
    return part_count == 1


# An opened cluster's triangle goes to the point kernel where
# d^2 >= element_eps * max(A, R^2), element_eps this factor times the nodes'
# opening_eps: a flat triangle's point kernel errs less than a node's far-field
# term at the same distance in sizes, and the exact triangles (the slivers of
# CAD tessellations above all) are most of an assembly's walk. Against 1.0,
# eps 8, one thread, CPU: exact triangles per receiver assembly-60 586 -> 378,
# the gearbox 777 -> 493; time -15 / -16 % for MAE 0.00703 -> 0.00728, 0.01434
# -> 0.01449; the bunny -8 % at the same MAE, rocker-arm -7 % (0.00244 ->
# 0.00246), fandisk -8 % (0.00212 -> 0.00227) (README "Triangles exact
# nearer")
ELEMENT_FACTOR = 0.5


def auto_element_eps(opening_eps):
    """The opening threshold of an opened cluster's triangles (point kernel or
    exact) in a walk at ``opening_eps``: :data:`ELEMENT_FACTOR` times it."""
    return float(opening_eps) * ELEMENT_FACTOR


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
