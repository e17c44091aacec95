"""``objao bench simd``: which of the walks' loops over lanes became SIMD code.

The packet walk's lane loops (:mod:`objao.solver.lanes`, and those of the
inside test and the offset search, :mod:`objao.solver.winding` and
:mod:`objao.solver.segments`) are written without branches so that LLVM
turns them into packed instructions. This study compiles them and counts, in
each numba kernel's assembly, the packed double-precision instructions
(``...pd``) on ymm (AVX, 4 lanes) and zmm (AVX-512, 8 lanes) registers, the
packed single-precision ones (``...ps``, most of them moves and zeroing), and
the scalar double ones (``...sd``) beside them.

numba gives no assembly for a kernel loaded from its disk cache (and does not
compile the kernels a cached caller calls), so the kernels are compiled in a
child process whose ``NUMBA_CACHE_DIR`` is a new, empty folder: ``--warm
solve`` compiles them by one real solve of a small mesh (every kernel the
hierarchy method runs, about a minute), ``--warm lanes`` only the occlusion
walk's decision and far-field loops, called once with the argument types the
walk gives them (seconds). numba compiles for the CPU it runs on, so the
counts are this machine's (no zmm without AVX-512).
"""
import json
import os
import re
import subprocess
import sys
import tempfile

from .common import Column, Table, add_output_arguments, write_outputs

__all__ = ["KERNEL_MODULES", "WARM_UPS", "instruction_counts", "inspect_kernels",
           "compile_and_inspect", "simd_study", "add_arguments", "run"]

COMMAND = "simd"
HELP = "packed (SIMD) instructions in the assembly of the walks' lane loops, per kernel"

KERNEL_MODULES = ("objao.solver.lanes", "objao.solver.exact_lanes", "objao.solver.deposits",
                  "objao.solver.winding",
                  "objao.solver.segments", "objao.solver.walk")
WARM_UPS = ("solve", "lanes")

_INSTRUCTION = re.compile(r"^\s+([a-z][a-z0-9]*)\b([^\n]*)$", re.M)

COLUMNS = (Column("module", width=20, align="<"), Column("kernel", width=24, align="<"),
           Column("instructions"), Column("packed_double_ymm", "pd ymm"),
           Column("packed_double_zmm", "pd zmm"), Column("packed_single", "ps ymm/zmm"),
           Column("scalar_double", "sd xmm"), Column("signatures"))


def instruction_counts(asm):
    """Counts of instructions in AT&T assembly text: all, packed double on ymm
    and on zmm registers, packed single on either, scalar double."""
    counts = {"instructions": 0, "packed_double_ymm": 0, "packed_double_zmm": 0,
              "packed_single": 0, "scalar_double": 0}
    for mnemonic, operands in _INSTRUCTION.findall(asm):
        if mnemonic.startswith(".") or operands.lstrip().startswith(":"):
            continue
        counts["instructions"] += 1
        zmm, ymm = "%zmm" in operands, "%ymm" in operands
        if mnemonic.endswith("pd") and zmm:
            counts["packed_double_zmm"] += 1
        elif mnemonic.endswith("pd") and ymm:
            counts["packed_double_ymm"] += 1
        elif mnemonic.endswith("ps") and (ymm or zmm):
            counts["packed_single"] += 1
        elif mnemonic.endswith("sd") and "%xmm" in operands and not (ymm or zmm):
            counts["scalar_double"] += 1
    return counts


def _dispatchers(module):
    """(name, dispatcher) of the numba kernels defined in ``module`` (not those it
    imports), and of those it keeps in a dict (the walk's measurement builds)."""
    from numba.core.dispatcher import Dispatcher

    def own(fn):
        return isinstance(fn, Dispatcher) and fn.py_func.__module__ == module.__name__

    out = []
    for name, value in vars(module).items():
        if own(value):
            out.append((name, value))
        elif isinstance(value, dict):
            out += [(f"{name}[{k}]", fn) for k, fn in value.items() if own(fn)]
    return out


def inspect_kernels(modules=KERNEL_MODULES):
    """A row per kernel of ``modules`` compiled in this process: its signatures
    and the instruction counts of their assembly, summed. Kernels loaded from
    numba's disk cache have no assembly and are left out."""
    import importlib

    rows = []
    for module_name in modules:
        module = importlib.import_module(module_name)
        for name, fn in _dispatchers(module):
            sigs = list(fn.signatures)
            if not sigs:
                continue
            total = None
            for sig in sigs:
                counts = instruction_counts(fn.inspect_asm(sig) or "")
                total = counts if total is None else {k: total[k] + counts[k] for k in total}
            if not total["instructions"]:
                continue  # loaded from a cache: nothing to count
            rows.append({"module": module_name.rsplit(".", 1)[-1], "kernel": name,
                         "signatures": len(sigs), **total})
    return rows


def _warm_solve():
    import trimesh

    from ..api import ambient_occlusion

    ambient_occlusion(trimesh.creation.icosphere(subdivisions=3), method="hierarchy")


def _warm_lanes():
    # the arguments as the walk makes them (objao.solver.walk): the lane block,
    # the stack's weights, int64 counts and codes, float64 scalars, a node's
    # far-field coefficients as the 12-tuple of node_term_coefficients
    import numpy as np

    from ..kernels import node_term_coefficients
    from ..solver import lanes
    from ..solver.packets import LANES

    ln = lanes.lane_block()
    weights = np.zeros(4 * LANES)
    count = np.zeros(LANES, dtype=np.int64)
    lanes.decide_node(ln, weights, 0, count, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, lanes.MIXED, 0, 0.0,
                      np.array([[0.0, 0.0, 0.0, 0.5, 0.5, 0.5]]), 0)
    lanes.decide_triangle(ln, count, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, lanes.MIXED, np.int64(-1),
                          lanes.ALL_PIECES, 0.0, 0.0, 1.0, False)
    coeffs = node_term_coefficients(np.zeros((1, 9)), np.zeros((1, 3)), 0)
    lanes.far_terms(ln, coeffs, 1.0, 1.0, False, 0.0, 0)


_WARM = {"solve": _warm_solve, "lanes": _warm_lanes}


def child_main(argv):
    """In the child process (``python -m objao.bench._simd_child WARM
    [MODULE...]``): compile, inspect, print the rows as one line of JSON."""
    warm, modules = argv[0], argv[1:] or list(KERNEL_MODULES)
    _WARM[warm]()
    print(json.dumps(inspect_kernels(modules)))
    return 0


def compile_and_inspect(warm="solve", modules=KERNEL_MODULES, timeout=1800):
    """:func:`inspect_kernels` after compiling the kernels afresh, in a child
    process with an empty numba cache (``warm``: ``"solve"`` or ``"lanes"``)."""
    if warm not in _WARM:
        raise ValueError(f"warm must be one of {', '.join(WARM_UPS)}, got {warm!r}")
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        raise RuntimeError("objao bench simd counts compiled code: unset NUMBA_DISABLE_JIT")
    with tempfile.TemporaryDirectory(prefix="objao-simd-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        done = subprocess.run([sys.executable, "-m", "objao.bench._simd_child", warm, *modules],
                              env=env, capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"compiling the kernels failed: {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def simd_study(warm="solve", out=sys.stdout):
    """The lane kernels compiled afresh, a row per kernel (printed as a table)."""
    rows = compile_and_inspect(warm)
    Table(COLUMNS, out).print(rows)
    return rows


def add_arguments(parser):
    parser.add_argument("--warm", choices=WARM_UPS, default="solve",
                        help="what compiles the kernels: one real solve of a small mesh "
                             "(solve, default: every lane kernel) or only the walk's decision "
                             "and far-field loops (lanes: seconds)")
    add_output_arguments(parser, "simd.csv")


def run(args):
    rows = simd_study(args.warm, out=sys.stdout)
    write_outputs(rows, args)
    return rows
