"""objao: per-vertex ambient occlusion for static and animated triangle meshes.

>>> import objao, trimesh
>>> mesh = trimesh.creation.icosphere()
>>> ao = objao.ambient_occlusion(mesh)   # (V,) float32, 1 = open
"""
from .api import (DEFAULT_METHOD, DEFAULT_OPENING_EPS, METHODS, HierarchicalAO, ambient_occlusion,
                  ambient_occlusion_at, warm_up)
from .errors import (BackendUnavailableError, BatchError, InvalidMeshError, InvalidOptionError,
                     MeshFileError, ObjaoError)
from .geometry import vertex_normals
from .io import (bundled_file, load_frames, load_mesh, read_ao, read_bent_normals, read_mdd,
                 read_pc2, read_usd_animation, save_ao, save_frames_ao, write_mdd, write_pc2,
                 write_usd_animation)
from .scene import Scene
from .bake import bake_file
from .aomap import bake_ao_map
from .io.ao_maps import read_ao_map, save_ao_map
from .map_bake import bake_map_file
from .uv_layout import planar_unwrap, unwrap_mesh
from .batch import bake_files, solve_frames
from .skinning import skin
from .rigid_motion import find_rigid_pieces
from .view import show

__version__ = "0.2.0"

__all__ = [
    "ambient_occlusion", "ambient_occlusion_at", "HierarchicalAO", "warm_up", "METHODS", "DEFAULT_METHOD", "DEFAULT_OPENING_EPS", "vertex_normals",
    "load_mesh", "save_ao", "read_ao", "read_bent_normals", "bundled_file", "skin",
    "find_rigid_pieces", "Scene",
    "load_frames", "save_frames_ao", "read_pc2", "write_pc2", "read_mdd", "write_mdd",
    "write_usd_animation", "read_usd_animation", "solve_frames", "bake_files", "bake_file",
    "show", "bake_ao_map", "save_ao_map", "read_ao_map", "bake_map_file", "unwrap_mesh",
    "planar_unwrap", "ObjaoError", "InvalidMeshError", "InvalidOptionError", "MeshFileError",
    "BatchError", "BackendUnavailableError", "__version__",
]
