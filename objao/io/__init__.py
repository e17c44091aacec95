"""Files in and out: meshes read without merging or reordering vertices, AO and
animations written atomically.

* :mod:`.meshes`: :func:`load_mesh`, :func:`bundled_file`.
* :mod:`.ao_files`: per-vertex AO of one mesh, :func:`save_ao`,
  :func:`read_ao`, :func:`read_bent_normals` (PLY, GLB, glTF, OBJ, NPY).
* :mod:`.point_caches`, :mod:`.frames`: vertex animation in
  (:func:`load_frames`: PC2, MDD, NPZ/NPY, mesh sequences) and per-frame AO
  out (:func:`save_frames_ao`).
* :mod:`.usd`: animated meshes with time-sampled AO in USD.
* :mod:`.formats`: the registries of these formats, per extension, with what
  each can hold; the CLI, the bakes and the batches ask them.

Writers are atomic: data goes to a temporary file beside the target, which is
renamed into place only when complete, so a failure never leaves a
half-written output file.
"""
from . import formats
from .ao_files import AO_FORMATS, ao_to_grey, read_ao, read_bent_normals, save_ao
from .frames import load_frames, read_frames_ao, save_frames_ao
from .meshes import bundled_file, load_mesh
from .point_caches import read_mdd, read_pc2, write_mdd, write_pc2
from .usd import USD_FORMATS, read_usd_animation, write_usd_animation

__all__ = ["load_mesh", "save_ao", "read_ao", "read_bent_normals", "AO_FORMATS", "ao_to_grey",
           "bundled_file", "read_pc2", "write_pc2", "read_mdd", "write_mdd", "load_frames",
           "save_frames_ao", "read_frames_ao", "USD_FORMATS", "write_usd_animation",
           "read_usd_animation", "formats"]
