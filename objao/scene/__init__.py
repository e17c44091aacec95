"""Scenes of objects that are static, move rigidly or deform, solved frame after frame.

:class:`Scene` (:mod:`.scene`) holds the objects and solves a frame;
:class:`SceneObject` (:mod:`.objects`) is one object, its hierarchy and its
placement; :mod:`.pairs` decides which pairs of objects matter and what a
pair's term depends on; :class:`~.receiving.ReceivingObject` (:mod:`.receiving`)
keeps one object's terms and their sums; :class:`~.terms.PairTerms`
(:mod:`.terms`) runs a frame: the terms it changed, made, and put into the sums;
:mod:`.placement` places a pair's receivers and finds those that can meet
its occluder.
"""

from .objects import MOTIONS, SceneObject
from .scene import Scene, SceneResult

__all__ = ["Scene", "SceneObject", "SceneResult", "MOTIONS"]
