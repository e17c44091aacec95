"""The objects of a :class:`objao.scene.Scene`: their rest shape, hierarchy and placement."""

import numpy as np

from ..geometry import (bounding_diagonal, offset_floor, used_vertices, vertex_normals,
                        vertex_tangents)
from ..hierarchy import build_hierarchy, refit
from ..hole_caps import occluder_faces, occluder_vertices

__all__ = ["SceneObject", "MOTIONS", "rounded_pose", "pose_bytes", "bounding_sphere"]

MOTIONS = ("static", "rigid", "deforming")


def rounded_pose(t):
    # rounded so that poses equal up to float noise compare equal; + 0.0
    # turns -0.0 into 0.0, whose bytes differ
    return np.round(t, 10) + 0.0


def pose_bytes(t):
    return rounded_pose(t).tobytes()


def bounding_sphere(v):
    """Centre of the points' box and the radius about it that holds them all."""
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = 0.5 * (lo + hi)
    return centre, float(np.linalg.norm(v - centre, axis=1).max())


class SceneObject:
    """One object of a :class:`Scene` (returned by :meth:`Scene.add`)."""

    def __init__(self, index, vertices, faces, motion, transform, name, caps=None):
        self.index = index
        self.name = name or f"object{index}"
        self.motion = motion
        self.rest = vertices
        self.faces = faces
        self.transform = transform
        self.vertices = None          # current world positions
        # caps over its holes, as occluders (objao.hole_caps), found on the rest shape
        self.caps = caps
        self.hierarchy = build_hierarchy(occluder_vertices(caps, vertices),
                                         occluder_faces(caps, faces), closing_faces=len(faces))
        self._data = None             # refit node data, world space (see data)
        # a static or rigid object occludes in its own frame, from geometry
        # fixed once (the receivers are moved there), so that a term reused
        # after a rigid motion is bit for bit the term computed again, and no
        # pair refits it
        self.rest_data = self.rest_normals = self.rest_tangents = None
        self.rest_centre = self.rest_radius = None
        if motion != "deforming":
            self.rest_data = refit(self.hierarchy, occluder_vertices(self.caps, vertices))
            self.rest_normals = vertex_normals(vertices, faces)
            self.rest_tangents = vertex_tangents(vertices, faces, self.rest_normals)
            self.rest_centre, self.rest_radius = bounding_sphere(vertices)
        self.version = 0              # bumped when the shape changes (deforming)
        # the default receiver offset's scale and its float32 floor, from the
        # object's own shape: the rest shape of a static or rigid object (it
        # moves rigidly, and the offset with it), the current one of a deforming
        # object; never from where the objects are, nor from an earlier frame
        self._corner_vertices = used_vertices(faces, len(vertices))
        self.diagonal = self.floor = None
        if motion != "deforming":
            self._measure(vertices)
        self._normals = self._tangents = None
        self._world_stale = True
        self.points = None
        self.centre = None
        self.radius = None
        self._place()

    def _place(self, vertices=None):
        if vertices is not None:
            self.vertices = vertices
        elif self.transform is None:
            self.vertices = self.rest
        else:
            t = self.transform
            self.vertices = self.rest @ t[:3, :3].T + t[:3, 3]
        v = self.vertices
        self._world_stale = True
        if self.motion == "deforming":
            self._measure(v)
            self._world()
        self.centre, self.radius = bounding_sphere(v)
        self._centre = tuple(float(c) for c in self.centre)
        self.moves = getattr(self, "moves", -1) + 1  # bumped by every placement

    def _world(self):
        # a static or rigid object's pairs are computed in its own frame: its
        # world node data, normals and tangents serve only pairs with a
        # deforming object and bent normals, and are made when first asked for
        # after a placement (0.3-0.4 ms an update of a 162-vertex ball)
        if self._world_stale:
            v = self.vertices
            self._data = refit(self.hierarchy, occluder_vertices(self.caps, v), self._data)
            self._normals = vertex_normals(v, self.faces)
            self._tangents = vertex_tangents(v, self.faces, self._normals)
            self._world_stale = False

    @property
    def data(self):
        """The node data refitted to the current world positions."""
        self._world()
        return self._data

    @property
    def normals(self):
        """(V, 3) unit vertex normals at the current world positions."""
        self._world()
        return self._normals

    @property
    def tangents(self):
        """(V, 3) unit vertex tangents at the current world positions."""
        self._world()
        return self._tangents

    def _measure(self, v):
        self.diagonal = bounding_diagonal(v)
        self.floor = offset_floor(v, v[self._corner_vertices])

    def __repr__(self):
        return f"SceneObject({self.name!r}, {self.motion}, {len(self.rest)} vertices)"
