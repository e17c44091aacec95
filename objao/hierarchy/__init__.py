"""The level-of-detail occluder hierarchy: built once per topology
(:mod:`objao.hierarchy.build`), refitted every frame (:mod:`objao.hierarchy.refit`)."""
from .build import Hierarchy, build_hierarchy, collapse_map
from .refit import NodeData, refit

__all__ = ["Hierarchy", "NodeData", "build_hierarchy", "collapse_map", "refit"]
