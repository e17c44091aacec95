"""``objao bench profile``: where a solve's time goes, by compiled function,
from the CPU's own samples (Linux ``perf``).

The cost floor (``objao bench cost-floor``) leaves parts of the walk out and
times what remains; but LLVM then also drops the code whose results nobody
reads any more (a far-field log that no replay reads loses its stores), so a
part's "saving" can hold more than the part. Sampling the running code has no
such bias. numba's compiled functions have no symbols ``perf`` can see, so
this study writes a perf map (``/tmp/perf-PID.map``: the start, size and name
of every compiled function in this process, from numba's JIT engine), attaches ``perf record`` to its own process once the solver is
built and compiled, runs ``repeats`` solves, and reads the samples back by
function. Functions that numba or LLVM inlined count in their caller: the
walk kernel's own share holds the traversal, the far-field and point-kernel
terms and the opening decisions that were inlined into it.

Needs ``perf`` on the PATH and leave to sample this process
(``/proc/sys/kernel/perf_event_paranoid`` at most 2).
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

from ..validation import cell_layout_argument
from .common import (Column, Table, add_output_arguments, load_case_mesh, positive_int,
                     write_outputs)

__all__ = ["function_name", "compiled_functions", "write_perf_map", "perf_available",
           "record_solves", "profile_solve", "add_arguments", "run"]

COMMAND = "profile"
HELP = ("where a solve's time goes, by compiled function: perf samples of repeated solves "
        "(Linux perf)")

DEFAULT_MESHES = ("elephant",)
SAMPLE_HZ = 2999

COLUMNS = (Column("mesh", width=16, align="<"), Column("function", width=40, align="<"),
           Column("share", "share of samples", fmt=".3f"),
           Column("ms_per_solve", "ms per solve", fmt=".2f"))

_PARFOR = "parfor_gufunc"
# numba's runtime: NRT_incref and NRT_decref (an array's reference count, an
# atomic increment or decrement each) and their few helpers, JIT code outside
# the engine's symbols; a quarter of the elephant's samples once (README,
# session 10)
_NRT_PREFIXES = ("NRT_", "nrt_")
_NRT_STUB_SIZE = 16
REFERENCE_COUNTS = "numba refcounts (NRT_incref, decref)"


def function_name(symbol):
    """A short, readable name for a sampled symbol: ``module.function`` of a
    numba function (``solver.exact_lanes.exact_terms``), ``parallel loop`` for the
    body of a ``prange`` (the walk's packet loop), else ``None`` (not compiled
    by numba)."""
    if _PARFOR in symbol:
        return "parallel loop"
    if symbol.startswith(_NRT_PREFIXES):
        return REFERENCE_COUNTS
    if not symbol.startswith("_ZN"):
        return None
    # numba mangles a qualified name as _ZN, then <length><name> for each of
    # its parts, then B<n><hash>... and E<argument types>
    parts, i = [], 3
    while i < len(symbol) and symbol[i].isdigit():
        k = i
        while k < len(symbol) and symbol[k].isdigit():
            k += 1
        length = int(symbol[i:k])
        parts.append(symbol[k:k + length])
        i = k + length
    if parts and parts[0] == "cpython":
        parts = parts[1:]
    if parts and parts[0] == "objao":
        parts = parts[1:]
    return ".".join(parts) or None


def compiled_functions():
    """``{address: symbol}`` of every function numba has compiled or loaded
    from its cache in this process (its JIT engine's defined symbols; the
    environments, data not code, left out)."""
    from numba.core.registry import cpu_target

    engine = cpu_target.target_context.codegen()._engine
    found = {}
    for name in list(getattr(engine, "_defined_symbols", ())):
        if not name.startswith("_ZN") or "NumbaEnv" in name:
            continue
        address = engine.get_function_address(name)
        if address:
            found[int(address)] = name
    found.update(_runtime_functions())
    return found


def _runtime_functions():
    """``{address: symbol}`` of numba's runtime functions (NRT_incref, ...)."""
    try:
        from numba.core.runtime import nrt

        library = nrt.rtsys._library  # compiled when the first kernel ran
        names = [f.name for f in library._final_module.functions if not f.is_declaration]
        found = {}
        for name in names:
            address = library.get_pointer_to_function(name)
            if address and name.startswith(_NRT_PREFIXES):
                found[int(address)] = name
        return found
    except (AttributeError, ImportError, RuntimeError):
        return {}  # another numba's runtime: its functions count as "other"


def write_perf_map(path=None):
    """Write the perf map of this process's compiled functions (``perf``
    reads ``/tmp/perf-PID.map``): one line per function, its start, its size
    (up to the next function's start, at most 1 MiB; numba's runtime
    functions at most 16 bytes) and its symbol. A perf
    attached to a running process looks the map up by each thread's id, so
    the same map is written for every thread alive now (the numba threads
    too). Returns the paths written and the number of functions."""
    found = compiled_functions()
    starts = sorted(found)
    lines = []
    for k, start in enumerate(starts):
        end = starts[k + 1] if k + 1 < len(starts) else start + 4096
        size = min(end - start, 1 << 20)
        if found[start].startswith(_NRT_PREFIXES):
            size = min(size, _NRT_STUB_SIZE)
        lines.append(f"{start:x} {size:x} {found[start]}\n")
    if path is not None:
        paths = [path]
    else:
        try:
            ids = sorted({os.getpid()} | {int(t) for t in os.listdir("/proc/self/task")})
        except OSError:
            ids = [os.getpid()]
        paths = [f"/tmp/perf-{i}.map" for i in ids]
    for p in paths:
        with open(p, "w") as fh:
            fh.writelines(lines)
    return paths, len(starts)


def record_solves(solver, repeats, data_path, hz=SAMPLE_HZ):
    """``repeats`` solves of ``solver`` (each walked afresh) under ``perf
    record`` of this process at ``hz``, its samples into ``data_path``.
    Returns the mean wall time of a solve, in seconds."""
    recorder = subprocess.Popen(["perf", "record", "-q", "-F", str(hz), "-p", str(os.getpid()),
                                 "-o", data_path],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)  # perf attaches to every thread before the first solve
    start = time.perf_counter()
    for _ in range(repeats):
        solver._last = None  # else the same positions give the last result back
        solver.solve()
    wall = (time.perf_counter() - start) / repeats
    recorder.send_signal(signal.SIGINT)
    recorder.wait()
    return wall


def _stub_at(symbol, stubs):
    """The runtime stub (of ``{address: name}``) that a raw sampled address
    such as ``0x00007f57dee0e059`` lies in, else None."""
    if not symbol.startswith("0x"):
        return None
    try:
        address = int(symbol, 16)
    except ValueError:
        return None
    starts = sorted(stubs)
    for k, start in enumerate(starts):
        end = min(starts[k + 1] if k + 1 < len(starts) else start + _NRT_STUB_SIZE,
                  start + 2 * _NRT_STUB_SIZE)
        if start <= address < end:
            return stubs[start]
    return None


def perf_available():
    """Whether ``perf`` is on the PATH and may sample this user's processes."""
    if shutil.which("perf") is None:
        return False
    try:
        with open("/proc/sys/kernel/perf_event_paranoid") as fh:
            return int(fh.read().strip()) <= 2
    except (OSError, ValueError):
        return False


def _report(data_path):
    """(symbol, share of samples) from ``perf report`` of ``data_path``."""
    text = subprocess.run(["perf", "report", "-i", data_path, "--sort", "sym", "--stdio",
                           "-F", "overhead,sym"], capture_output=True, text=True,
                          check=True).stdout
    out = []
    for line in text.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+\[\.\]\s+(\S+)", line)
        if m:
            out.append((m.group(2), float(m.group(1)) / 100.0))
    return out


def profile_solve(mesh, eps=None, repeats=20, name=None, out=sys.stdout, cell_layout=None):
    """Rows ``{mesh, function, share, ms_per_solve}``: the share of the CPU
    samples of ``repeats`` solves of ``mesh`` (after one to build and compile)
    in each compiled function, the rest (Python, numpy, the threads' waits)
    summed in one row, and each share times the mean solve's wall time.
    ``eps`` and ``cell_layout``: the solver's own where None."""
    import numpy as np

    from ..hierarchical import HierarchicalAO

    if not perf_available():
        raise RuntimeError("objao bench profile needs Linux perf, allowed to sample this "
                           "process (perf_event_paranoid <= 2)")
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    settings = {} if eps is None else {"opening_eps": eps}
    if cell_layout is not None:
        settings["cell_layout"] = cell_layout
    solver = HierarchicalAO(vertices, faces, **settings)
    solver.solve()
    map_paths, _ = write_perf_map()
    # perf leaves the runtime's stubs unnamed (their code lies outside the
    # regions it maps to the JIT's symbols): their sampled addresses are
    # matched here
    stubs = _runtime_functions()
    with tempfile.TemporaryDirectory() as tmp:
        data = os.path.join(tmp, "perf.data")
        wall = record_solves(solver, repeats, data)
        samples = _report(data)
    for path in map_paths:
        os.remove(path)
    shares = {}
    for symbol, share in samples:
        fn = function_name(_stub_at(symbol, stubs) or symbol) or "other (Python, numpy, waits)"
        shares[fn] = shares.get(fn, 0.0) + share
    rows = [{"mesh": name or "mesh", "function": fn, "share": share,
             "ms_per_solve": share * wall * 1e3}
            for fn, share in sorted(shares.items(), key=lambda kv: -kv[1])]
    Table(COLUMNS, out).print(rows)
    return rows


def add_arguments(parser):
    parser.add_argument("--mesh", nargs="+", default=list(DEFAULT_MESHES),
                        help=f"shared mesh names, hard scenes or files (default: "
                             f"{' '.join(DEFAULT_MESHES)})")
    parser.add_argument("--eps", type=float, default=None,
                        help="opening_eps (default: the solver's)")
    parser.add_argument("--cells", type=cell_layout_argument, default=None, metavar="RxS",
                        help="cell layout, RINGSxSECTORS or auto (default: the solver's own)")
    parser.add_argument("--repeats", type=positive_int, default=20,
                        help="solves sampled (default 20)")
    add_output_arguments(parser, "profile.csv")


def run(args):
    rows = []
    for mesh_name in args.mesh:
        name, mesh, _ = load_case_mesh(mesh_name)
        if args.cells is not None:
            name = f"{name} {args.cells[0]}x{args.cells[1]}"
        rows += profile_solve(mesh, eps=args.eps, repeats=args.repeats, name=name,
                              cell_layout=args.cells)
    write_outputs(rows, args)
    return rows
