"""Exception types raised by objao.

Every error that objao raises on bad input is a subclass of a built-in
exception (``ValueError``, ``TypeError``, ``FileNotFoundError``), so callers
can catch either the specific objao type or the built-in one.
"""


class ObjaoError(Exception):
    """Base class of objao's own errors."""


class InvalidMeshError(ObjaoError, ValueError):
    """Vertices, faces or normals that objao cannot work with."""


class InvalidOptionError(ObjaoError, ValueError):
    """An option with a value outside its documented range."""


class BackendUnavailableError(ObjaoError, ImportError):
    """An optional back end (such as Embree through embreex) is not installed."""


class MeshFileError(ObjaoError, ValueError):
    """A file that could not be read as a mesh or written."""
