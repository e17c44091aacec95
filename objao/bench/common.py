"""What the studies share: the meshes they run on, scores, timing, tables, files."""
import argparse
import csv
import json
import os
import statistics
import time

import numpy as np

from ..io import load_mesh

__all__ = ["shared_meshes_dir", "resolve_mesh", "load_case_mesh", "load_case", "error_stats", "median_time",
           "timed", "positive_int", "count", "Column", "Table", "print_summary", "write_rows", "add_output_arguments",
           "write_outputs"]


def shared_meshes_dir():
    """The folder of shared test meshes: ``$OBJAO_SHARED/meshes`` or ``../shared/meshes``.

    Returns None when neither exists (as on a user's machine).
    """
    candidates = []
    if os.environ.get("OBJAO_SHARED"):
        candidates.append(os.path.join(os.environ["OBJAO_SHARED"], "meshes"))
    here = os.path.dirname(os.path.abspath(__file__))
    candidates += [os.path.join(os.getcwd(), "..", "shared", "meshes"),
                   os.path.join(here, "..", "..", "..", "shared", "meshes")]
    for c in candidates:
        if os.path.isdir(c):
            return os.path.normpath(c)
    return None


def resolve_mesh(name):
    """Mesh path and reference-AO path (or None) for a shared-mesh name or a file."""
    if os.path.exists(name):
        return name, None
    folder = shared_meshes_dir()
    if folder is None:
        raise FileNotFoundError(
            f"{name!r} is neither a file nor a shared mesh (no ../shared/meshes here)")
    for fname in sorted(os.listdir(folder)):
        stem = fname.rsplit(".", 1)[0]
        if fname == name or stem == name:
            ref = os.path.join(folder, "gt", fname + ".cos.npy")
            return os.path.join(folder, fname), (ref if os.path.exists(ref) else None)
    raise FileNotFoundError(f"no shared mesh called {name!r} in {folder}")


def load_case_mesh(name):
    """(label, mesh, path of its shared reference or None) for a shared mesh, a
    file or a hard scene of :mod:`objao.procedural`, without making a hard
    scene's reference (:func:`load_case` does)."""
    import trimesh

    from ..procedural import HARD_SCENES

    if name in HARD_SCENES:
        v, f = HARD_SCENES[name]()
        return name, trimesh.Trimesh(v, f, process=False), None
    path, ref_path = resolve_mesh(name)
    return os.path.basename(path), load_mesh(path), ref_path


def load_case(name, reference=None, cache="bench-cache"):
    """(label, mesh, reference array or None) for a shared mesh, a file or a hard
    scene of :mod:`objao.procedural` (whose reference, 2048 stratified rays, is
    made once and kept in ``cache``)."""
    from ..api import ambient_occlusion
    from ..procedural import HARD_SCENES

    label, mesh, ref_path = load_case_mesh(name)
    if name in HARD_SCENES:
        ref_path = reference or os.path.join(cache, f"{name}.ref2048.npy")
        if not os.path.exists(ref_path):
            os.makedirs(os.path.dirname(os.path.abspath(ref_path)), exist_ok=True)
            np.save(ref_path, ambient_occlusion(mesh, method="raytrace", rays=2048, seed=2048))
        return label, mesh, np.load(ref_path)
    if reference is not None:
        ref_path = reference
    return label, mesh, (np.load(ref_path) if ref_path else None)


def error_stats(ao, reference):
    """MAE, 95th percentile of |error| and mean error (bias) against a reference."""
    err = np.asarray(ao, np.float64) - np.asarray(reference, np.float64)
    return float(np.abs(err).mean()), float(np.percentile(np.abs(err), 95)), float(err.mean())


def timed(fn, *args, **kwargs):
    """``(fn(*args, **kwargs), seconds)``, wall clock."""
    t0 = time.perf_counter()
    result = fn(*args, **kwargs)
    return result, time.perf_counter() - t0


def median_time(fn, repeats):
    """Median wall-clock seconds of ``repeats`` calls of ``fn()``."""
    return statistics.median(timed(fn)[1] for _ in range(repeats))


def positive_int(text):
    """An argparse type: an integer >= 1."""
    return _integer(text, 1, "a positive integer")


def count(text):
    """An argparse type: an integer >= 0."""
    return _integer(text, 0, "an integer >= 0")


def _integer(text, least, what):
    try:
        value = int(text)
    except ValueError:
        value = least - 1
    if value < least:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return value


class Column:
    """One column of a printed table: the row's key, a title, a width and a
    format for floats (ints and strings print as they are)."""

    def __init__(self, key, title=None, width=None, fmt=".4f", align=">"):
        self.key = key
        self.title = key if title is None else title
        self.width = max(len(self.title), width or 0)
        self.fmt = fmt
        self.align = align

    def cell(self, row):
        v = row.get(self.key, "")
        text = format(v, self.fmt) if isinstance(v, float) else str(v)
        return format(text, f"{self.align}{self.width}")


class Table:
    """Rows printed as they come, under a header printed once; ``out`` None
    prints nothing."""

    def __init__(self, columns, out):
        self.columns = columns
        self.out = out
        self._started = False

    def header(self):
        return "  ".join(format(c.title, f"{c.align}{c.width}") for c in self.columns)

    def line(self, row):
        return "  ".join(c.cell(row) for c in self.columns)

    def add(self, row):
        if self.out is None:
            return
        if not self._started:
            print(self.header(), file=self.out, flush=True)
            self._started = True
        print(self.line(row), file=self.out, flush=True)

    def print(self, rows):
        for row in rows:
            self.add(row)


def print_summary(row, out, width=28):
    """A one-row result, one ``key: value`` line per column."""
    if out is None:
        return
    for k, v in row.items():
        print(f"{k:>{width}}: {v:.5g}" if isinstance(v, float) else f"{k:>{width}}: {v}",
              file=out)


def write_rows(rows, csv_path=None, json_path=None):
    """Rows (dicts) to CSV, with the union of their keys as columns, and JSON."""
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    if csv_path:
        with open(csv_path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(rows)
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(rows, fh, indent=1)


def add_output_arguments(parser, csv_default):
    """``--csv`` (with this study's default name) and ``--json``."""
    parser.add_argument("--csv", default=csv_default,
                        help=f"CSV output (default {csv_default})")
    parser.add_argument("--json", default=None, help="JSON output, optional")


def write_outputs(rows, args, also=()):
    """The study's rows to ``args.csv`` (and ``args.json``), and say so."""
    write_rows(rows, args.csv, args.json)
    written = [args.csv] + ([args.json] if args.json else []) + list(also)
    print("wrote " + ", ".join(written))
