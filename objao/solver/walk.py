"""The hierarchy walk, a packet of neighbouring receivers at a time.

A packet of ``LANES`` receivers (neighbours along a Morton curve, see
:mod:`objao.solver.packets`) shares one depth-first traversal of the tree. At
every node each lane makes its own decision, as a walk of that receiver alone
would: the node wholly below its tangent plane (nothing), far enough to take
whole, near enough to open, or blended across the opening threshold. The
packet opens a node when any lane does, carrying each lane's weight down the
stack, so every lane's result is exactly that of its own walk, while the
traversal is paid once per packet (bunny, eps 8: 97 node visits per receiver
instead of 999). The decisions and the far-field terms run as loops over the
lanes without branches, which the compiler turns into SIMD instructions; cell
deposits and exact clipped triangles run per lane.

A node is used whole when ``d^2 >= opening_eps * max(A, R^2)`` (``d``: receiver
to node centre, ``A``: area, ``R``: bounding radius), else its children are
visited; across ``(1 +- zone)`` times the threshold the two are blended so that
AO changes continuously as geometry moves. Bottom clusters are opened into
their triangles, each taken by the point kernel or exactly by the same rule
with its own threshold ``element_eps`` (by default half of ``opening_eps``,
:func:`objao.kernels.auto_element_eps`).
A polygon node (a flat convex region of the mesh, :mod:`objao.hierarchy.planar`)
is never opened: what a lane would open it for is taken exactly, as the
clipped polygon (its fan triangles), wherever the node is.
"""

import math

import numpy as np

from .._numba import jit_parallel, prange
from ..kernels import GRID_SCRATCH, node_term_coefficients, open_moment, split_scratch_size
from .common import VIS_CELLS, _bent_arguments, _cells_argument, _frame, _saturated
from .deposits import (LOG_ENTRIES, deposit_cells, deposit_exact, deposit_log, held_log,
                       log_exact, log_far, replay_exact, replay_log, take_held)
from .exact_lanes import centre_cells, exact_terms
from .lanes import (ALL_PIECES, NEAR, PIECE, TOTAL, classify, count_exact, decide_node,
                    decide_triangle, fan_lanes, far_terms, image_normal, lane_block,
                    packet_bound, point_terms, restrict_to_pieces, take_polygon)
from .packets import LANES, morton_order, packet_starts
from ..kernels import RINGS, SECTORS, SPLAT_FROM, auto_element_eps, auto_splat, cell_layout
from ..kernels.cells import tiny_value
from .records import (WalkSettings, elements_record, nodes_record, receivers_record,
                      tree_record)

__all__ = ["hierarchy_occlusion", "WALK_PARTS", "SKIP_NODES", "SKIP_EXACT_TRIANGLES",
           "SKIP_POINT_TRIANGLES", "SKIP_DEPOSITS", "SKIP_EXACT_DEPOSITS"]

# parts of the walk that a cost measurement (``objao bench cost-floor``) can
# leave out, to see what each costs. The production walk is compiled with none
# left out; each measurement build is a kernel of its own (``_walk_kernel``).
SKIP_NODES = 1             # far-field node evaluations (and their deposits)
SKIP_EXACT_TRIANGLES = 2   # exact clipped triangles near the receiver
SKIP_POINT_TRIANGLES = 4   # triangles of opened clusters taken by the point kernel
SKIP_DEPOSITS = 8          # far-field cell deposits (the cover then goes nowhere)
SKIP_EXACT_DEPOSITS = 16   # exact polygons' cell deposits (their form factors kept)
WALK_PARTS = (SKIP_NODES | SKIP_EXACT_TRIANGLES | SKIP_POINT_TRIANGLES | SKIP_DEPOSITS
              | SKIP_EXACT_DEPOSITS)

def _make_walk(skip, culled=False):
    """The packet walk compiled with the parts in mask ``skip`` left out;
    ``culled``: the walk of ``cull_hidden`` (deposits into the cells at once,
    each tested against the cells so far), else the deferred log's.

    Which deposits a walk makes is fixed when it is compiled, not read from
    its settings, so that numba leaves the other kind out of the kernel: the
    default walk does not compile the culled deposits (``deposit_cells``,
    ``deposit_exact`` and the polygon deposit they inline), nor the culled
    walk the log."""
    # deposits wait in a log and go into the cells only where they can fill
    # one; a culled deposit depends on the cells at its time, so culling
    # deposits at once
    deferred = not culled

    @jit_parallel
    def walk(tree, nodes, elems, recv, settings, cells, out, visits, packet_visits, exact_visits,
             directions, bent, cells_out, boxes):
        L = LANES
        ncells = cells.rings * cells.sectors
        rings, sectors, cell_size = cells.rings, cells.sectors, cells.cell_size
        capacity = cells.capacity
        tiny = tiny_value(cell_size)
        eps, zone = settings.opening_eps, settings.zone
        element_eps = settings.element_eps
        max_distance, falloff_mode = settings.max_distance, settings.falloff_mode
        use_cells = settings.visibility == VIS_CELLS
        two_sided = settings.two_sided
        splat_from = settings.splat_from
        piece_mode = settings.piece_mode
        use_pieces = piece_mode != ALL_PIECES
        keep_cells = bent.shape[0] > 0 or cells_out.shape[0] > 0
        n_split = split_scratch_size(cells.rings, cells.sectors)
        n_packets = recv.packets.shape[0] - 1
        # a record's array read inside the loop is a new reference at every
        # read (an atomic increment and decrement around each call it is
        # passed to, on a count every thread shares); read once here
        corners, fan_corners = elems.corners, nodes.fan_corners
        samples, share = cells.samples, cells.sector_share
        for p in prange(n_packets):
            first = recv.packets[p]
            m = recv.packets[p + 1] - first
            ln = lane_block()
            count = np.zeros(L, dtype=np.int64)
            exact_count = np.zeros(L, dtype=np.int64)
            cov = np.zeros((L, ncells))
            # the stack holds (node, row of weights): all children of a node
            # share the row of weights it left them
            stack = np.empty(tree.stack_size, dtype=np.int64)
            stack_row = np.empty(tree.stack_size, dtype=np.int64)
            stack_w = np.zeros(tree.stack_size * L)
            packet = np.empty(4)
            far_log, exact_tri, exact_value, counts, log_cells = deposit_log(LOG_ENTRIES)
            held = held_log(splat_from < math.inf and use_cells and deferred, ncells)
            local = np.empty((3, 3))
            poly = np.empty((4, 3))
            grid = np.empty(GRID_SCRATCH)
            split_cells = np.empty(n_split, dtype=np.int64)
            split_weights = np.empty(n_split)
            for l in range(m):
                r = recv.order[first + l]
                tx, ty, tz, bx, by, bz = _frame(recv.normals, recv.tangents, r)
                for k, value in enumerate((recv.points[r, 0], recv.points[r, 1],
                                           recv.points[r, 2], recv.normals[r, 0],
                                           recv.normals[r, 1], recv.normals[r, 2],
                                           tx, ty, tz, bx, by, bz)):
                    ln[k * L + l] = value
                stack_w[l] = 1.0
                ln[PIECE * L + l] = float(recv.piece[r]) if use_pieces else -1.0
            packet_bound(ln, m, packet)
            stack[0] = recv.root[p]
            stack_row[0] = 0
            sp = 1
            steps = 0
            while sp > 0:
                sp -= 1
                node = stack[sp]
                row = stack_row[sp]
                # rows above this entry's belonged to subtrees already walked
                free_row = row + 1
                steps += 1
                cx, cy, cz = nodes.centre[node, 0], nodes.centre[node, 1], nodes.centre[node, 2]
                rad = nodes.radius[node]
                threshold = eps * max(nodes.area[node], rad * rad)
                lo = (1.0 - zone) * threshold
                band = 2.0 * zone * threshold
                kind = classify(cx, cy, cz, rad * rad, lo, lo + band, packet)
                n_far, n_near = decide_node(ln, stack_w, row * L, count, cx, cy, cz, rad, lo, band,
                                            kind, falloff_mode, max_distance, boxes, node)
                if use_pieces:
                    n_far, n_near = restrict_to_pieces(ln, nodes.piece_mask[node], piece_mode,
                                                       rad, falloff_mode, max_distance)
                if n_far > 0 and (skip & SKIP_NODES) == 0:
                    far_terms(ln, node_term_coefficients(nodes.sh_residual, nodes.flat_normal,
                                                         node),
                              nodes.weight[node], rad, two_sided, max_distance, falloff_mode)
                    if use_cells and (skip & SKIP_DEPOSITS) == 0:
                        fx, fy, fz, flat = image_normal(nodes.flat_normal, nodes.area, node)
                        if deferred:
                            log_far(ln, m, cov, far_log, counts, log_cells, rings, sectors,
                                    cell_size, fx, fy, fz, flat, held, splat_from)
                        else:
                            deposit_cells(cov, ln, m, cells, culled, fx, fy, fz, flat)
                if n_near == 0:
                    continue
                fans = nodes.fan_count[node]
                if fans > 0:
                    # a flat convex region: what a lane would open it for is its
                    # polygon, exactly, as the fan triangles' sum
                    take_polygon(ln, count, fans)
                    steps += fans
                    w_node = nodes.weight[node]
                    for t in range(nodes.fan_start[node], nodes.fan_start[node] + fans):
                        n_fan = fan_lanes(ln, fan_corners, t, two_sided)
                        if n_fan == 0:
                            continue
                        count_exact(ln, exact_count, 1)
                        if (skip & SKIP_EXACT_TRIANGLES) != 0:
                            continue
                        if exact_terms(ln, fan_corners, t, w_node, two_sided,
                                       max_distance, falloff_mode, n_fan) > 0 and use_cells and (
                                skip & SKIP_EXACT_DEPOSITS) == 0:
                            if deferred:
                                centre_cells(ln, fan_corners, t, tiny, rings, sectors)
                                log_exact(ln, m, -1 - t, cov, corners, fan_corners,
                                          exact_tri, exact_value, counts, local, poly, cells,
                                          samples, share, grid, split_cells, split_weights)
                            else:
                                deposit_exact(cov, ln, m, fan_corners, t, local, poly,
                                              cells, samples, share, grid, split_cells,
                                              split_weights)
                    continue
                if tree.child_count[node] > 0:
                    for l in range(L):
                        stack_w[free_row * L + l] = ln[NEAR * L + l]
                    for c in range(tree.child_start[node],
                                   tree.child_start[node] + tree.child_count[node]):
                        stack[sp] = c
                        stack_row[sp] = free_row
                        sp += 1
                    continue
                # bottom cluster: each triangle by the point kernel when far enough,
                # else exactly
                for i in range(tree.tri_start[node], tree.tri_start[node] + tree.tri_count[node]):
                    steps += 1
                    a = elems.area[i]
                    t2 = elems.radius2[i]
                    t_threshold = element_eps * max(a, t2)
                    t_lo = (1.0 - zone) * t_threshold
                    t_band = 2.0 * zone * t_threshold
                    t_kind = classify(elems.centre[i, 0], elems.centre[i, 1], elems.centre[i, 2],
                                      t2, t_lo, t_lo + t_band, packet)
                    n_point, n_exact = decide_triangle(
                        ln, count, elems.centre[i, 0], elems.centre[i, 1], elems.centre[i, 2], t2,
                        t_lo, t_band, t_kind, elems.piece[i] if use_pieces else -1, piece_mode,
                        elems.normal[i, 0], elems.normal[i, 1], elems.normal[i, 2],
                        two_sided)
                    if a <= 0.0:
                        continue
                    if n_exact > 0:
                        count_exact(ln, exact_count, 1)
                    tri_weight = elems.weight[i]
                    if n_point > 0 and (skip & SKIP_POINT_TRIANGLES) == 0:
                        if point_terms(ln, a, elems.normal[i, 0], elems.normal[i, 1],
                                       elems.normal[i, 2], t2, tri_weight, two_sided,
                                       max_distance, falloff_mode) > 0 and use_cells and (
                                skip & SKIP_DEPOSITS) == 0:
                            # a triangle is flat: its image foreshortened along its normal
                            if deferred:
                                log_far(ln, m, cov, far_log, counts, log_cells, rings, sectors,
                                        cell_size, elems.normal[i, 0], elems.normal[i, 1],
                                        elems.normal[i, 2], 1.0, held, splat_from)
                            else:
                                deposit_cells(cov, ln, m, cells, culled, elems.normal[i, 0],
                                              elems.normal[i, 1], elems.normal[i, 2], 1.0)
                    if n_exact > 0 and (skip & SKIP_EXACT_TRIANGLES) == 0:
                        if exact_terms(ln, corners, i, tri_weight, two_sided,
                                       max_distance, falloff_mode, n_exact) > 0 and use_cells and (
                                skip & SKIP_EXACT_DEPOSITS) == 0:
                            if deferred:
                                centre_cells(ln, corners, i, tiny, rings, sectors)
                                log_exact(ln, m, i, cov, corners, fan_corners,
                                          exact_tri, exact_value, counts, local, poly, cells,
                                          samples, share, grid, split_cells, split_weights)
                            else:
                                deposit_exact(cov, ln, m, corners, i, local, poly, cells,
                                              samples, share, grid, split_cells,
                                              split_weights)
            packet_visits[p] = steps
            for l in range(m):
                r = recv.order[first + l]
                total = ln[TOTAL * L + l]
                if use_cells and deferred and (keep_cells or total >= cells.smallest):
                    splat = total >= splat_from
                    take_held(cov, held, l, splat)
                    replay_log(cov, ln, l, far_log, counts, log_cells, rings, sectors,
                               cell_size, splat)
                    replay_exact(cov, ln, l, corners, fan_corners, exact_tri,
                                 exact_value, counts[l, 1], local, poly, cells, samples, share,
                                 grid, split_cells, split_weights)
                if use_cells and (total >= cells.smallest or not deferred):
                    out[r] = _saturated(cov, l, capacity)
                else:
                    # below the smallest cell's share no cell fills: the cells give the sum
                    out[r] = total
                visits[r] = count[l]
                exact_visits[r] = exact_count[l]
                if use_cells and bent.shape[0] > 0:
                    bent[r, 0], bent[r, 1], bent[r, 2] = open_moment(cov, l, capacity,
                                                                     directions)
                if cells_out.shape[0] > 0:
                    for c in range(ncells):
                        cells_out[r, c] = cov[l, c]

    return walk


_walk_kernel = {(0, False): _make_walk(0)}


def _walk_for(skip, culled=False):
    """The compiled walk that leaves out the parts in ``skip``, culled
    (``cull_hidden``) or not (made on first use)."""
    key = (int(skip), bool(culled))
    if key not in _walk_kernel:
        if skip & ~WALK_PARTS:
            raise ValueError(f"unknown parts in skip mask {skip}")
        _walk_kernel[key] = _make_walk(*key)
    return _walk_kernel[key]


class WalkStats:
    """What the last walk did: per-receiver visits and exact triangles (those
    of opened clusters within their exact distance, and polygon nodes' fan
    triangles), and per-packet traversal steps."""

    def __init__(self, visits, packet_visits, exact):
        self.visits = visits
        self.packet_visits = packet_visits
        self.exact = exact

    @property
    def lane_occupancy(self):
        """Share of a packet's lane slots that did work at the nodes it visited."""
        slots = float(self.packet_visits.sum()) * LANES
        return float(self.visits.sum()) / slots if slots else 0.0


def walk_settings(opening_eps, zone, max_distance, falloff_mode, visibility, two_sided,
                  cull_hidden, piece_mode, splat, element_eps=None):
    """The walk's scalar settings (:class:`WalkSettings`); ``element_eps`` None:
    :func:`objao.kernels.auto_element_eps` of ``opening_eps``."""
    if element_eps is None:
        element_eps = auto_element_eps(opening_eps)
    return WalkSettings(float(opening_eps), float(zone), float(max_distance), int(falloff_mode),
                        int(visibility), bool(two_sided), bool(cull_hidden), int(piece_mode),
                        float(SPLAT_FROM if splat else math.inf), float(element_eps))


def hierarchy_occlusion(hierarchy, data, points, normals, *, opening_eps=4.0, zone=0.1,
                        max_distance=0.0, falloff_mode=0, visibility=VIS_CELLS, rings=RINGS,
                        sectors=SECTORS, node_weight=None, tri_weight=None, two_sided=False,
                        tangents=None, bent=None, cells_out=None, cull_hidden=False,
                        order=None, stats=None, pieces=None, splat=None, element_eps=None,
                        _skip=0):
    """Occlusion at each receiver by a packet walk of the hierarchy.

    Parameters
    ----------
    hierarchy, data : Hierarchy, NodeData
        The tree and its refitted geometry.
    points, normals : (R, 3) float
        Receivers and their unit normals.
    opening_eps, zone : float
        The opening rule (see the module's notes).
    max_distance, falloff_mode : float, int
        The distance limit (``falloff_mode`` one of the ``FALLOFF_*`` codes).
    visibility : int
        ``VIS_SUM`` or ``VIS_CELLS``.
    rings, sectors : int
        Hemisphere cells for ``VIS_CELLS`` (the solvers choose theirs by the
        tree's parts, :func:`objao.kernels.auto_cell_layout`).
    node_weight, tri_weight : array, optional
        Per-node and per-triangle (tree order) factors (Bunnell's second pass).
    two_sided : bool
        Occluders count whichever side faces the receiver.
    tangents : (R, 3) float, optional
        Unit tangents orienting each receiver's cells.
    bent : (R, 3) float64 array, optional
        Filled with each receiver's open moment (``VIS_CELLS``).
    cells_out : (R, rings * sectors) float32 array, optional
        Filled with each receiver's unsaturated cell coverage (``VIS_CELLS``),
        so that covers from several walks can be added before they saturate.
    cull_hidden : bool
        ``VIS_CELLS``: far-field nodes and point-kernel triangles narrower than
        ``HIDDEN_RADIUS`` whose centre cell is already full deposit nothing.
    order : (R,) int array, optional
        The receivers' packet order (default: their Morton order).
    stats : dict, optional
        Filled with ``"walk"``: a :class:`WalkStats`.
    pieces : (mode, node masks, triangle pieces, receiver pieces), optional
        Walks that take only some rigid pieces' occluders (:mod:`objao.solver.pieces`):
        ``mode`` ``OTHER_PIECES`` (each receiver leaves out the occluders of
        the piece it rides) or ``OWN_PIECE`` (it takes those alone).
    splat : bool, optional
        Splat the far-field deposits of receivers whose plain sum reaches
        :data:`objao.kernels.SPLAT_FROM` (default: where the tree is of one
        part; a scene gives its own parts' rule to each pair's walk).
    element_eps : float, optional
        The opening threshold of an opened cluster's triangles: the point
        kernel where ``d^2 >= element_eps * max(A, R^2)``, else exact (default
        :func:`objao.kernels.auto_element_eps` of ``opening_eps``).
    _skip : int
        A mask of ``SKIP_*`` parts left out, for cost measurements only (the
        result is then not AO).

    Returns
    -------
    occlusion : (R,) float64
    visits : (R,) int64
        Nodes and triangles each receiver's lane was active at.
    """
    n = len(points)
    out = np.zeros(n)
    visits = np.zeros(n, dtype=np.int64)
    if n == 0:
        return out, visits
    if order is None:
        order = morton_order(points)
    mode, masks, tri_piece, receiver_piece = pieces if pieces is not None else (
        ALL_PIECES, None, None, None)
    recv = receivers_record(points, normals, tangents, order, packet_starts(n), receiver_piece)
    if splat is None:
        splat = auto_splat(hierarchy.part_count)
    settings = walk_settings(opening_eps, zone, max_distance, falloff_mode, visibility,
                             two_sided, cull_hidden, mode, splat, element_eps)
    packet_visits = np.zeros(len(recv.packets) - 1, dtype=np.int64)
    exact = np.zeros(n, dtype=np.int64)
    directions, bent_arr = _bent_arguments(bent, n, visibility, rings, sectors)
    # polygon nodes are opened as any other node by a walk that takes some
    # rigid pieces only (a region may ride several) and under a distance
    # falloff (the exact kernel weighs a clipped triangle by the mean distance
    # of its corners, meant for small triangles, not a whole face)
    polygons = pieces is None and int(falloff_mode) == 0
    _walk_for(int(_skip), settings.cull_hidden)(tree_record(hierarchy),
                          nodes_record(data, node_weight, masks, polygons=polygons),
                          elements_record(data, tri_weight, tri_piece), recv, settings,
                          cell_layout(rings, sectors), out, visits, packet_visits, exact,
                          directions, bent_arr,
                          _cells_argument(cells_out, n, visibility, rings, sectors),
                          data.box)
    if stats is not None:
        stats["walk"] = WalkStats(visits, packet_visits, exact)
    return out, visits
