"""How much of a walk lies behind cells that are already full (2026-12-24, session 8).

A receiver's cell counts at most its capacity, so a subtree whose every deposit
would land in full cells changes nothing of the receiver's AO. This script
measures how many of a walk's visits lie in such subtrees, on a sample of
receivers, with a plain per-receiver walk in Python (the opening rule at eps 8,
no blend, the tree and receivers of a default ``HierarchicalAO`` solve):

- ``bound``: the visits under a node whose cone falls wholly in cells that are
  full at the end of the real walk (its cells_out). No walk can cull more.
- ``stack`` / ``nearest``: a walk that culls a node when its cone falls in
  cells full *so far*, each far node or triangle deposited at its centre's cell
  as it is met (value ``A_proj cos / (pi d^2 + A_proj)``, ``A_proj`` from the
  node's open normal sum plus a quarter of its closed area), children in the
  tree's stack order or nearest first. A crude model of when cells fill: read
  it as the order of what is realisable, not a promise.

A node's cone is tested by 17 directions (its centre, and 8 at a half and at
the whole of its half angle), not bounded conservatively: the figures are
estimates.

Usage (from the repository root; ``../shared`` beside it for the shared meshes)::

    python docs/results/hidden_subtrees.py --samples 60 nested-shells gearbox elephant
"""
import argparse
import math
import sys

import numpy as np

import objao.hierarchical as hierarchical
from objao.bench.common import load_case_mesh, write_rows
from objao.kernels import cell_capacity
from objao.kernels.cells import disc_cell

EPS = 8.0
ANGLES = np.linspace(0.0, 2.0 * np.pi, 8, endpoint=False)


def captured_walk(vertices, faces):
    """The default solve's tree, refitted data, receivers and final cells."""
    captured = {}
    walk = hierarchical.hierarchy_occlusion

    def capture(h, d, points, normals, **options):
        if options.get("visibility", 1) == 1 and options.get("cells_out") is None \
                and options.get("bent") is None:
            cells = np.zeros((len(points), options["rings"] * options["sectors"]),
                             dtype=np.float32)
            options["cells_out"] = cells
            captured.update(h=h, d=d, points=points, normals=normals,
                            tangents=options["tangents"], cells=cells,
                            layout=(options["rings"], options["sectors"]))
        return walk(h, d, points, normals, **options)

    hierarchical.hierarchy_occlusion = capture
    try:
        hierarchical.HierarchicalAO(vertices, faces).solve()
    finally:
        hierarchical.hierarchy_occlusion = walk
    return captured


def cone_directions(p, centre, radius):
    v = centre - p
    dist = float(np.linalg.norm(v))
    if dist <= radius * 1.0001:
        return None  # the receiver is inside the node's sphere
    u = v / dist
    half = math.asin(min(radius / dist, 1.0))
    e1 = np.cross(u, [1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.cross(u, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    out = [u]
    for f in (0.5, 1.0):
        for q in ANGLES:
            out.append(math.cos(f * half) * u
                       + math.sin(f * half) * (math.cos(q) * e1 + math.sin(q) * e2))
    return out


class Receiver:
    def __init__(self, c, r):
        self.p, self.n, self.t = c["points"][r], c["normals"][r], c["tangents"][r]
        self.b = np.cross(self.n, self.t)
        self.rings, self.sectors = c["layout"]

    def cell(self, u):
        return disc_cell(u @ self.t, u @ self.b, self.rings, self.sectors)

    def hidden(self, centre, radius, full):
        dirs = cone_directions(self.p, centre, radius)
        if dirs is None:
            return False
        return all(full[self.cell(w)] for w in dirs if w @ self.n > 0.0)


def bound_walk(c, rec, full_end):
    """(visits, visits under subtrees hidden by the cells full at the end)."""
    h, d = c["h"], c["d"]
    any_full = full_end.any()

    def walk(k, culled):
        v = d.centre[k] - rec.p
        radius = d.radius[k]
        mark = 1 if culled else 0
        if v @ rec.n < -radius:
            return 1, mark
        d2 = v @ v
        if d2 >= EPS * max(d.area[k], radius * radius) and d2 > radius * radius:
            return 1, mark
        below = culled or (any_full and rec.hidden(d.centre[k], radius, full_end))
        if h.child_count[k] > 0:
            visits, hidden = 1, mark
            for child in range(h.child_start[k], h.child_start[k] + h.child_count[k]):
                a, b = walk(child, below)
                visits += a
                hidden += b
            return visits, hidden
        count = int(h.tri_count[k])
        return 1 + count, mark + (count if below else 0)

    return walk(0, False)


def culling_walk(c, rec, capacity, nearest):
    """Visits of a walk that culls what the cells filled so far hide."""
    h, d = c["h"], c["d"]
    open_normal = d.normal_sum - d.closed_normal_sum
    cover = np.zeros(len(capacity))
    full = np.zeros(len(capacity), dtype=bool)

    def deposit(centre, projected):
        v = centre - rec.p
        d2 = float(v @ v)
        if d2 == 0.0:
            return
        u = v / math.sqrt(d2)
        cos_r = u @ rec.n
        if cos_r <= 0.0:
            return
        k = rec.cell(u)
        cover[k] += projected * cos_r / (math.pi * d2 + projected)
        full[k] = cover[k] >= capacity[k]

    stack, visits = [0], 0
    while stack:
        k = stack.pop()
        visits += 1
        v = d.centre[k] - rec.p
        radius = d.radius[k]
        if v @ rec.n < -radius:
            continue
        d2 = v @ v
        if d2 >= EPS * max(d.area[k], radius * radius) and d2 > radius * radius:
            u = v / math.sqrt(d2)
            deposit(d.centre[k], abs(open_normal[k] @ u) + d.closed_area[k] / 4.0)
            continue
        if full.any() and rec.hidden(d.centre[k], radius, full):
            continue
        if h.child_count[k] > 0:
            children = list(range(h.child_start[k], h.child_start[k] + h.child_count[k]))
            if nearest:  # popped last: nearest first
                children.sort(key=lambda j: -(np.linalg.norm(d.centre[j] - rec.p) - d.radius[j]))
            stack.extend(children)
            continue
        for i in range(h.tri_start[k], h.tri_start[k] + h.tri_count[k]):
            visits += 1
            w = d.tri_centre[i] - rec.p
            dist = max(float(np.linalg.norm(w)), 1e-30)
            deposit(d.tri_centre[i], d.tri_area[i] * abs(d.tri_normal[i] @ (w / dist)))
    return visits


def study(name, samples, seed=0):
    _, mesh, _ = load_case_mesh(name)
    c = captured_walk(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces))
    capacity = cell_capacity(*c["layout"])
    full_end = c["cells"] >= capacity[None, :]
    rng = np.random.default_rng(seed)
    sample = rng.choice(len(c["points"]), size=min(samples, len(c["points"])), replace=False)
    visits = hidden = stack = nearest = 0
    for r in sample:
        rec = Receiver(c, r)
        a, b = bound_walk(c, rec, full_end[r])
        visits += a
        hidden += b
        stack += culling_walk(c, rec, capacity, nearest=False)
        nearest += culling_walk(c, rec, capacity, nearest=True)
    return {"mesh": name, "receivers": len(c["points"]), "sampled": len(sample),
            "cells_full_at_end": round(float(full_end.mean()), 3),
            "visits_per_receiver": round(visits / len(sample)),
            "bound": round(hidden / visits, 3),
            "stack": round(1.0 - stack / visits, 3),
            "nearest": round(1.0 - nearest / visits, 3)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("meshes", nargs="+")
    parser.add_argument("--samples", type=int, default=60)
    parser.add_argument("--csv", default=None)
    args = parser.parse_args(argv)
    rows = []
    print(f"{'mesh':16s} {'full cells':>10s} {'visits':>7s} {'bound':>6s} {'stack':>6s} "
          f"{'nearest':>7s}")
    for name in args.meshes:
        row = study(name, args.samples)
        rows.append(row)
        print(f"{name:16s} {row['cells_full_at_end']:10.3f} {row['visits_per_receiver']:7d} "
              f"{row['bound']:6.3f} {row['stack']:6.3f} {row['nearest']:7.3f}", flush=True)
    write_rows(rows, csv_path=args.csv)


if __name__ == "__main__":
    sys.exit(main())
