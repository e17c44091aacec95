"""Instruction-level hot spots of one compiled function (2026-12-25, session 13).

``objao bench profile`` counts perf samples by function; this goes one level
down. It builds the solver for a mesh, finds the compiled functions whose
symbol holds ``NAME`` (numba's JIT engine, as the profile's perf map does),
records 20 solves with ``perf record``, takes the candidate with the most
samples, copies its machine code out of this process and disassembles it with
``objdump``, each instruction beside its sample count:

    python docs/results/walk_hot_spots.py elephant numba_parfor_gufunc [EPS]
    sort -rn /tmp/p/fn.annot | head -50

(``numba_parfor_gufunc`` is the walk's packet loop; ``REPEATS`` solves, default
20.) Needs perf (``perf_event_paranoid`` at most 2) and objdump.
"""
import collections
import ctypes
import os
import subprocess
import sys

import numpy as np
from objao.bench import profile as P
from objao.bench.common import load_case_mesh
from objao.hierarchical import HierarchicalAO
os.makedirs("/tmp/p", exist_ok=True)
name, mesh, _ = load_case_mesh(sys.argv[1])
target = sys.argv[2]          # substring of the symbol
eps = float(sys.argv[3]) if len(sys.argv) > 3 else 8.0
s = HierarchicalAO(np.asarray(mesh.vertices), np.asarray(mesh.faces), opening_eps=eps)
s.solve()
found = P.compiled_functions()
starts = sorted(found)
cand = [(a, found[a]) for a in starts if target in found[a] and "cpython" not in found[a] and "cfunc" not in found[a]]
print(len(cand), "candidates")
def fsize(a):
    i = starts.index(a)
    return min(starts[i + 1] - a, 1 << 20) if i + 1 < len(starts) else 1 << 16
if not cand:
    sys.exit(f"no compiled function's symbol holds {target!r}")
P.write_perf_map()
P.record_solves(s, int(os.environ.get("REPEATS", "20")), "/tmp/p/hot.data", hz=4000)
out = subprocess.run(["perf", "script", "-i", "/tmp/p/hot.data", "-F", "ip"], capture_output=True, text=True).stdout
ips = [int(x, 16) for x in out.split()]
total = len(ips)
best = None
for a, sy in cand:
    sz = fsize(a)
    if sz >= (1 << 20):
        continue
    c = sum(1 for ip in ips if a <= ip < a + sz)
    if best is None or c > best[0]:
        best = (c, a, sy, sz)
_, a0, sym, size = best
open("/tmp/p/fn.bin", "wb").write(ctypes.string_at(a0, size))
inside = collections.Counter(ip - a0 for ip in ips if a0 <= ip < a0 + size)
print(f"{sym[:80]} size {size} samples in fn {sum(inside.values())} of {total}")
dis = subprocess.run(["objdump", "-D", "-b", "binary", "-mi386:x86-64", "--no-show-raw-insn", "/tmp/p/fn.bin"],
                     capture_output=True, text=True).stdout
with open("/tmp/p/fn.annot", "w") as fh:
    for line in dis.splitlines():
        parts = line.split(":", 1)
        try:
            off = int(parts[0].strip(), 16)
        except ValueError:
            continue
        fh.write(f"{inside.get(off, 0):6d} {line}\n")
print("wrote /tmp/p/fn.annot")
