"""Per-receiver solvers: walks of the hierarchy and brute-force sums.

Each receiver's result is written into its own slot, so sums do not depend on
the number of threads or their schedule.

* :mod:`.walk`: occlusion by the level-of-detail tree, a packet of
  neighbouring receivers per traversal (:mod:`.packets`).
* :mod:`.exact`: every triangle exactly, the reference and the exact method.
* :mod:`.winding`: the inside test (generalised winding numbers).
* :mod:`.segments`: the nearest surface above each receiver (offset clamp).
* :mod:`.forest`: several trees walked in one call (a scene's pair terms).
* :mod:`.records`, :mod:`.common`: what the kernels share.
"""
from .common import HIDDEN_RADIUS, VIS_CELLS, VIS_SUM, _hidden, bent_normals
from .exact import exact_occlusion_sum, exact_winding_numbers
from .segments import surface_above
from .walk import (SKIP_DEPOSITS, SKIP_EXACT_DEPOSITS, SKIP_EXACT_TRIANGLES, SKIP_NODES,
                   SKIP_POINT_TRIANGLES, WALK_PARTS, WalkStats, hierarchy_occlusion)
from .winding import INSIDE_RAMP, buried, inside_factor, winding_numbers

__all__ = ["exact_occlusion_sum", "exact_winding_numbers", "hierarchy_occlusion",
           "winding_numbers", "inside_factor", "buried", "INSIDE_RAMP", "bent_normals", "surface_above",
           "VIS_SUM", "VIS_CELLS", "HIDDEN_RADIUS", "WalkStats", "SKIP_NODES",
           "SKIP_EXACT_TRIANGLES", "SKIP_POINT_TRIANGLES", "SKIP_DEPOSITS", "SKIP_EXACT_DEPOSITS",
           "WALK_PARTS", "_hidden"]
