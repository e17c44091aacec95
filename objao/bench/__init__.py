"""Studies: every speed or accuracy claim of objao, reproducible in one command.

``objao bench <study> [options]`` (or ``python -m objao.bench <study>``) runs
one study, prints a table and writes CSV (``--csv``, each study its own
default name) and, with ``--json``, JSON. One module per study:

* ``compare`` (:mod:`.compare`): methods against each other on meshes:
  seconds, compile time, MAE, p95, bias. Methods are ``NAME[:N]``
  (:mod:`.methods`).
* ``study`` (:mod:`.study`): the accuracy-vs-time sweep, with a PNG plot and
  the time ratio objao / Embree at matched MAE.
* ``hierarchy-error`` (:mod:`.hierarchy_error`): the hierarchy against
  ``"exact"`` with the same visibility.
* ``cost-floor`` (:mod:`.cost_floor`): what each part of the packet walk costs.
* ``animation`` (:mod:`.animation`): the elephant clip: time, MAE, flicker.
* ``scene`` (:mod:`.rigid_scene`): rigid objects, a few moving: caching.
* ``hbao`` (:mod:`.hbao`): screen space against object space and rays.
* ``simd`` (:mod:`.simd`): packed instructions in the walks' lane loops.
* ``aomap`` (:mod:`.aomap`): AO maps, the hierarchy against Embree per texel.
* ``cell-model`` (:mod:`.cell_model`): how the cells combine covers (today's sum
  against per-part rules), with exact deposits.

Each study separates measuring (timing), scoring and printing, and takes
``out=None`` to print nothing; :mod:`.common` holds what they share.
"""
from .animation import animation_study
from .cli import STUDIES, add_arguments, main, run_from_args
from .common import error_stats, resolve_mesh, shared_meshes_dir, write_rows
from .compare import DEFAULT_MESHES, DEFAULT_METHODS, run_benchmark
from .cost_floor import COST_PARTS, cost_floor_study
from .hbao import HBAO_CONFIGS, hbao_scenes, hbao_study
from .hierarchy_error import hierarchy_error_study
from .methods import plain_embree_ao
from .rigid_scene import rigid_scene_study
from .simd import simd_study
from .study import STUDY_MESHES, STUDY_METHODS, matched_ratios, plot_study

__all__ = ["shared_meshes_dir", "resolve_mesh", "plain_embree_ao", "run_benchmark", "write_rows",
           "error_stats", "matched_ratios", "plot_study", "hierarchy_error_study",
           "cost_floor_study", "animation_study", "rigid_scene_study", "hbao_study",
           "hbao_scenes", "simd_study", "main", "add_arguments", "run_from_args", "STUDIES",
           "DEFAULT_MESHES", "DEFAULT_METHODS", "STUDY_MESHES", "STUDY_METHODS", "COST_PARTS",
           "HBAO_CONFIGS"]
