"""Scenes of objects that are static, move rigidly or deform, solved frame after frame.

:class:`Scene` (:mod:`.scene`) holds the objects and solves a frame;
:class:`SceneObject` (:mod:`.objects`) is one object, its hierarchy and its
placement; :class:`~.pairs.PairTerms` (:mod:`.pairs`) makes and keeps what one
object does to another's receivers.
"""

from .objects import MOTIONS, SceneObject
from .scene import Scene, SceneResult

__all__ = ["Scene", "SceneObject", "SceneResult", "MOTIONS"]
