"""``objao bench cell-model``: how the hemisphere cells combine covers, at the
model's own floor.

Every triangle is laid into the receivers' cells exactly (``"exact"``'s
clipped polygons, no hierarchy), kept apart by the part it belongs to, with
the distance of its centre as each deposit's depth. The covers are then
combined by each rule and scored against the shared references (the inside
test over closed parts applied as the solver applies it):

* ``sum``: today's model, every cover of a cell summed, then capped at the
  cell's capacity (occluders in one cell taken as side by side);
* ``part-union``: each part's cover capped in each cell, and the parts united
  as independent fractions of it, ``1 - prod(1 - f_p)`` (parts taken as
  lying behind one another at random);
* ``layers:RHO``: in each cell the parts in order of depth; a part within
  ``RHO`` times the depth of its layer's first part joins that layer (summed),
  a farther one starts a layer behind, and layers unite as independent
  fractions;
* ``slots:K:RHO``: ``layers:RHO`` as a walk could keep it: each cell holds at
  most ``K`` slots (a part, its cover, its depth), filled in the order the
  triangles come; a part without a slot when all are taken joins the slot
  nearest in depth.

Seconds are for the exact per-part covers (shared by the first three kinds of
rule) and for each rule itself (a slots rule lays the triangles in again);
a first run includes numba's compilation. A mesh of one part gives the same
under every rule. The rules change only how covers combine, so this is what
a rule can gain where the cells' sum is the error; the walk's far field adds
its own (a prototype of ``slots:3:1.5`` in the walk gained about as much on
assembly-60 and the gearbox, far less on the stacked plates: README, "Where
the assemblies' error lies").
"""
import sys

import numpy as np

from .._numba import jit_parallel, jit_serial, prange
from ..api import RECEIVER_OFFSET
from ..geometry import (as_vertices_faces, bounding_diagonal, closed_triangle_mask, mesh_parts,
                        vertex_normals, vertex_tangents)
from ..kernels import GRID_SCRATCH, cell_layout, split_scratch_size
from ..raytrace import clamped_offsets
from ..solver import exact_winding_numbers, inside_factor
from ..solver.common import _frame
from ..solver.exact import _exact_triangle
from .common import Column, Table, add_output_arguments, load_case, timed, write_outputs

__all__ = ["DEFAULT_MESHES", "DEFAULT_RULES", "part_covers", "combine_sum", "combine_union",
           "combine_layers", "slot_occlusion", "cell_model_study", "add_arguments", "run"]

COMMAND = "cell-model"
HELP = ("how the hemisphere cells combine covers: today's sum against per-part rules, "
        "with exact deposits (the model's floor)")

DEFAULT_MESHES = ("assembly-60", "stacked-plates", "box-of-balls", "nested-shells", "gearbox")
DEFAULT_RULES = ("sum", "part-union", "layers:1.5", "layers:2", "slots:2:1.5", "slots:3:1.5")

COLUMNS = (Column("mesh", width=16), Column("parts"), Column("receivers"),
           Column("rule", width=12, align="<"), Column("mae"), Column("p95"),
           Column("bias", fmt="+.5f"), Column("covers_s", fmt=".2f"), Column("rule_s", fmt=".2f"))


@jit_serial
def _laid_triangle(tri, k, points, normals, tangents, r, layout, scratch):
    """Triangle ``k`` laid into receiver ``r``'s one-row cover ``scratch[5]``
    as "exact" lays it; its form factor and its centre's distance."""
    local, poly, grid, cells, weights, one = scratch
    px, py, pz = points[r, 0], points[r, 1], points[r, 2]
    tx, ty, tz, bx, by, bz = _frame(normals, tangents, r)
    value = _exact_triangle(tri, k, px, py, pz, normals[r, 0], normals[r, 1], normals[r, 2],
                            tx, ty, tz, bx, by, bz, local, poly, 0.0, 0, 1.0, 1, one, 0, layout,
                            grid, cells, weights, False)
    cx = (tri[k, 0, 0] + tri[k, 1, 0] + tri[k, 2, 0]) / 3.0 - px
    cy = (tri[k, 0, 1] + tri[k, 1, 1] + tri[k, 2, 1]) / 3.0 - py
    cz = (tri[k, 0, 2] + tri[k, 1, 2] + tri[k, 2, 2]) / 3.0 - pz
    return value, np.sqrt(cx * cx + cy * cy + cz * cz)


@jit_serial
def _scratch(layout):
    n_split = split_scratch_size(layout.rings, layout.sectors)
    return (np.empty((3, 3)), np.empty((4, 3)), np.empty(GRID_SCRATCH),
            np.empty(n_split, dtype=np.int64), np.empty(n_split),
            np.zeros((1, layout.rings * layout.sectors)))


@jit_serial
def _slot_of(slot_part, slot_cover, slot_depth, c, p, d):
    """The slot of cell ``c`` that part ``p`` (at depth ``d``) goes into: its
    own, else a free one (taken), else the one nearest in depth ratio."""
    slots = slot_part.shape[1]
    j = -1
    for s in range(slots):
        if slot_part[c, s] == p:
            j = s
    for s in range(slots):
        if j < 0 and slot_part[c, s] < 0:
            j = s
            slot_part[c, s] = p
    if j < 0:
        best = np.inf
        for s in range(slots):
            q = slot_depth[c, s] / slot_cover[c, s]
            ratio = max(q / d, d / q)
            if ratio < best:
                best = ratio
                j = s
    return j


@jit_parallel
def _covers_kernel(tri, face_part, order, points, normals, tangents, layout, slots, rho, cover,
                   depth, out):
    """Every receiver's cells: per part into ``cover`` and ``depth``
    (``slots`` 0), or into at most ``slots`` slots per cell, combined into
    ``out`` by :func:`_layered_cell`."""
    ncells = layout.rings * layout.sectors
    capacity = layout.capacity
    keep = max(slots, 1)
    for r in prange(points.shape[0]):
        scratch = _scratch(layout)
        one = scratch[5]
        slot_part = np.full((ncells, keep), -1, dtype=np.int64)
        slot_cover = np.zeros((ncells, keep))
        slot_depth = np.zeros((ncells, keep))
        for kk in range(order.shape[0]):
            k = order[kk]
            value, d = _laid_triangle(tri, k, points, normals, tangents, r, layout, scratch)
            if value <= 0.0:
                continue
            p = face_part[k]
            for c in range(ncells):
                a = one[0, c]
                if a <= 0.0:
                    continue
                one[0, c] = 0.0
                if slots == 0:
                    cover[r, p, c] += a
                    depth[r, p, c] += a * d
                else:
                    j = _slot_of(slot_part, slot_cover, slot_depth, c, p, d)
                    slot_cover[c, j] += a
                    slot_depth[c, j] += a * d
        if slots == 0:
            continue
        dep = np.empty(slots)
        share = np.empty(slots)
        total = 0.0
        for c in range(ncells):
            n = 0
            for s in range(slots):
                if slot_part[c, s] >= 0:
                    dep[n] = slot_depth[c, s] / slot_cover[c, s]
                    share[n] = slot_cover[c, s] / capacity[c]
                    n += 1
            total += capacity[c] * _layered_cell(dep, share, n, rho)
        out[r] = total


def _run_covers(triangles, face_part, points, normals, tangents, slots, rho, order, cover, depth,
                out, rings, sectors):
    order = np.arange(len(triangles)) if order is None else np.asarray(order)
    _covers_kernel(np.ascontiguousarray(triangles, dtype=np.float64),
                   np.ascontiguousarray(face_part, dtype=np.int64),
                   np.ascontiguousarray(order, dtype=np.int64),
                   np.ascontiguousarray(points, dtype=np.float64),
                   np.ascontiguousarray(normals, dtype=np.float64),
                   np.ascontiguousarray(tangents, dtype=np.float64),
                   cell_layout(rings, sectors), int(slots), float(rho), cover, depth, out)


def part_covers(triangles, face_part, points, normals, tangents, rings=4, sectors=12):
    """Each receiver's exact cover of each cell by each part, and the
    cover-weighted depth sum: two ``(R, parts, cells)`` arrays."""
    n_parts = int(face_part.max()) + 1 if len(face_part) else 0
    shape = (len(points), n_parts, rings * sectors)
    cover = np.zeros(shape)
    depth = np.zeros(shape)
    _run_covers(triangles, face_part, points, normals, tangents, 0, 1.0, None, cover, depth,
                np.zeros(0), rings, sectors)
    return cover, depth


def combine_sum(cover, capacity):
    """Today's rule: per cell, every part's cover summed and capped. ``(R,)``."""
    return np.minimum(cover.sum(axis=1), capacity[None, :]).sum(axis=1)


def combine_union(cover, capacity):
    """Per cell, each part's share capped at 1 and the parts united as
    independent fractions. ``(R,)``."""
    share = np.minimum(cover / capacity[None, None, :], 1.0)
    return (capacity[None, :] * (1.0 - np.prod(1.0 - share, axis=1))).sum(axis=1)


@jit_serial
def _layered_cell(dep, share, n, rho):
    """Occluded share of one cell from ``n`` parts (depths and shares, any
    order): parts by depth, in layers of depth within ``rho`` of the layer's
    first; summed in a layer (capped at 1), layers united."""
    order = np.argsort(dep[:n])
    occ = 0.0
    layer = 0.0
    base = 0.0
    for i in range(n):
        d = dep[order[i]]
        if i > 0 and d > rho * base:
            occ += min(layer, 1.0) * (1.0 - occ)
            layer = 0.0
        if i == 0 or layer == 0.0:
            base = d
        layer += share[order[i]]
    if n > 0:
        occ += min(layer, 1.0) * (1.0 - occ)
    return min(occ, 1.0)


@jit_parallel
def _layers_kernel(cover, depth, capacity, rho, out):
    n_parts = cover.shape[1]
    for r in prange(cover.shape[0]):
        dep = np.empty(n_parts)
        share = np.empty(n_parts)
        total = 0.0
        for c in range(cover.shape[2]):
            n = 0
            for p in range(n_parts):
                a = cover[r, p, c]
                if a > 0.0:
                    dep[n] = depth[r, p, c] / a
                    share[n] = a / capacity[c]
                    n += 1
            total += capacity[c] * _layered_cell(dep, share, n, rho)
        out[r] = total


def combine_layers(cover, depth, capacity, rho):
    """The ``layers:RHO`` rule (see the module's notes). ``(R,)``."""
    out = np.zeros(cover.shape[0])
    _layers_kernel(cover, depth, np.ascontiguousarray(capacity, dtype=np.float64), float(rho),
                   out)
    return out


def slot_occlusion(triangles, face_part, points, normals, tangents, slots, rho, order=None,
                   rings=4, sectors=12):
    """The ``slots:K:RHO`` rule: occlusion ``(R,)`` with at most ``slots`` parts
    kept per cell, the triangles taken in ``order`` (default: as given)."""
    if slots < 1:
        raise ValueError(f"slots must be at least 1, got {slots}")
    out = np.zeros(len(points))
    empty = np.zeros((0, 0, 0))
    _run_covers(triangles, face_part, points, normals, tangents, slots, rho, order, empty, empty,
                out, rings, sectors)
    return out


def _parse_rule(text):
    parts = text.split(":")
    if parts[0] in ("sum", "part-union") and len(parts) == 1:
        return (parts[0],)
    try:
        if parts[0] == "layers" and len(parts) == 2:
            return ("layers", float(parts[1]))
        if parts[0] == "slots" and len(parts) == 3:
            return ("slots", int(parts[1]), float(parts[2]))
    except ValueError:
        pass
    raise ValueError(f"unknown rule {text!r}: sum, part-union, layers:RHO or slots:K:RHO")


def cell_model_study(meshes=DEFAULT_MESHES, rules=DEFAULT_RULES, receivers=1500, seed=0,
                     out=sys.stdout):
    """Per mesh and rule: MAE, p95 and bias against the reference at
    ``receivers`` random vertices, the covers laid in exactly (see the module)."""
    parsed = [(_parse_rule(r), r) for r in rules]
    table = Table(COLUMNS, out)
    rows = []
    for name in meshes:
        label, mesh, ref = load_case(name, None, "bench-cache")
        if ref is None:
            raise ValueError(f"{label}: no reference AO to score against")
        v, f = as_vertices_faces(mesh)
        n = vertex_normals(v, f)
        pick = np.sort(np.random.default_rng(seed).choice(len(v), min(receivers, len(v)),
                                                          replace=False))
        offset = clamped_offsets(v[f], v, n, RECEIVER_OFFSET * bounding_diagonal(v))
        points = v[pick] + offset[pick, None] * n[pick]
        normals = n[pick]
        tangents = vertex_tangents(v, f, n)[pick]
        tri = v[f]
        face_part, _ = mesh_parts(v, f)
        closed = closed_triangle_mask(v, f)
        factor = (inside_factor(exact_winding_numbers(tri[closed], points)) if closed.any()
                  else np.ones(len(pick)))
        capacity = np.asarray(cell_layout().capacity)
        # the per-part covers serve every rule but the slots (which lay the
        # triangles in themselves): made only where such a rule is asked for
        cover_s = 0.0
        if any(rule[0] != "slots" for rule, _ in parsed):
            (cover, depth), cover_s = timed(part_covers, tri, face_part, points, normals,
                                            tangents)
        for rule, text in parsed:
            if rule[0] == "sum":
                occ, s = timed(combine_sum, cover, capacity)
            elif rule[0] == "part-union":
                occ, s = timed(combine_union, cover, capacity)
            elif rule[0] == "layers":
                occ, s = timed(combine_layers, cover, depth, capacity, rule[1])
            else:
                occ, s = timed(slot_occlusion, tri, face_part, points, normals, tangents,
                               rule[1], rule[2])
            ao = np.clip((1.0 - occ) * factor, 0.0, 1.0)
            err = ao - ref[pick]
            row = {"mesh": label, "parts": int(face_part.max()) + 1, "receivers": len(pick),
                   "rule": text, "mae": float(np.abs(err).mean()),
                   "p95": float(np.percentile(np.abs(err), 95)), "bias": float(err.mean()),
                   "covers_s": cover_s if rule[0] != "slots" else 0.0, "rule_s": s}
            rows.append(row)
            table.add(row)
    return rows


def add_arguments(parser):
    parser.add_argument("--mesh", nargs="+", default=list(DEFAULT_MESHES),
                        help=f"shared mesh names, files or hard scenes "
                             f"(default: {' '.join(DEFAULT_MESHES)})")
    parser.add_argument("--rule", nargs="+", default=list(DEFAULT_RULES),
                        help="sum, part-union, layers:RHO, slots:K:RHO "
                             f"(default: {' '.join(DEFAULT_RULES)})")
    parser.add_argument("--receivers", type=int, default=1500,
                        help="random vertices per mesh where it has more (default 1500)")
    parser.add_argument("--seed", type=int, default=0, help="seed of that choice (default 0)")
    add_output_arguments(parser, "cell_model.csv")


def run(args):
    rows = cell_model_study(args.mesh, args.rule, receivers=args.receivers, seed=args.seed,
                            out=sys.stdout)
    write_outputs(rows, args)
    return rows
