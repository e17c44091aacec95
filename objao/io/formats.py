"""Registries of the file formats objao reads and writes, one entry per extension.

Each format module registers what it reads and writes here, with flags that
say what a file of the format can hold, and the rest of objao asks these
registries instead of testing extensions: :func:`objao.save_ao` and
:func:`objao.read_ao`, :func:`objao.bake_file`, :func:`objao.bake_files`,
:func:`objao.load_frames` and ``objao animate``. Adding a format is one
:func:`register_ao_format` (or :func:`register_frames_format`,
:func:`register_animation_format`) call in the module that reads and writes
it.

Three kinds:

* :class:`AoFormat`: per-vertex AO of one mesh (``.ply``, ``.glb``,
  ``.gltf``, ``.obj``, ``.npy``), written by :func:`objao.save_ao` as a new
  mesh (or the bare array) and by a bake, which keeps an input's asset in a
  format of the input's own family (:mod:`objao.assets`).
* :class:`FramesFormat`: vertex positions per frame (point caches, arrays),
  read by :func:`objao.load_frames`.
* :class:`AnimationFormat`: per-frame AO of an animated mesh (``.npz``, USD),
  written by ``objao animate``.
* :class:`MapFormat`: an AO map, an image (``.png``, ``.exr``, ``.npy``),
  written by :func:`objao.save_ao_map` and ``objao bake --map``.
"""
import importlib.util
import os
from dataclasses import dataclass
from typing import Callable, Optional

from ..errors import InvalidOptionError

__all__ = ["AoFormat", "FramesFormat", "AnimationFormat", "register_ao_format",
           "register_frames_format", "register_animation_format", "ao_format", "ao_formats",
           "frames_format", "frames_formats", "animation_format", "animation_formats",
           "keeping_formats", "require_bent_normals", "one_of", "MapFormat",
           "register_map_format", "map_format", "map_formats"]


def extension(path):
    """The lower-case extension of ``path`` (``".ply"``), or ``""``."""
    return os.path.splitext(os.fspath(path))[1].lower()


def one_of(extensions):
    """``".a"``, ``".a or .b"``, ``".a, .b or .c"``: choices in a message."""
    extensions = list(extensions)
    if len(extensions) <= 1:
        return "".join(extensions)
    return ", ".join(extensions[:-1]) + " or " + extensions[-1]


@dataclass(frozen=True)
class AoFormat:
    """A file format for the per-vertex AO of one mesh.

    Attributes
    ----------
    extension : str
        ``".ply"``: lower case, with the dot.
    holds : str
        What a file holds, for messages (``"the AO array alone"``).
    read : callable
        ``read(path)`` -> (V,) float32 AO, from a file :func:`objao.save_ao`
        or a bake wrote.
    write : callable or None
        ``write(tmp, vertices, faces, ao, colors, bent_normals)`` writes a new
        file (a mesh with AO, or the bare array) for :func:`objao.save_ao`;
        None where a file of the format is only written by keeping an input's
        asset (``.gltf``, ``.obj``).
    read_bent : callable or None
        ``read_bent(path)`` -> (V, 3) float32 bent normals.
    keeps : str or None
        The asset family (:data:`objao.assets.FAMILIES`) whose inputs a bake
        to this format keeps whole, AO added.
    bent_normals : bool
        A file can hold bent normals.
    colors : bool
        A file can hold grey AO vertex colours.
    mesh : bool
        A file holds the mesh (positions and faces), not only values.
    """

    extension: str
    holds: str
    read: Callable
    write: Optional[Callable] = None
    read_bent: Optional[Callable] = None
    keeps: Optional[str] = None
    bent_normals: bool = False
    colors: bool = False
    mesh: bool = True


@dataclass(frozen=True)
class FramesFormat:
    """A file format for vertex positions per frame, ``(F, V, 3)``.

    ``read(path)`` -> (F, V, 3) array (checked by the caller);
    ``write(path, frames)`` or None. ``time_samples``: the file states when
    each frame is (a start and a rate, or a time per frame), not only their
    order.
    """

    extension: str
    holds: str
    read: Callable
    write: Optional[Callable] = None
    time_samples: bool = False


@dataclass(frozen=True)
class AnimationFormat:
    """A file format for the per-frame AO of an animated mesh.

    Attributes
    ----------
    write : callable
        ``write(path, faces, frames, ao, fps, frame_index, bent_normals)``;
        ``frames`` (N, V, 3) only where ``positions`` (else None is fine).
    read : callable
        ``read(path)`` -> dict with ``ao`` (N, V) and, where written,
        ``bent_normals`` (N, V, 3), ``frames``, ``faces``, ``time``.
    positions : bool
        A file holds each frame's vertex positions (a writer needs them all).
    time_samples : bool
        Values are time-sampled (a frame rate and time codes), not only indexed.
    bent_normals : bool
        A file can hold per-frame bent normals.
    requires : tuple of (module, how to install) or None
        An optional package the format needs, checked by :meth:`missing`.
    """

    extension: str
    holds: str
    write: Callable
    read: Callable
    positions: bool = False
    time_samples: bool = False
    bent_normals: bool = False
    requires: Optional[tuple] = None

    def missing(self):
        """None when the format can be written here, else what to install."""
        if self.requires is None or importlib.util.find_spec(self.requires[0]) is not None:
            return None
        return self.requires[1]


@dataclass(frozen=True)
class MapFormat:
    """A file format for an AO map: an ``(H, W)`` image, row 0 at the top.

    Attributes
    ----------
    write : callable
        ``write(tmp, image, bits)``: ``image`` float32 in [0, 1], NaN where
        empty only if ``holds_nan``.
    read : callable
        ``read(path)`` -> (H, W) float32 in [0, 1].
    bits : tuple of int
        The depths it writes, the default first (integer levels of a PNG;
        16 or 32 bit floats).
    holds_nan : bool
        Empty texels can stay NaN (else they get a background value).
    requires : tuple of (module, how to install) or None
        An optional package the format needs, checked by :meth:`missing`.
    """

    extension: str
    holds: str
    write: Callable
    read: Callable
    bits: tuple = (8,)
    holds_nan: bool = False
    requires: Optional[tuple] = None

    def missing(self):
        """None when the format can be written here, else what to install."""
        if self.requires is None or importlib.util.find_spec(self.requires[0]) is not None:
            return None
        return self.requires[1]


_AO = {}
_FRAMES = {}
_ANIMATION = {}
_MAPS = {}


def _register(registry, fmt):
    ext = fmt.extension
    if not ext.startswith(".") or ext != ext.lower():
        raise ValueError(f"a format's extension is lower case with its dot, got {ext!r}")
    registry[ext] = fmt
    return fmt


def register_ao_format(fmt):
    """Add (or replace) an :class:`AoFormat`; returns it."""
    return _register(_AO, fmt)


def register_frames_format(fmt):
    """Add (or replace) a :class:`FramesFormat`; returns it."""
    return _register(_FRAMES, fmt)


def register_animation_format(fmt):
    """Add (or replace) an :class:`AnimationFormat`; returns it."""
    return _register(_ANIMATION, fmt)


def register_map_format(fmt):
    """Add (or replace) a :class:`MapFormat`; returns it."""
    return _register(_MAPS, fmt)


def map_format(path):
    """The :class:`MapFormat` of ``path``'s extension, or None."""
    return _MAPS.get(extension(path))


def map_formats():
    """Extensions of the AO map formats, in order of registration."""
    return tuple(_MAPS)


def ao_format(path):
    """The :class:`AoFormat` of ``path``'s extension, or None."""
    return _AO.get(extension(path))


def ao_formats(writable=None, bent_normals=None):
    """Extensions of the AO formats, in order of registration; ``writable=True``:
    those :func:`objao.save_ao` writes; ``bent_normals=True``: those that hold
    bent normals."""
    return tuple(e for e, f in _AO.items()
                 if (writable is None or (f.write is not None) == writable)
                 and (bent_normals is None or f.bent_normals == bent_normals))


def keeping_formats(family):
    """Extensions of the AO formats in which a bake keeps an asset of ``family``."""
    return tuple(e for e, f in _AO.items() if family is not None and f.keeps == family)


def require_bent_normals(path, choices, error=InvalidOptionError):
    """Raise ``error`` when ``path``'s AO format cannot hold bent normals,
    naming the formats among ``choices`` that can."""
    fmt = ao_format(path)
    if fmt is not None and not fmt.bent_normals:
        can = [e for e in choices if e in _AO and _AO[e].bent_normals]
        raise error(f"{fmt.extension} holds {fmt.holds}: bent normals have no place in it "
                    f"(write them to {one_of(can)})")


def frames_format(path):
    """The :class:`FramesFormat` of ``path``'s extension, or None."""
    return _FRAMES.get(extension(path))


def frames_formats():
    """Extensions of the frame formats, in order of registration."""
    return tuple(_FRAMES)


def animation_format(path):
    """The :class:`AnimationFormat` of ``path``'s extension, or None."""
    return _ANIMATION.get(extension(path))


def animation_formats():
    """Extensions of the per-frame AO formats, in order of registration."""
    return tuple(_ANIMATION)
