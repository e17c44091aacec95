"""Mutation check: does the suite fail when the code is wrong in a known way?

Each mutant below patches a temporary copy of the package (never the working
tree), then a fast subset of the tests runs against that copy; a mutant is
caught by the tests that fail. The target (issue 20): every mutant caught by
at least two tests.

    python tests/mutants.py                  # all mutants, a table at the end
    python tests/mutants.py --only exact-x0.85 clip-flipped
    python tests/mutants.py --check          # only: does every anchor still match?
    python tests/mutants.py --require 2      # exit 1 unless each is caught twice
    python tests/mutants.py --report out.md  # the table, also as a file

Not part of the default test run (pytest collects test_*.py only). About 40
minutes on 2 cores: kernels are compiled again for mutants of compiled code.

When the code moves (the solver becoming a package, a new walk), re-point the
anchors in MUTANTS: each is (file in the package: its path there, such as
"solver/walk.py", or a file name found once in it; the exact text replaced;
its replacement); the text must occur exactly once in that file, and
``--check`` says which no longer do.
"""
import argparse
import ast
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ElementTree

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PACKAGE = "objao"

# ---------------------------------------------------------------------------
# The anchors: name -> [(file, exact text, replacement), ...]
# ---------------------------------------------------------------------------

# where each method's AO is final: 1 - AO is scaled there
_HIER_FINAL = "        result = ao if not bent_normals else (\n"           # hierarchical.py
_EXACT_FINAL = ("            ao = combine_cells(solve(VIS_SUM))\n"          # api.py, "sum"
                "    else:\n"
                "        solver = HierarchicalAO(")
_RAYS_FINAL = "        out[i] = 1.0 - occluded / rays\n"
# scene/receiving.py
_SCENE_FINAL = ("            self.ao = combine_cells(saturated_occlusion(self.cover, capacity),\n"
                "                                    dequantized(self.winding))\n")
_HBAO_FINAL = "            ao = 1.0 - occlusion / directions\n"


def _scaled(s):
    """The four AO methods and HBAO with their occlusion scaled by s, in the
    final combination of each (1 - AO becomes s (1 - AO), clamped)."""
    return {
        # HierarchicalAO.solve (what method="hierarchy" runs), every visibility
        f"hierarchy-x{s}": [("hierarchical.py", _HIER_FINAL,
                             f"        ao = np.clip(1.0 - {s} * (1.0 - ao), 0.0, 1.0)"
                             f".astype(np.float32)\n" + _HIER_FINAL)],
        # method="exact" with its default visibility, the plain sum
        f"exact-x{s}": [("api.py", _EXACT_FINAL, _EXACT_FINAL.replace(
            "solve(VIS_SUM))\n", f"solve(VIS_SUM))\n            ao = 1.0 - {s} * (1.0 - ao)\n"))],
        f"raytrace-x{s}": [("raytrace.py", _RAYS_FINAL,
                            f"        out[i] = 1.0 - {s} * occluded / rays\n")],
        f"scene-x{s}": [("scene/receiving.py", _SCENE_FINAL, _SCENE_FINAL +
                         f"            self.ao = np.clip(1.0 - {s} * (1.0 - self.ao), 0.0, "
                         f"1.0).astype(np.float32)\n")],
        f"hbao-x{s}": [("screenspace.py", _HBAO_FINAL,
                        f"            ao = 1.0 - {s} * occlusion / directions\n")],
    }


# The exact clipped triangle lives twice: triangle_form_factor (the exact
# method, and clip_triangle_to_hemisphere for every cell deposit of a clipped
# polygon) and the walk's branch-free copy over a packet's lanes
# (solver/exact_lanes.py exact_terms). A mutant of the exact triangle changes both,
# as it changed the one function that both used when it was written.
_FORM_FACTORS = "kernels/form_factors.py"
_LANES = "solver/lanes.py"
_EXACT_LANES = "solver/exact_lanes.py"

MUTANTS = {
    **_scaled(0.85),
    **_scaled(1.15),
    # the hemisphere clip of an exact triangle: the crossing at 1 - t
    "clip-flipped": [
        (_FORM_FACTORS, "            t = hi / (hi - hj)\n", "            t = hj / (hj - hi)\n"),
        (_EXACT_LANES, "        t01 = h0 / (h0 - h1)\n"
                 "        t12 = h1 / (h1 - h2)\n"
                 "        t20 = h2 / (h2 - h0)\n",
         "        t01 = h1 / (h1 - h0)\n"
         "        t12 = h2 / (h2 - h1)\n"
         "        t20 = h0 / (h0 - h2)\n")],
    # no clip at all: the edge formula on the whole straddling triangle (the
    # walk's copy: every corner taken as above once any is; its cell deposits
    # keep the clipped polygon)
    "clip-dropped": [
        (_FORM_FACTORS,
         "    count = clip_triangle_to_hemisphere(tri, nx, ny, nz, poly)\n"
         "    if count < 3:\n",
         "    for i in range(3):\n"
         "        for k in range(3):\n"
         "            poly[i, k] = tri[i, k]\n"
         "    count = 3\n"
         "    if count < 3:\n"),
        (_EXACT_LANES, "        a0 = h0 > 0.0\n        a1 = h1 > 0.0\n        a2 = h2 > 0.0\n",
         "        a0 = (h0 > 0.0) | (h1 > 0.0) | (h2 > 0.0)\n        a1 = a0\n        a2 = a0\n")],
    # cells not capped at their share: the single-pass sum again (the walks,
    # the exact sum, a scene, a skinned frame's kept and walked covers)
    "saturation-dropped": [
        ("solver/common.py",
         "        total += cov[row, c] if cov[row, c] < capacity[c] else capacity[c]\n",
         "        total += cov[row, c]\n"),
        ("solver/sums.py",
         "            occlusion += min(total[v, c] * QUANTUM, capacity[c])\n",
         "            occlusion += total[v, c] * QUANTUM\n"),
        ("scene/receiving.py",
         "            saturated = np.minimum(dequantized(self.cover), capacity)\n",
         "            saturated = dequantized(self.cover)\n"),
        ("piece_frames.py", "        saturated = np.minimum(cover, capacity)\n",
         "        saturated = cover\n")],
    # buried receivers left open
    "inside-test-dropped": [
        ("solver/winding.py",
         "    return np.clip((hi - np.asarray(winding)) / (hi - lo), 0.0, 1.0)\n",
         "    return np.ones(np.shape(winding))\n")],
    # far-field node terms 30 % weak (the hierarchy's own approximation)
    "far-field-x0.7": [
        (_LANES, "        v = (projected_area_from(coeffs, ux, uy, uz, two_sided) * cos_r * "
                 "(inv_pi * inv_d * inv_d)\n",
         "        v = 0.7 * (projected_area_from(coeffs, ux, uy, uz, two_sided) * cos_r * "
         "(inv_pi * inv_d * inv_d)\n")],
    # back faces occlude as front faces do (the exact triangles)
    "back-faces-counted": [
        (_FORM_FACTORS, "    if two_sided:\n        height = abs(height)\n",
         "    height = abs(height)\n"),
        (_EXACT_LANES, "    height = abs(height) if two_sided else height\n",
         "    height = abs(height)\n"),
        (_LANES, "    return (not two_sided) & (facing > 0.0)",
         "    return False & (facing > 0.0)")],
    # receivers pushed through a surface just above them (hierarchy): no
    # surface search, so the offset is never clamped
    "offset-clamp-dropped": [
        ("hierarchical.py",
         "                                      default_offset(vertices, self.offset), hits,\n",
         "                                      default_offset(vertices, self.offset), None,\n")],
    # rays uniform over the hemisphere instead of cosine-weighted (libigl's bias)
    "rays-uniform": [("raytrace.py", "            rad = math.sqrt(u)\n",
                      "            rad = math.sqrt(u * (2.0 - u))\n"),
                     ("raytrace.py", "            lz = math.sqrt(max(0.0, 1.0 - u))\n",
                      "            lz = 1.0 - u\n")],
    # max_distance ignored by the object-space methods (their falloff weight always 1)
    "falloff-ignored": [(_FORM_FACTORS, "    if mode == FALLOFF_NONE:\n        return 1.0\n",
                         "    if True:\n        return 1.0\n")],
    # bent normals from the covered directions instead of the open ones
    "bent-from-covered": [("kernels/cells.py",
                           "        open_share = 1.0 - (cov[row, c] / capacity[c] if cov[row, c] "
                           "< capacity[c] else 1.0)\n",
                           "        open_share = (cov[row, c] / capacity[c] if cov[row, c] "
                           "< capacity[c] else 1.0)\n")],
}

# the fast subset each mutant runs against (about 2 minutes on 2 cores)
SUBSET = [
    "tests/test_kernels.py", "tests/test_api.py", "tests/test_hard_cases.py",
    "tests/test_properties.py", "tests/test_scene.py", "tests/test_screenspace.py",
    "tests/test_hierarchy.py", "tests/test_bent_normals.py", "tests/test_bench.py",
    "tests/test_real_meshes.py",
]
# the largest mesh's tests take half a minute; the others cover the same checks
DESELECT = ["tests/test_real_meshes.py::test_raytrace_256_rays_within_0006[igea.ply]",
            "tests/test_real_meshes.py::test_hierarchy_against_the_references[igea.ply]"]
TIMEOUT_S = 1200


# ---------------------------------------------------------------------------

def _package_files(pkg_dir):
    for base, dirs, files in os.walk(pkg_dir):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in files:
            if f.endswith(".py"):
                yield os.path.join(base, f)


def _find(pkg_dir, name):
    """The package file a table entry names (a path, or a unique file name)."""
    path = os.path.join(pkg_dir, *name.split("/"))
    if os.path.exists(path):
        return path
    hits = [p for p in _package_files(pkg_dir) if os.path.basename(p) == name]
    if len(hits) != 1:
        raise LookupError(f"{name}: {len(hits)} files of that name in the package")
    return hits[0]


def check_anchors(pkg_dir, names):
    """(name, file, problem) for every anchor that does not occur exactly once."""
    problems = []
    for name in names:
        for file, old, _ in MUTANTS[name]:
            try:
                text = open(_find(pkg_dir, file)).read()
            except LookupError as exc:
                problems.append((name, file, str(exc)))
                continue
            count = text.count(old)
            if count != 1:
                problems.append((name, file, f"anchor found {count} times: {old.strip()[:60]!r}"))
    return problems


def _in_compiled_function(text, index):
    """Whether position ``index`` lies in a function decorated by a jit helper."""
    head = text[:index].split("\n")
    for k in range(len(head) - 1, -1, -1):
        line = head[k]
        if re.match(r"^(\s*)def \w", line):
            indent = len(line) - len(line.lstrip())
            j = k - 1
            while j >= 0 and head[j].strip().startswith("@"):
                if "jit" in head[j]:
                    return True
                j -= 1
            if indent == 0:
                return False
    return False


def _module_name(path, pkg_dir):
    """The module's dotted name inside the package: "api", "solver.walk",
    "kernels" (a package's ``__init__.py``), "" (the package itself)."""
    rel = os.path.splitext(os.path.relpath(path, pkg_dir))[0].split(os.sep)
    if rel[-1] == "__init__":
        rel = rel[:-1]
    return ".".join(rel)


def _imported_modules(path, pkg_dir, known):
    """The package's modules that the file at ``path`` imports from (relative or
    absolute imports; ``from .x import y`` also counts ``x.y`` when that is a
    module)."""
    name = _module_name(path, pkg_dir)
    is_package = os.path.basename(path) == "__init__.py"
    parts = name.split(".") if name else []
    here = parts if is_package else parts[:-1]  # the package the file is in
    out = set()
    for node in ast.walk(ast.parse(open(path).read(), path)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                if node.level - 1 > len(here):
                    continue  # above the package
                target = here[:len(here) - (node.level - 1)] + (
                    node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == PACKAGE:
                target = node.module.split(".")[1:]
            else:
                continue
            dotted = ".".join(target)
            if dotted in known:
                out.add(dotted)
            for alias in node.names:
                sub = ".".join(target + [alias.name])
                if sub in known:
                    out.add(sub)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                mod = alias.name.split(".")
                if mod[0] == PACKAGE and ".".join(mod[1:]) in known:
                    out.add(".".join(mod[1:]))
    return out


def _dependents(pkg_dir, module):
    """The package's compiled modules (and package ``__init__``s) that import,
    transitively, from ``module``: numba's cache of a caller is keyed by the
    caller's own source only, so a patched callee leaves theirs stale."""
    files = {_module_name(p, pkg_dir): p for p in _package_files(pkg_dir)}
    # compiled code reaches a caller through compiled modules and through the
    # re-exports of a package's __init__; a plain module (api.py) compiles
    # nothing, and what imports it calls no kernel through it
    carriers = {m for m, p in files.items()
                if os.path.basename(p) == "__init__.py" or "jit" in open(p).read()}
    imports = {m: _imported_modules(p, pkg_dir, files) for m, p in files.items()
               if m in carriers}
    out, todo = set(), [module]
    while todo:
        s = todo.pop()
        for m, deps in imports.items():
            if s in deps and m not in out and m != module:
                out.add(m)
                todo.append(m)
    return out


def _drop_caches(pkg_dir, modules):
    """Remove numba's cache files of the given modules (dotted names)."""
    files = {_module_name(p, pkg_dir): p for p in _package_files(pkg_dir)}
    for m in modules:
        path = files.get(m)
        if path is None:
            continue
        cache = os.path.join(os.path.dirname(path), "__pycache__")
        stem = os.path.splitext(os.path.basename(path))[0]
        if not os.path.isdir(cache):
            continue
        for f in os.listdir(cache):
            if f.endswith((".nbi", ".nbc")) and f.split(".")[0] == stem:
                os.remove(os.path.join(cache, f))


def apply(pkg_dir, name):
    """Patch the package copy at ``pkg_dir``; drop the numba caches that the
    patch makes stale (the patched module's and its compiled importers')."""
    stale = set()
    for file, old, new in MUTANTS[name]:
        path = _find(pkg_dir, file)
        text = open(path).read()
        if text.count(old) != 1:
            raise LookupError(f"{name}: anchor in {file} found {text.count(old)} times")
        index = text.index(old)
        if _in_compiled_function(text, index):
            module = _module_name(path, pkg_dir)
            stale |= {module} | _dependents(pkg_dir, module)
        with open(path, "w") as fh:
            fh.write(text[:index] + new + text[index + len(old):])
    _drop_caches(pkg_dir, stale)
    return stale


def run_subset(copy_root, tests, report_xml):
    """Run the tests against the package in ``copy_root``; (failed ids, seconds, note)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [copy_root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
        HYPOTHESIS_PROFILE="mutants", OBJAO_EXPECT_PACKAGE=os.path.join(copy_root, PACKAGE))
    shared = os.path.normpath(os.path.join(ROOT, "..", "shared"))
    if os.path.isdir(shared):
        # the bench finds ../shared from the package's place, which the copy has not
        env.setdefault("OBJAO_SHARED", shared)
    where = subprocess.run([sys.executable, "-c", f"import {PACKAGE}; print({PACKAGE}.__file__)"],
                           cwd=copy_root, env=env, capture_output=True, text=True)
    if not where.stdout.strip().startswith(os.path.join(copy_root, PACKAGE)):
        raise RuntimeError(f"the copy is not what gets imported: {where.stdout} {where.stderr}")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
           "-m", "not slow", "--rootdir", ROOT, "-c", os.path.join(ROOT, "setup.cfg"),
           f"--junitxml={report_xml}"]
    cmd += [os.path.join(ROOT, t) for t in tests]
    cmd += [f"--deselect={d}" for d in DESELECT]  # node ids, relative to the rootdir
    start = time.time()
    try:
        run = subprocess.run(cmd, cwd=copy_root, env=env, capture_output=True, text=True,
                             timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return None, time.time() - start, "timed out"
    seconds = time.time() - start
    if not os.path.exists(report_xml):
        # the run died (a mutant that makes a compiled kernel write out of its
        # bounds ends in a segfault): the failures it printed before dying are
        # still failures, counted from pytest's progress characters
        shown = [line.split("[")[0].strip() for line in run.stdout.splitlines()
                 if re.fullmatch(r"[.FEsxX]+\s*(\[\s*\d+%\])?", line.strip())]
        count = sum(line.count("F") + line.count("E") for line in shown)
        if run.returncode < 0 and count:
            return ([f"(failure {k + 1} before the crash)" for k in range(count)], seconds,
                    f"crashed with signal {-run.returncode} after {count} failures")
        return None, seconds, f"no report (exit {run.returncode}): {run.stdout[-500:]}"
    failed = []
    for case in ElementTree.parse(report_xml).getroot().iter("testcase"):
        if case.find("failure") is not None or case.find("error") is not None:
            file = case.get("classname", "").replace(".", "/")
            failed.append(f"{os.path.basename(file)}::{case.get('name')}")
    return failed, seconds, f"exit {run.returncode}"


def fresh_copy(base, name):
    dest = tempfile.mkdtemp(prefix=f"objao-mutant-{name}-")
    # copy2 keeps the sources' times, so numba's caches of untouched modules stay valid
    shutil.copytree(os.path.join(base, PACKAGE), os.path.join(dest, PACKAGE))
    shutil.copytree(os.path.join(base, "data"), os.path.join(dest, "data"))
    return dest


def _short(test):
    return test.replace("tests/", "").replace(".py::", "::")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", choices=sorted(MUTANTS), help="these mutants only")
    ap.add_argument("--check", action="store_true", help="check the anchors and stop")
    ap.add_argument("--require", type=int, default=0,
                    help="exit 1 unless every mutant is caught by at least this many tests")
    ap.add_argument("--report", help="also write the markdown table to this file")
    ap.add_argument("--tests", nargs="+", default=SUBSET, help="the subset to run")
    args = ap.parse_args(argv)
    names = args.only or list(MUTANTS)
    problems = check_anchors(os.path.join(ROOT, PACKAGE), names)
    for name, file, problem in problems:
        print(f"anchor of {name} in {file}: {problem}")
    if args.check or problems:
        print("anchors: all match" if not problems else "re-point the anchors above in "
              "tests/mutants.py")
        return 1 if problems else 0

    work = tempfile.mkdtemp(prefix="objao-mutants-")
    base = os.path.join(work, "base")
    os.makedirs(base)
    shutil.copytree(os.path.join(ROOT, PACKAGE), os.path.join(base, PACKAGE),
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(os.path.join(ROOT, "data"), os.path.join(base, "data"))
    # the unmutated copy must pass the subset (this also compiles its caches)
    failed, seconds, note = run_subset(base, args.tests, os.path.join(work, "base.xml"))
    print(f"unmutated copy: {len(failed or [])} failed in {seconds:.0f} s ({note})", flush=True)
    if failed is None or failed:
        print("the subset must pass unmutated first:", failed)
        return 2
    results = {}
    for name in names:
        copy = fresh_copy(base, name)
        try:
            stale = apply(os.path.join(copy, PACKAGE), name)
            failed, seconds, note = run_subset(copy, args.tests, os.path.join(copy, "r.xml"))
        finally:
            shutil.rmtree(copy, ignore_errors=True)
        results[name] = (failed, seconds, note)
        count = "?" if failed is None else len(failed)
        print(f"{name}: caught by {count} tests in {seconds:.0f} s ({note}; recompiled: "
              f"{', '.join(sorted(stale)) or 'nothing'})", flush=True)
    shutil.rmtree(work, ignore_errors=True)

    lines = ["| mutant | tests failing | which (first 6) |", "|---|---|---|"]
    caught = 0
    for name in names:
        failed, seconds, note = results[name]
        if failed is None:
            lines.append(f"| {name} | {note} | |")
            continue
        caught += len(failed) >= max(args.require, 1)
        shown = ", ".join(_short(t) for t in failed[:6]) + (" ..." if len(failed) > 6 else "")
        lines.append(f"| {name} | {len(failed)} | {shown} |")
    lines.append("")
    lines.append(f"caught (by at least {max(args.require, 1)} test(s)): {caught} of {len(names)} "
                 f"({100.0 * caught / len(names):.0f} %)")
    table = "\n".join(lines)
    print(table)
    if args.report:
        with open(args.report, "w") as fh:
            fh.write(table + "\n")
            fh.write("\nFailing tests per mutant:\n\n")
            for name in names:
                failed = results[name][0] or []
                fh.write(f"- {name} ({len(failed)}): {', '.join(_short(t) for t in failed)}\n")
    if args.require and any(r[0] is None or len(r[0]) < args.require for r in results.values()):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
