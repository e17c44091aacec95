"""Checks of the options that objao's functions take, in one place.

Every public function checks its options here before any work, so that a bad
value raises :class:`objao.errors.InvalidOptionError` (a ``ValueError``)
naming the option, whichever entry point it came through
(:func:`objao.ambient_occlusion`, :class:`objao.HierarchicalAO`,
:class:`objao.Scene`, :func:`objao.solve_frames`, :func:`objao.bake_files`,
the command line). Each check returns the value normalised (a Python
``int``, ``float`` or ``bool``, a mode code) for the caller to keep.

Meshes and normals are checked in :mod:`objao.geometry`
(``validate_vertices``, ``validate_faces``, ``validate_normals``), file
formats in :mod:`objao.io.formats`.
"""
import math
import numbers

import numpy as np

from .errors import InvalidOptionError
from .kernels import FALLOFF_NONE, FALLOFF_QUADRATIC, FALLOFF_STEP

__all__ = ["VISIBILITY", "FALLOFFS", "DEFAULT_OPENING_EPS", "check_positive_int",
           "check_seed", "check_distance", "check_offset", "check_visibility", "check_falloff",
           "check_flag", "check_bent", "check_cull", "checked_solver_settings",
           "check_transform", "check_choice", "check_cell_layout", "DEFAULT_CELL_LAYOUT", "check_fraction",
           "check_nonnegative"]

# "cells": per-receiver saturating hemisphere cells; "sum": single-pass sum;
# "bunnell": Bunnell's second pass (occluders weighted by their own first-pass AO)
VISIBILITY = ("cells", "sum", "bunnell")
# the accuracy knob: a node is used whole when d^2 >= opening_eps * max(A, R^2);
# larger is more accurate and slower (see the README's accuracy-vs-time table)
DEFAULT_OPENING_EPS = 8.0
# the hemisphere cells of every receiver: rings x sectors; None: by the occluders'
# parts, 6 x 12 for one, 4 x 12 for several (objao.kernels.layout.auto_cell_layout)
DEFAULT_CELL_LAYOUT = None
# weightings inside max_distance, and the kernels' code for each
FALLOFFS = {"step": FALLOFF_STEP, "quadratic": FALLOFF_QUADRATIC}


def check_positive_int(name, value):
    """An integer >= 1 (not a bool), as a Python ``int``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InvalidOptionError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def check_seed(seed):
    """A random seed: an integer >= 0 (not a bool), as a Python ``int``."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise InvalidOptionError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def check_distance(name, value, allow_none=True):
    """A positive finite number as a ``float`` (or None, where ``allow_none``)."""
    if value is None and allow_none:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(x) or x <= 0:
        raise InvalidOptionError(f"{name} must be a positive finite number, got {value!r}")
    return x


def check_offset(offset):
    """None (the default offset) or a finite number >= 0."""
    return None if offset is None else check_nonnegative("offset", offset)


def check_nonnegative(name, value):
    """A finite number >= 0."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{name} must be a number >= 0, got {value!r}") from None
    if not math.isfinite(x) or x < 0:
        raise InvalidOptionError(f"{name} must be a finite number >= 0, got {value!r}")
    return x


def check_visibility(visibility):
    """One of :data:`VISIBILITY`."""
    if visibility not in VISIBILITY:
        raise InvalidOptionError(
            f"unknown visibility {visibility!r}: use one of {', '.join(VISIBILITY)}")
    return visibility


def check_falloff(falloff, max_distance):
    """The falloff code for a checked ``max_distance`` (no limit: no falloff)."""
    if falloff not in FALLOFFS:
        raise InvalidOptionError(f"unknown falloff {falloff!r}: use 'step' or 'quadratic'")
    return FALLOFFS[falloff] if max_distance is not None else FALLOFF_NONE


def check_flag(name, value):
    """True or False (numpy's bools too), as a Python ``bool``: not 0, 1 or "yes"."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidOptionError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_bent(bent_normals, method, visibility):
    """``bent_normals`` as a flag, and only where there are cells or rays to make them."""
    bent_normals = check_flag("bent_normals", bent_normals)
    if bent_normals and method != "raytrace" and visibility != "cells":
        raise InvalidOptionError(
            f"bent normals come from the hemisphere cells or from rays: use visibility='cells' "
            f"or method='raytrace', not visibility={visibility!r}")
    return bent_normals


def check_cull(cull_hidden, method, visibility):
    """``cull_hidden`` as a flag, and only for the hierarchy's walk in cells."""
    cull_hidden = check_flag("cull_hidden", cull_hidden)
    if cull_hidden and (method != "hierarchy" or visibility != "cells"):
        raise InvalidOptionError(
            f"cull_hidden works on the hierarchy's far field in hemisphere cells: use "
            f"method='hierarchy' with visibility='cells', not method={method!r}, "
            f"visibility={visibility!r}")
    return cull_hidden


def check_fraction(name, value):
    """A number in (0, 1]."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidOptionError(f"{name} must be a number in (0, 1], got {value!r}") from None
    if not (0.0 < x <= 1.0):
        raise InvalidOptionError(f"{name} must be a number in (0, 1], got {value!r}")
    return x


def check_cell_layout(cell_layout):
    """``(rings, sectors)`` of the hemisphere cells: at least 1 ring and 4 sectors;
    ``None`` (chosen by the occluders' parts) as it is."""
    if cell_layout is None:
        return None
    try:
        rings, sectors = cell_layout
    except (TypeError, ValueError):
        raise InvalidOptionError(
            f"cell_layout must be a pair (rings, sectors), got {cell_layout!r}") from None
    rings = check_positive_int("cell_layout's rings", rings)
    sectors = check_positive_int("cell_layout's sectors", sectors)
    if sectors < 4 or rings * sectors > 4096:
        raise InvalidOptionError(f"cell_layout needs 4 to 4096 cells with at least 4 sectors, "
                                 f"got {rings} x {sectors}")
    return rings, sectors


def parse_cell_layout(text):
    """A cell layout written ``RINGSxSECTORS`` (say ``4x12``), checked as
    :func:`check_cell_layout` checks it, or ``auto``: None, the layout the
    occluders' parts choose."""
    text = str(text).strip().lower()
    if text == "auto":
        return None
    try:
        rings, sectors = (int(part) for part in text.split("x"))
    except ValueError:
        raise InvalidOptionError(
            f"a cell layout is RINGSxSECTORS (say 4x12) or auto, got {text!r}") from None
    return check_cell_layout((rings, sectors))


def cell_layout_argument(text):
    """:func:`parse_cell_layout` as an argparse type (the command line's and the
    benches' ``--cells``)."""
    import argparse

    try:
        return parse_cell_layout(text)
    except InvalidOptionError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def checked_solver_settings(*, opening_eps=DEFAULT_OPENING_EPS, visibility="cells",
                            max_distance=None, falloff="step", offset=None, cull_hidden=False,
                            cell_layout=DEFAULT_CELL_LAYOUT):
    """:class:`objao.HierarchicalAO`'s settings, checked (``InvalidOptionError``
    naming the bad one) and normalised, with ``falloff`` turned into its mode code."""
    visibility = check_visibility(visibility)
    max_distance = check_distance("max_distance", max_distance)
    return {"opening_eps": check_distance("opening_eps", opening_eps, allow_none=False),
            "visibility": visibility,
            "cull_hidden": check_cull(cull_hidden, "hierarchy", visibility),
            "max_distance": max_distance,
            "falloff_mode": check_falloff(falloff, max_distance),
            "offset": check_offset(offset),
            "cell_layout": check_cell_layout(cell_layout)}


def check_transform(transform):
    """A rigid 4 x 4 pose (rotation and translation) as a float64 array."""
    try:
        t = np.asarray(transform, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidOptionError("transform must be a numeric 4 x 4 matrix") from None
    if t.shape != (4, 4):
        raise InvalidOptionError(f"transform must be a 4 x 4 matrix, got shape {t.shape}")
    if not np.isfinite(t).all():
        raise InvalidOptionError("transform holds NaN or inf")
    if not np.allclose(t[3], [0, 0, 0, 1]):
        raise InvalidOptionError("transform's last row must be (0, 0, 0, 1): no projections")
    rot = t[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise InvalidOptionError(
            "a rigid transform must be a rotation and a translation (orthonormal, det +1); "
            "for scaled or deformed shapes give vertices to a 'deforming' object")
    return t


def check_choice(name, value, choices):
    """One of ``choices`` (a tuple of strings)."""
    if value not in choices:
        raise InvalidOptionError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value
