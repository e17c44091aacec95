"""objao._numba: the inliner's shared copies change how long numba compiles,
never what it compiles."""
import json
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from objao import _numba
from objao.kernels import atan2_nonnegative

# one lane block and triangle, made the same way in each child process
_CHILD = r"""
import json, sys
import numpy as np
from objao import _numba
from objao.solver import exact_lanes, lanes
rng = np.random.default_rng(7)
ln = lanes.lane_block()
L = lanes.LANES
ln[:] = rng.normal(size=ln.shape)
n = np.sqrt(sum(ln[r * L:(r + 1) * L] ** 2 for r in (lanes.N_X, lanes.N_Y, lanes.N_Z)))
for r in (lanes.N_X, lanes.N_Y, lanes.N_Z):
    ln[r * L:(r + 1) * L] /= n
ln[lanes.TRI_W * L:(lanes.TRI_W + 1) * L] = rng.uniform(0.1, 1.0, L)
ln[lanes.FAR * L:(lanes.FAR + 1) * L] = rng.uniform(0.0, 0.9, L)
ln[lanes.TOTAL * L:(lanes.TOTAL + 1) * L] = 0.0
corners = rng.normal(size=(1, 3, 3)) * 2.0
few = ln.copy()
exact_lanes.exact_terms(ln, corners, 0, 1.0, False, 0.0, 0, lanes.LANES)
exact_lanes.exact_terms(few, corners, 0, 1.0, False, 0.0, 0, 2)
twice = {}
if sys.argv[1:] == ["call"]:
    # a default call (two closed parts, one inside the other: the inside test
    # runs too), then every objao kernel compiled for more than one signature
    import numba, trimesh, objao
    outer = trimesh.creation.icosphere(subdivisions=2)
    inner = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    objao.ambient_occlusion(trimesh.util.concatenate([outer, inner]))
    for name, module in list(sys.modules.items()):
        if name.startswith("objao"):
            for key, obj in vars(module).items():
                if isinstance(obj, numba.core.registry.CPUDispatcher) and len(obj.signatures) > 1:
                    twice[name + "." + key] = [str(sig) for sig in obj.signatures]
# reference counts left in the walk's loops: each NRT_incref is an atomic
# increment (and its decref another), a fifth of a solve's time when a view
# or a record's array was made at every node
counted = {}
if sys.argv[1:] == ["call"]:
    import re
    from objao.solver import lanes as lane_kernels, segments, walk
    def increfs(ir, name, repeated=False):
        # NRT_incref calls in the named functions' definitions; ``repeated``:
        # only those of a pointer counted already (the walk counts each of
        # its arguments once as it starts, outside its loops)
        total = 0
        for m in re.finditer(r'define [^\n]*@"?[^"(\s]*' + name + r'[^"(\s]*"?\(.*?\n}\n', ir,
                             re.S):
            pointers = re.findall(r'call void @NRT_incref\(ptr ([^)]*)\)', m.group(0))
            total += len(pointers) - (len(set(pointers)) if repeated else 0)
        return total
    for dispatcher in walk._walk_kernel.values():
        for ir in dispatcher.inspect_llvm().values():
            counted["walk loop"] = increfs(ir, "numba_parfor_gufunc", repeated=True)
    # (decide_node and decide_triangle are inlined into the walk's loop,
    # which the first count covers)
    from objao.solver import exact_lanes
    for module, kernel in ((lane_kernels, "far_terms"), (lane_kernels, "point_terms"),
                           (exact_lanes, "exact_terms"), (lane_kernels, "fan_lanes"),
                           (lane_kernels, "count_exact")):
        dispatcher = getattr(module, kernel)
        for ir in dispatcher.inspect_llvm().values():
            counted[kernel] = increfs(ir, kernel)
    for ir in segments._segments_met.inspect_llvm().values():
        counted["_segments_met"] = increfs(ir, "_segments_met")
    # the loop over a lane's logged exact deposits: each array counted once,
    # as it starts, not again at every deposit
    from objao.solver import deposits
    for ir in deposits.replay_exact.inspect_llvm().values():
        counted["replay_exact loop"] = increfs(ir, "replay_exact", repeated=True)
    # the loops over a lane's far entries wider than one ring: an array made in
    # one branch was counted down and up again at every point of the loop after it
    for ir in deposits._replay_wide.inspect_llvm().values():
        counted["_replay_wide loops"] = increfs(ir, "_replay_wide", repeated=True)
    # the wide deposit, called at every exact polygon wider than one cell
    from objao.kernels import polygon_cells
    for ir in polygon_cells.deposit_wide_polygon.inspect_llvm().values():
        counted["deposit_wide_polygon"] = increfs(ir, "deposit_wide_polygon")
print(json.dumps({"shared": _numba.share_inline_copies(), "twice": twice, "counted": counted,
                  "all": ln.tobytes().hex(), "few": few.tobytes().hex()}))
"""


def _compiled_in_child(tmp_path, shared, call=False):
    """exact_terms (the lane kernel with the deepest inlining: its lanes'
    term, four edge terms, an arctangent each) compiled from an empty cache
    in a process of its own, with or without the shared copies; with
    ``call``, then a default ``ambient_occlusion`` call."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / ("shared" if shared else "plain")))
    env[_numba.SHARED_COPIES_VARIABLE] = "1" if shared else "0"
    env.pop("NUMBA_DISABLE_JIT", None)
    out = subprocess.run([sys.executable, "-c", _CHILD] + (["call"] if call else []), env=env,
                         capture_output=True, text=True, check=True, timeout=900)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(os.environ.get("NUMBA_DISABLE_JIT") == "1", reason="compiles kernels")
def test_shared_copies_compile_the_same_kernel(tmp_path):
    """Also: a new user's first call compiles each kernel once, and its walk
    counts no references in its loops (below). A constant
    argument (``Literal[int]``, ``Literal[bool]``) or a strided view where
    other calls pass arrays makes numba compile a callee again, seconds each
    time (the first call with an empty cache is about 60-70 s on 2 cores)."""
    shared = _compiled_in_child(tmp_path, True, call=True)
    plain = _compiled_in_child(tmp_path, False)
    assert shared["twice"] == {}
    # and no reference counted inside the walk's packet loop, in the lane
    # kernels it calls at every node and triangle (a row view such as
    # boxes[node] passed to a call, or a record's array read in the loop,
    # brings an atomic increment and decrement there), in the loops over a
    # lane's exact deposits (an inlined deposit that calls another kernel
    # keeps its copies' counts), in the wide far entries' loops or in the wide deposit
    assert len(shared["counted"]) == 10
    assert shared["counted"] == {name: 0 for name in shared["counted"]}
    assert shared["shared"] and not plain["shared"]
    # every lane's term and running total to the last bit, down both paths
    # (all sixteen lanes in the SIMD loop; lane by lane for few lanes)
    assert shared["all"] == plain["all"]
    assert shared["few"] == plain["few"]
    values = np.frombuffer(bytes.fromhex(shared["all"]), dtype=np.float64)
    assert np.isfinite(values).all()


def test_shared_copies_in_place_where_numba_is_laid_out_for_them():
    from numba.core import inline_closurecall as inliner
    if os.environ.get(_numba.SHARED_COPIES_VARIABLE) == "0":
        pytest.skip("turned off in this environment")
    expected = hasattr(inliner.InlineWorker, "inline_ir")
    assert _numba.share_inline_copies() is expected
    if expected:
        assert getattr(inliner.InlineWorker.inline_ir, "_objao_shared_copies", False)
        # a second call installs nothing twice
        wrapped = inliner.InlineWorker.inline_ir
        assert _numba.share_inline_copies()
        assert inliner.InlineWorker.inline_ir is wrapped


def _square(x):
    return x * x


_square_inlined = numba.njit(inline="always")(_square)


@numba.njit
def _outside_objao(y, x):
    # another module's inlined function beside objao's, in one caller
    return _square_inlined(atan2_nonnegative(y, x))


def test_other_modules_inline_as_before():
    """A caller outside objao inlining its own function and an objao one:
    numba's own copies for the first, the shared ones for the second, and
    both give the plain-Python value."""
    ys = np.array([0.0, 0.5, 1.0, 3.0, 1e-9])
    xs = np.array([1.0, -0.5, 0.0, 2.0, -1.0])
    for y, x in zip(ys, xs):
        assert _outside_objao(y, x) == pytest.approx(np.arctan2(y, x) ** 2, rel=1e-12,
                                                     abs=1e-15)
