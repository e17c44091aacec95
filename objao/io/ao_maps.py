"""AO maps to image files and back: :func:`save_ao_map`, :func:`read_ao_map`.

=========  ================================================  ==========  ===========
extension  what is written                                   bits        empty texels
=========  ================================================  ==========  ===========
``.png``   greyscale PNG (Pillow), ``round(ao * (2^b - 1))``   8, 16       background
``.exr``   OpenEXR, one float channel ``Y`` (``objao[exr]``)  32, 16      background
``.npy``   the ``(H, W)`` float32 array                      32          NaN kept
=========  ================================================  ==========  ===========

Row 0 of the array is the top row of the image, as every format stores it.
Writes are atomic (a temporary file beside the target, renamed when whole).
"""
import os

import numpy as np

from ..assets.common import atomic_write
from ..errors import InvalidMeshError, InvalidOptionError, MeshFileError
from .formats import MapFormat, map_format, map_formats, one_of, register_map_format

__all__ = ["save_ao_map", "read_ao_map", "map_image_bytes", "MAP_FORMATS"]

# what empty texels become where a format has no NaN: open, so that a renderer
# reading past the padding brightens a little rather than draws a dark seam
DEFAULT_BACKGROUND = 1.0


def _levels(image, bits):
    top = (1 << bits) - 1
    return np.round(np.clip(image, 0.0, 1.0) * top).astype(np.uint8 if bits == 8 else np.uint16)


def map_image_bytes(image, bits=8):
    """PNG bytes of a map (no NaN left): greyscale, 8 or 16 bit."""
    import io

    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(_levels(image, bits)).save(buffer, format="PNG", optimize=False)
    return buffer.getvalue()


def _write_png(tmp, image, bits):
    with open(tmp, "wb") as fh:
        fh.write(map_image_bytes(image, bits))


def _read_png(path):
    from PIL import Image

    with Image.open(path) as im:
        if im.mode in ("I;16", "I;16B", "I;16L", "I"):
            return (np.asarray(im, dtype=np.float64) / 65535.0).astype(np.float32)
        if im.mode not in ("L", "LA", "RGB", "RGBA"):
            im = im.convert("L")
        arr = np.asarray(im)
    if arr.ndim == 3:  # an ORM or colour image: occlusion is the R channel
        arr = arr[..., 0]
    return (arr.astype(np.float64) / 255.0).astype(np.float32)


def _write_exr(tmp, image, bits):
    import OpenEXR

    pixels = np.ascontiguousarray(image, dtype=np.float16 if bits == 16 else np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Y": pixels}) as f:
        f.write(tmp)


def _read_exr(path):
    import OpenEXR

    with OpenEXR.File(os.fspath(path)) as f:
        channels = f.channels()
        for name in ("Y", "R"):
            if name in channels:
                return np.asarray(channels[name].pixels, dtype=np.float32)
        if "RGB" in channels or "RGBA" in channels:
            return np.asarray((channels.get("RGB") or channels["RGBA"]).pixels[..., 0],
                              dtype=np.float32)
        raise MeshFileError(f"{path}: no Y or R channel in the EXR file")


def _write_npy(tmp, image, bits):
    with open(tmp, "wb") as fh:
        np.save(fh, np.asarray(image, dtype=np.float32), allow_pickle=False)


def _read_npy(path):
    arr = np.load(path, allow_pickle=False)
    if arr.ndim != 2:
        raise MeshFileError(f"{path}: an AO map is a 2D array, got shape {arr.shape}")
    return arr.astype(np.float32)


for _fmt in (
    MapFormat(".png", "a greyscale PNG", _write_png, _read_png, bits=(8, 16)),
    MapFormat(".exr", "a float OpenEXR image", _write_exr, _read_exr, bits=(32, 16),
              requires=("OpenEXR", "EXR maps need OpenEXR: pip install 'objao[exr]'")),
    MapFormat(".npy", "the float32 array", _write_npy, _read_npy, bits=(32,), holds_nan=True),
):
    register_map_format(_fmt)

MAP_FORMATS = map_formats()


def _format_for(path):
    fmt = map_format(path)
    if fmt is None:
        raise InvalidOptionError(f"an AO map is written to {one_of(map_formats())} (or, baked "
                                 f"into an asset, .glb or .gltf), not {os.fspath(path)!r}")
    return fmt


def save_ao_map(path, image, *, bits=None, background=DEFAULT_BACKGROUND):
    """Write an AO map to ``.png`` (8 or 16 bit), ``.exr`` or ``.npy``.

    Parameters
    ----------
    path : str or os.PathLike
    image : (H, W) array_like
        AO in [0, 1], row 0 at the top (as :func:`objao.bake_ao_map` returns
        it); NaN where no chart covers.
    bits : int, optional
        PNG: 8 (default) or 16; EXR: 32 (default, float) or 16 (half).
    background : float
        What NaN texels become in PNG and EXR (default 1, open); ``.npy`` keeps
        them NaN.

    Raises
    ------
    objao.errors.InvalidOptionError
        Another extension, or bits the format does not write.
    objao.errors.BackendUnavailableError
        ``.exr`` without OpenEXR.
    """
    from ..errors import BackendUnavailableError

    fmt = _format_for(path)
    bits = fmt.bits[0] if bits is None else bits
    if bits not in fmt.bits:
        raise InvalidOptionError(f"{fmt.extension} maps are written with "
                                 f"{one_of(str(b) for b in fmt.bits)} bits, not {bits!r}")
    if fmt.missing() is not None:
        raise BackendUnavailableError(fmt.missing())
    arr = np.asarray(image, dtype=np.float32)
    if arr.ndim != 2 or 0 in arr.shape:
        raise InvalidMeshError(f"an AO map is a non-empty (H, W) array, got shape {arr.shape}")
    if np.isinf(arr).any():
        raise InvalidMeshError("an AO map holds inf values")
    if not fmt.holds_nan:
        try:
            background = float(background)
        except (TypeError, ValueError):
            raise InvalidOptionError(f"background must be a number, got {background!r}") \
                from None
        if not 0.0 <= background <= 1.0:
            raise InvalidOptionError(f"background must be in [0, 1], got {background!r}")
        arr = np.where(np.isnan(arr), np.float32(background), arr)
    atomic_write(path, lambda tmp: fmt.write(tmp, arr, bits))


def read_ao_map(path):
    """An AO map from ``.png``, ``.exr`` or ``.npy``: (H, W) float32, row 0 at
    the top (PNG levels divided by 255 or 65535; an RGB image's R channel)."""
    fmt = _format_for(path)
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(f"AO map not found: {path}")
    return fmt.read(path)
